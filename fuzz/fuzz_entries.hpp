#pragma once
// The body of every fuzz target, one function per target, shared by the libFuzzer drivers
// (fuzz/fuzz_*.cpp, built with clang and sanitizers) and by tests/test_fuzz_regressions.cpp,
// which replays tests/fuzz/<target>/ with the normal compiler. Each function runs one input:
// an fvr::Error is the expected way to refuse it and is swallowed once its message has been
// checked (one line, not empty); anything else escapes, and the driver reports a crash.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include "fvr/error.hpp"

namespace fvr {
struct Volume;
}

namespace fvr::fuzz {

/// A broken invariant (a multi-line message, a volume that is not finite...): not an
/// fvr::Error, so it escapes the entry functions like any other unexpected exception.
struct Violation : std::logic_error {
  using std::logic_error::logic_error;
};

/// Throws Violation unless `message` is one non-empty line.
void check_message(const char* target, const char* message);

/// Throws Violation unless the volume has positive dims, matching data, finite voxels and a
/// spacing within the documented bounds.
void check_volume(const char* target, const Volume& v);

/// Writes `bytes` to `name` in this process's scratch folder (made on first use, removed at
/// exit) and returns the path.
std::string scratch_file(const std::string& name, std::string_view bytes);

/// How the last input ended: "" when the entry accepted it, else the message of the fvr::Error
/// that refused it. libFuzzer has no use for it; tests/test_fuzz_regressions.cpp checks each
/// kept input's outcome with it (with the normal compiler a regression of a memory bug need not
/// crash, but the refusal that fixed it must stay).
inline std::string& last_refusal() {
  static std::string message;
  return message;
}

/// Runs `body`; an fvr::Error ends it quietly once its message passed check_message.
template <typename Body>
int guarded(const char* target, Body&& body) {
  last_refusal().clear();
  try {
    body();
  } catch (const Error& e) {
    check_message(target, e.what());
    last_refusal() = e.what();
  }
  return 0;
}

/// The input of the file targets: byte 0 picks the extension among `exts`, bytes 1-2 (little
/// endian) the length K of the file; the next K bytes are written as fuzz.EXT and the rest as
/// data.raw and fuzz.img (the detached data of .nhdr/.mhd seeds, the image of a .hdr pair).
/// K = 0xFFFF: all the rest is fuzz.EXT (files of 64 KiB and more).
/// Returns the path of fuzz.EXT.
std::string write_input_files(const std::uint8_t* data, std::size_t size, const char* const* exts,
                              std::size_t n_exts);

/// Reads input bytes front to back; past the end every value is 0.
class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t size) : p_(data), n_(size) {}
  std::uint8_t u8() { return n_ ? (--n_, *p_++) : 0; }
  // Little-endian; each byte taken in its own statement (argument order is unspecified).
  std::uint16_t u16() {
    const unsigned lo = u8();
    return static_cast<std::uint16_t>(lo | (u8() << 8));
  }
  std::uint32_t u32() {
    const std::uint32_t lo = u16();
    return lo | (static_cast<std::uint32_t>(u16()) << 16);
  }
  std::uint64_t u64() {
    const std::uint64_t lo = u32();
    return lo | (static_cast<std::uint64_t>(u32()) << 32);
  }
  std::string_view rest() const { return {reinterpret_cast<const char*>(p_), n_}; }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
};

}  // namespace fvr::fuzz

// One entry per target; each returns 0 (libFuzzer's convention).
int fvr_fuzz_vti(const std::uint8_t* data, std::size_t size);
int fvr_fuzz_raw(const std::uint8_t* data, std::size_t size);
int fvr_fuzz_rotations(const std::uint8_t* data, std::size_t size);
int fvr_fuzz_options(const std::uint8_t* data, std::size_t size);
int fvr_fuzz_header_check(const std::uint8_t* data, std::size_t size);
int fvr_fuzz_read(const std::uint8_t* data, std::size_t size);
