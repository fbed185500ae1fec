// libFuzzer driver of fuzz_raw; what it fuzzes: entry_raw.cpp.
#include "fuzz_entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return fvr_fuzz_raw(data, size);
}
