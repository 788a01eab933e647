#include "libavd/core/hash.h"

#include <openssl/evp.h>

#include <array>
#include <fstream>
#include <memory>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"

namespace avd {
Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) {
  if (!ctx_ || EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr) != 1)
    throw Error("core.hash", "SHA-256 unavailable");
}

void Sha256::CtxFree::operator()(EVP_MD_CTX* c) const { EVP_MD_CTX_free(c); }

void Sha256::Update(const void* p, size_t n) { EVP_DigestUpdate(ctx_.get(), p, n); }

std::string Sha256::HexDigest() {
  std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx_.get(), md.data(), &len);
  static const char* kHex = "0123456789abcdef";
  std::string out;
  for (unsigned i = 0; i < len; ++i) {
    out += kHex[md[i] >> 4];
    out += kHex[md[i] & 15];
  }
  return out;
}

std::string Sha256Hex(std::string_view data) {
  Sha256 h;
  h.Update(data.data(), data.size());
  return h.HexDigest();
}

std::string Sha256File(const std::filesystem::path& path) {
  CheckRegularFile(path, "core.hash");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("core.hash", StrCat(path.string(), ": cannot open for reading"));
  Sha256 h;
  std::array<char, 1 << 16> buf{};
  while (in) {
    in.read(buf.data(), buf.size());
    if (in.gcount() > 0) h.Update(buf.data(), static_cast<size_t>(in.gcount()));
  }
  if (in.bad()) throw Error("core.hash", StrCat(path.string(), ": read error"));
  return h.HexDigest();
}

}  // namespace avd
