// A session manifest through avd::dataset::LoadSession: the bytes are DIR/session.json of a
// session folder with the usual (empty) subfolders, so schema validation, the manifest checks
// and path resolution all run; files it names do not exist, which is an avd::Error too.
#include <cstddef>
#include <cstdint>
#include <filesystem>

#include "fuzz_support.h"
#include "libavd/dataset/manifest.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d = avd::fuzz::ScratchDir() / "session";
    for (const char* sub : {"clips", "lidar", "zed", "truth"})
      std::filesystem::create_directories(d / sub);
    return d;
  }();
  avd::fuzz::WriteScratch("session/session.json", data, size);
  avd::fuzz::Guarded([&] {
    const avd::dataset::Session s = avd::dataset::LoadSession(dir);
    for (const auto& c : s.clips) {
      // ResolveInside's promise: nothing a manifest names lies outside its folder.
      avd::fuzz::Expect(c.path.string().starts_with(s.dir.string() + "/"),
                        "a clip path outside the session");
    }
  });
  return 0;
}
