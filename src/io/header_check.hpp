#pragma once
// Header pre-checks: fvr's own parsers of the headers of the formats it reads through ITK
// (NRRD, MetaImage, NIfTI, VTK legacy, TIFF). They run before ITK sees a file and refuse, with
// one line, whatever would make ITK crash, hang, or return wrong data with success: malformed
// or overlong header lines, sizes that overflow, non-finite or out-of-bounds geometry, data
// shorter than the header declares, compressed sizes that disagree with the data, data files
// that are not regular files or lie outside the header's folder. No ITK in here: plain C++ and
// zlib, bounded memory and time, fuzzed (fuzz/). Private to src/io.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "fvr/types.hpp"

namespace fvr::detail {

/// Documented bounds on what a header may say (README, "Reliability").
namespace limits {
constexpr double min_spacing = 1e-9;  ///< voxel spacing, in the file's unit
constexpr double max_spacing = 1e9;
constexpr double max_abs_origin = 1e12;                           ///< |origin| per axis
constexpr std::int64_t max_dim = 1 << 20;                         ///< samples along one axis
constexpr std::uint64_t max_data_bytes = std::uint64_t{1} << 42;  ///< 4 TiB of voxel data
constexpr std::size_t max_header_line = 4096;                     ///< characters in one header line
constexpr std::size_t max_header_bytes = std::size_t{1} << 24;    ///< 16 MiB of header text
}  // namespace limits

/// What a header declares, as far as the pre-check parsed it.
struct HeaderFacts {
  std::string format;           ///< "NRRD", "MetaImage", "NIfTI", "VTK legacy", "TIFF"
  Dims3 dims{0, 0, 0};          ///< declared samples per axis (missing axes are 1)
  std::string voxel_type;       ///< fvr's name ("uint8" ... "float64"), empty if unknown
  std::optional<Vec3> spacing;  ///< when the header gives it
  /// Files the read will open besides the header itself (detached data files, .img of a
  /// .hdr pair, the files of a pattern or list): absolute, lexically normal paths.
  std::vector<std::string> data_files;
  std::uint64_t data_bytes = 0;  ///< bytes of voxel data declared (after decompression)
};

struct CheckPolicy {
  /// Data files may lie outside the header's folder (and below it is always allowed).
  bool allow_external_data = false;
};

/// Dispatch by file extension (.nrrd .nhdr .mha .mhd .nii .nii.gz .hdr .vtk .tif .tiff).
/// Formats without a pre-check (.vti is fvr's own reader; .dcm) return facts with only
/// `format` empty. Throws fvr::FileError (missing, unreadable, not a regular file, data file
/// outside the folder) or fvr::FormatError (anything wrong in the content), each one line
/// beginning with `path`.
HeaderFacts check_header(const std::string& path, const CheckPolicy& policy = {});

HeaderFacts check_nrrd(const std::string& path, const CheckPolicy& policy = {});
HeaderFacts check_metaimage(const std::string& path, const CheckPolicy& policy = {});
HeaderFacts check_nifti(const std::string& path, const CheckPolicy& policy = {});
HeaderFacts check_vtk_legacy(const std::string& path, const CheckPolicy& policy = {});
HeaderFacts check_tiff(const std::string& path, const CheckPolicy& policy = {});

}  // namespace fvr::detail
