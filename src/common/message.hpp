#pragma once
// Messages of other libraries (ITK, NrrdIO, GDCM, the C++ runtime) made fit for fvr's one-line
// errors; shared by the readers and the Python module.
#include <string>

namespace fvr::detail {

/// Collapses a multi-line message into one trimmed line.
std::string one_line(const std::string& s);

/// One line of a library's message fit for the user: no source file paths and line numbers,
/// no object addresses, no "itk::ERROR: Class(0x...)" prefixes, a failed assert() reduced to
/// its expression, NrrdIO's chain reduced to its last link, at most 300 characters.
std::string clean_library_message(const std::string& s);

}  // namespace fvr::detail
