// libFuzzer driver of fuzz_vti; what it fuzzes: entry_vti.cpp.
#include "fuzz_entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return fvr_fuzz_vti(data, size);
}
