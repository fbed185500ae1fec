// fuzz_header_check: the header pre-checks that run before ITK sees a file (check_header,
// src/io/header_check.hpp), the format chosen by byte 0 (see write_input_files). A header
// that passes must declare dims and spacing within the documented limits.
#include "fuzz_entries.hpp"
#include "io/header_check.hpp"

int fvr_fuzz_header_check(const std::uint8_t* data, std::size_t size) {
  return fvr::fuzz::guarded("fuzz_header_check", [&] {
    static const char* const exts[] = {".nrrd",   ".nhdr", ".mha", ".mhd", ".nii",
                                       ".nii.gz", ".hdr",  ".vtk", ".tif", ".tiff"};
    const std::string path = fvr::fuzz::write_input_files(data, size, exts, std::size(exts));
    namespace lim = fvr::detail::limits;
    const fvr::detail::HeaderFacts h = fvr::detail::check_header(path);
    if (h.format.empty()) return;
    for (std::int64_t d : h.dims)
      if (d < 1 || d > lim::max_dim)
        throw fvr::fuzz::Violation("fuzz_header_check: accepted dims outside [1, max_dim]");
    if (h.spacing)
      for (double s : *h.spacing)
        if (!(s >= lim::min_spacing && s <= lim::max_spacing))
          throw fvr::fuzz::Violation("fuzz_header_check: accepted spacing outside [1e-9, 1e9]");
  });
}
