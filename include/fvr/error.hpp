#pragma once
/// \file error.hpp
/// The exceptions fvr throws. Every message is a single line meant for the user.
#include <stdexcept>
#include <string>

namespace fvr {

/// Every failure inside fvr is reported as an fvr::Error (or one of the subclasses below) whose
/// what() is one line that says what is wrong (and, for CUDA/cuFFT failures, the call, file and
/// line). Catch fvr::Error to catch them all. The subclasses are the categories a caller can
/// act on; each has its own exit code of the `fvr` command and its own Python class (README,
/// Reliability):
///
///   ArgumentError  bad input: an option, argument or in-memory value out of range or malformed
///   FormatError    bad input: a file's content is malformed, truncated or out of bounds
///   FileError      I/O: a file cannot be found, opened, read or written
///   MemoryError    not enough host or device memory
///   DeviceError    the GPU: a CUDA or cuFFT call failed, or no usable device is there
///
/// A plain fvr::Error is none of these: an internal failure (a library that refused a plan, a
/// broken invariant) that no input of the caller's explains.
class Error : public std::runtime_error {
 public:
  /// Control characters (a newline in an echoed option value or file field) become spaces, so
  /// that the message stays one line whatever text it quotes.
  explicit Error(const std::string& what) : std::runtime_error(single_line(what)) {}
  explicit Error(const char* what) : Error(std::string(what)) {}

 private:
  static std::string single_line(std::string s) {
    for (char& c : s)
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = ' ';
    return s;
  }
};

/// A file or folder could not be found, opened, read or written, is not a regular file, lies
/// outside where it may be read from, or an output would overwrite an input.
class FileError : public Error {
 public:
  using Error::Error;
};

/// A file's content is malformed, truncated, inconsistent with its header, out of the
/// documented bounds (sizes, spacing, direction) or of a kind fvr does not read.
class FormatError : public Error {
 public:
  using Error::Error;
};

/// An option or argument value is out of range or malformed.
class ArgumentError : public Error {
 public:
  using Error::Error;
};

/// Not enough host or device memory: the message names what needed how much, and what is left.
class MemoryError : public Error {
 public:
  using Error::Error;
};

/// A device fault: a CUDA runtime or cuFFT call failed (the message names the call, file and
/// line), or the CUDA backend was asked for and no usable GPU (or no CUDA build) is there.
/// Allocation failures on the device are MemoryError.
class DeviceError : public Error {
 public:
  using Error::Error;
};

/// Any text as one line: runs of white space (newlines included) become one space, and both
/// ends are trimmed. For passing on a message that did not come from fvr.
std::string one_line_message(const std::string& text);

/// The message of another library (ITK, NrrdIO, GDCM, the C++ runtime) made fit for fvr's
/// one-line errors: one line, without source file paths and line numbers, object addresses or
/// "itk::ERROR: Class(0x...)" prefixes; a failed assert() reduced to its expression, NrrdIO's
/// chain of complaints to its last link; at most 300 characters. fvr's readers pass such
/// messages on this way; a front end that catches a foreign exception can do the same.
std::string clean_library_message(const std::string& text);

}  // namespace fvr
