#pragma once
// Messages of other libraries (ITK, NrrdIO, GDCM, the C++ runtime) made fit for fvr's one-line
// errors. The functions are public (fvr/error.hpp, for the front ends); the readers keep
// calling them by these names.
#include <string>

#include "fvr/error.hpp"

namespace fvr::detail {

/// Collapses a multi-line message into one trimmed line: fvr::one_line_message.
inline std::string one_line(const std::string& s) { return one_line_message(s); }

using fvr::clean_library_message;

}  // namespace fvr::detail
