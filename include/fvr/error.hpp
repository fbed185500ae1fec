#pragma once
/// \file error.hpp
/// The one exception type fvr throws. Its message is a single line meant for the user.
#include <stdexcept>
#include <string>

namespace fvr {

/// Every failure inside fvr is reported as an fvr::Error whose what() is one line that says
/// what is wrong (and, for CUDA/cuFFT failures, the call, file and line).
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace fvr
