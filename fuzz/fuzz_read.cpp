// libFuzzer driver of fuzz_read; what it fuzzes: entry_read.cpp.
#include "fuzz_entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return fvr_fuzz_read(data, size);
}
