#pragma once
/// \file io.hpp
/// Reading volumes and writing images.
///
/// Volumes: NRRD (.nrrd, .nhdr, detached and multi-file), MetaImage (.mha, .mhd), NIfTI (.nii,
/// .nii.gz), DICOM series (a directory), TIFF stacks (.tif, .tiff), VTK legacy (.vtk) through
/// ITK; VTK XML image data (.vti: raw, base64, appended, zlib) through pugixml and zlib; and
/// headerless raw with explicit layout. Every voxel type converts to float32.
///
/// Output files are written to a temporary name beside the target and renamed into place, so a
/// failure never leaves a partial file.
#include <cstddef>
#include <string>
#include <vector>

#include "fvr/image.hpp"
#include "fvr/types.hpp"
#include "fvr/volume.hpp"

namespace fvr {

/// What the file header said, for `fvr info`.
struct VolumeFileInfo {
  std::string format;          ///< e.g. "NRRD", "MetaImage", "NIfTI", "DICOM", "VTI", "raw"
  std::string component_type;  ///< e.g. "uint8", "int16", "float32"
  int components = 1;
};

/// Layout of a headerless raw file.
struct RawLayout {
  Dims3 dims{0, 0, 0};
  std::string voxel_type = "float32";  ///< int8 uint8 int16 uint16 int32 uint32 float32 float64
  Vec3 spacing{1.0, 1.0, 1.0};
  bool big_endian = false;
  std::size_t header_bytes = 0;  ///< bytes to skip at the start
};

/// Reads a volume by its extension (or a directory as a DICOM series). Checks the header's size
/// against available memory before reading the voxels, rejects multi-component images and
/// non-finite voxels, and throws fvr::Error with one line naming the file on any problem.
Volume read_volume(const std::string& path, VolumeFileInfo* info = nullptr);

/// Reads a headerless raw file; the file size must equal header_bytes + voxels * type size.
Volume read_raw(const std::string& path, const RawLayout& layout);

/// Writes a volume as float32 (NRRD, MetaImage, NIfTI or TIFF by extension; .raw writes only
/// the voxels, little-endian).
void write_volume(const Volume& v, const std::string& path);

/// Writes one float32 image keeping its geometry (pixel spacing, centred origin): .nrrd, .nhdr,
/// .mha, .mhd, .tif/.tiff. A .png path is rejected here: use write_png.
void write_image(const Image& img, const std::string& path);

/// Writes a batch as one 3D file (W x H x count), same formats as write_image.
void write_stack(const ImageStack& stack, const std::string& path);

/// Writes display values in [0, 1] as an 8- or 16-bit grey PNG (row 0 at the top).
void write_png(const std::vector<float>& values01, int width, int height, const std::string& path,
               int bits = 8);

/// Writes 8-bit RGB pixels (3 bytes a pixel, row 0 at the top) as a colour PNG, e.g. a screenshot.
void write_png_rgb8(const std::vector<unsigned char>& rgb, int width, int height,
                    const std::string& path);

/// Throws fvr::Error unless a file can be created at `path` (its folder exists and is
/// writable, and the path is not a directory). Creates nothing. Call before long work.
void check_writable(const std::string& path);

/// Lower-case extension of a path, with ".gz" kept as part of it (".nii.gz").
std::string file_extension(const std::string& path);

}  // namespace fvr
