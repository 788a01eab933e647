// avd-bench-decode CLIP [--mode bgr|gray|native-size] [--repeat N]: decodes every video frame
// and the whole audio track through libavd/media and prints the best wall time as JSON. The
// scripts/bench-decode.sh script compares it with `ffmpeg -i CLIP -f null -` in the same run.
#include <chrono>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>

#include "libavd/cli/tool.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"

int main(int argc, char** argv) {
  std::string clip;
  std::string mode = "bgr";
  int repeat = 3;
  return avd::cli::RunTool(
      "avd-bench-decode", "Time decoding a clip through libavd/media", argc, argv,
      [&](CLI::App& app) {
        app.add_option("clip", clip, "Clip to decode")->required();
        app.add_option("--mode", mode, "Frame output: bgr (what avd-build uses), gray")
            ->check(CLI::IsMember({"bgr", "gray"}));
        app.add_option("--repeat", repeat, "Runs; the best is reported")->check(CLI::Range(1, 100));
      },
      [&] {
        double best_s = std::numeric_limits<double>::infinity();
        int64_t frames = 0;
        int64_t samples = 0;
        for (int r = 0; r < repeat; ++r) {
          const auto t0 = std::chrono::steady_clock::now();
          avd::media::VideoReaderOptions vo;
          vo.pixel_format =
              mode == "gray" ? avd::media::PixelFormat::kGray : avd::media::PixelFormat::kBgr;
          avd::media::VideoReader reader(clip, vo);
          avd::media::VideoFrame f;
          frames = 0;
          while (reader.Read(&f)) ++frames;
          avd::media::AudioReaderOptions ao;
          ao.mono = true;
          samples = avd::media::ReadAudio(clip, ao).frames();
          best_s = std::min(
              best_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        }
        nlohmann::json j = {{"clip", clip},     {"mode", mode},
                            {"frames", frames}, {"audio_samples", samples},
                            {"best_s", best_s}, {"repeat", repeat}};
        std::cout << j.dump() << "\n";
        return 0;
      });
}
