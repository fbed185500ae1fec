// libFuzzer driver of fuzz_header_check; what it fuzzes: entry_header_check.cpp.
#include "fuzz_entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return fvr_fuzz_header_check(data, size);
}
