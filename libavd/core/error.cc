#include "libavd/core/error.h"

#include <utility>

namespace avd {

Error::Error(std::string component, std::string message, ErrorKind kind)
    : std::runtime_error(component + ": " + message),
      component_(std::move(component)),
      message_(std::move(message)),
      kind_(kind) {}

}  // namespace avd
