// fuzz_raw: read_raw with a layout taken from the first 19 bytes of the input (voxel type,
// byte order, header bytes, dims as signed 32-bit, a spacing code per axis) and the rest of
// the input as the file.
#include <cmath>
#include <limits>

#include "fuzz_entries.hpp"
#include "fvr/io.hpp"

namespace {
double spacing_code(std::uint8_t s) {
  switch (s) {
    case 250:
      return 0.0;
    case 251:
      return -1.0;
    case 252:
      return std::numeric_limits<double>::quiet_NaN();
    case 253:
      return std::numeric_limits<double>::infinity();
    case 254:
      return 1e300;
    case 255:
      return 1e-300;
    default:
      return (s + 1) / 16.0;
  }
}
}  // namespace

int fvr_fuzz_raw(const std::uint8_t* data, std::size_t size) {
  return fvr::fuzz::guarded("fuzz_raw", [&] {
    static const char* const types[] = {"int8",  "uint8",  "int16",   "uint16",  "int32", "uint32",
                                        "int64", "uint64", "float32", "float64", "bogus"};
    fvr::fuzz::Bytes in(data, size);
    fvr::RawLayout layout;
    layout.voxel_type = types[in.u8() % 11];
    layout.big_endian = in.u8() & 1;
    layout.header_bytes = in.u16();
    for (auto& d : layout.dims) d = static_cast<std::int32_t>(in.u32());
    for (auto& s : layout.spacing) s = spacing_code(in.u8());
    const std::string path = fvr::fuzz::scratch_file("fuzz.raw", in.rest());
    const fvr::Volume v = fvr::read_raw(path, layout);
    fvr::fuzz::check_volume("fuzz_raw", v);
  });
}
