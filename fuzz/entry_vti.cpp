// fuzz_vti: fvr's own VTK XML image data reader (read_vti_buffer), the input as a whole .vti
// file: XML, base64, appended raw data, zlib block headers and blocks, extents and geometry.
#include "fuzz_entries.hpp"
#include "fvr/volume.hpp"
#include "io/vti_reader.hpp"

int fvr_fuzz_vti(const std::uint8_t* data, std::size_t size) {
  return fvr::fuzz::guarded("fuzz_vti", [&] {
    fvr::VolumeFileInfo info;
    const fvr::Volume v = fvr::detail::read_vti_buffer({reinterpret_cast<const char*>(data), size},
                                                       "fuzz.vti", &info);
    fvr::fuzz::check_volume("fuzz_vti", v);
  });
}
