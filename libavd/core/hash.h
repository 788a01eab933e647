// SHA-256 (OpenSSL) of bytes and of files, as lowercase hex: the content keys of the build cache
// and the dataset card's source list.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace avd {

std::string Sha256Hex(std::string_view data);
std::string Sha256File(const std::filesystem::path& path);

}  // namespace avd
