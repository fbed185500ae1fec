// libFuzzer driver of fuzz_options; what it fuzzes: entry_options.cpp.
#include "fuzz_entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return fvr_fuzz_options(data, size);
}
