// libFuzzer driver of fuzz_rotations; what it fuzzes: entry_rotations.cpp.
#include "fuzz_entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return fvr_fuzz_rotations(data, size);
}
