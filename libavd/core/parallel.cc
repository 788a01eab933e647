#include "libavd/core/parallel.h"

namespace avd {

int ParallelOptions::Workers(size_t items) const {
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int want = jobs > 0 ? jobs : hw;
  return static_cast<int>(std::max<size_t>(1, std::min<size_t>(static_cast<size_t>(want), items)));
}

std::string ExceptionMessage(const std::exception_ptr& error) {
  try {
    std::rethrow_exception(error);
  } catch (const std::exception& e) {
    return e.what();
  } catch (...) {
    return "an exception that is not a std::exception";
  }
}

}  // namespace avd
