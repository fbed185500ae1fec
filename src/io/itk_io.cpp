// Every format read or written through ITK. ITK's headers are slow to compile, so they stay in
// this one file. Each format gets its own ImageIO object (no factory registration needed).
#include <itkGDCMImageIO.h>
#include <itkGDCMSeriesFileNames.h>
#include <itkImage.h>
#include <itkImageFileReader.h>
#include <itkImageFileWriter.h>
#include <itkImageSeriesReader.h>
#include <itkMetaImageIO.h>
#include <itkNiftiImageIO.h>
#include <itkNrrdImageIO.h>
#include <itkTIFFImageIO.h>
#include <itkVTKImageIO.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdarg>
#include <cstring>
#include <fstream>
#include <regex>
#include <sstream>
#include <vector>

#include "common/sysmem.hpp"
#include "fvr/error.hpp"
#include "io/io_common.hpp"

// ITK ships libtiff with its symbols prefixed "itk_"; its default warning handler prints every
// private ImageJ tag to stderr. Weak, so that an ITK built against the system libtiff still links
// (the call is then skipped).
extern "C" {
using FvrTiffHandler = void (*)(const char*, const char*, va_list);
FvrTiffHandler itk_TIFFSetWarningHandler(FvrTiffHandler) __attribute__((weak));
}

namespace fs = std::filesystem;

namespace fvr::detail {
namespace {

using Image3 = itk::Image<float, 3>;

void ignore_tiff_warning(const char*, const char*, va_list) {}

// fvr reports errors itself: no ITK or libtiff warnings on stderr.
void quiet_itk() {
  static const bool done = [] {
    itk::Object::GlobalWarningDisplayOff();
    if (itk_TIFFSetWarningHandler) itk_TIFFSetWarningHandler(&ignore_tiff_warning);
    return true;
  }();
  (void)done;
}

// ITK messages span lines and carry "itk::ERROR: Class(0x...): " prefixes: keep the words.
std::string itk_reason(const itk::ExceptionObject& e) {
  static const std::regex prefix(R"((itk::ERROR|ITK ERROR): *\w+\(0x[0-9a-fA-F]+\): *)");
  std::string s = one_line(std::regex_replace(std::string(e.GetDescription()), prefix, ""));
  if (s.size() > 400) s = s.substr(0, 400) + "...";
  return s;
}

std::string component_name(const itk::ImageIOBase& io) {
  using C = itk::IOComponentEnum;
  const C c = io.GetComponentType();
  const std::string bits = std::to_string(8 * io.GetComponentSize());
  switch (c) {
    case C::FLOAT:
    case C::DOUBLE:
      return "float" + bits;
    case C::UCHAR:
    case C::USHORT:
    case C::UINT:
    case C::ULONG:
    case C::ULONGLONG:
      return "uint" + bits;
    case C::CHAR:
    case C::SHORT:
    case C::INT:
    case C::LONG:
    case C::LONGLONG:
      return "int" + bits;
    default:
      return "unknown";
  }
}

// Checks what the header said before any voxel is read, fills `info` and reserves memory.
void check_header(const std::string& path, itk::ImageIOBase& io, const Image3& out,
                  const std::string& format, VolumeFileInfo* info) {
  info->format = format;
  info->component_type = component_name(io);
  info->components = static_cast<int>(io.GetNumberOfComponents());
  if (info->component_type == "unknown")
    throw Error(path + ": unsupported voxel type in the " + format + " header");
  if (info->components != 1)
    throw Error(path + ": has " + std::to_string(info->components) + " components per voxel (" +
                itk::ImageIOBase::GetPixelTypeAsString(io.GetPixelType()) +
                "); fvr needs one scalar per voxel");
  for (unsigned d = 3; d < io.GetNumberOfDimensions(); ++d)
    if (io.GetDimensions(d) > 1)
      throw Error(path + ": is a " + std::to_string(io.GetNumberOfDimensions()) + "D image (axis " +
                  std::to_string(d + 1) + " has " + std::to_string(io.GetDimensions(d)) +
                  " samples); fvr reads 3D volumes");
  const auto size = out.GetLargestPossibleRegion().GetSize();
  const Dims3 dims{static_cast<std::int64_t>(size[0]), static_cast<std::int64_t>(size[1]),
                   static_cast<std::int64_t>(size[2])};
  const std::size_t cs = io.GetComponentSize();
  const std::size_t n = checked_voxel_count(dims, cs, path);
  // ITK's float output, plus either its buffer in the file's type or fvr's float copy.
  require_host_memory(
      n * (sizeof(float) + std::max(cs, sizeof(float))),
      "volume " + path + " (" + dims_string(dims) + " " + info->component_type + ")");
}

Volume to_volume(const Image3& img) {
  Volume v;
  const auto size = img.GetLargestPossibleRegion().GetSize();
  for (int d = 0; d < 3; ++d) {
    v.dims[d] = static_cast<std::int64_t>(size[d]);
    v.spacing[d] = img.GetSpacing()[d];
    v.origin[d] = img.GetOrigin()[d];
    for (int c = 0; c < 3; ++c) v.direction[3 * d + c] = img.GetDirection()[d][c];
  }
  const float* p = img.GetBufferPointer();
  v.data.assign(p, p + v.voxel_count());
  return v;
}

// ---- ImageJ TIFF spacing ----------------------------------------------------------------------

// ImageJ stores its unit in the description and the resolution as pixels per that unit with
// ResolutionUnit "none", which ITK ignores; the z step is the description's "spacing=".
// Returns false when the file is not an ImageJ TIFF.
bool imagej_spacing(const std::string& path, Vec3& spacing) {
  std::ifstream f(path, std::ios::binary);
  unsigned char hdr[8];
  if (!f.read(reinterpret_cast<char*>(hdr), 8)) return false;
  const bool big = hdr[0] == 'M' && hdr[1] == 'M';
  if (!big && !(hdr[0] == 'I' && hdr[1] == 'I')) return false;
  auto u16 = [big](const unsigned char* b) {
    return static_cast<std::uint32_t>(big ? (b[0] << 8) | b[1] : (b[1] << 8) | b[0]);
  };
  auto u32 = [big](const unsigned char* b) {
    return big ? (std::uint32_t{b[0]} << 24) | (std::uint32_t{b[1]} << 16) |
                     (std::uint32_t{b[2]} << 8) | b[3]
               : (std::uint32_t{b[3]} << 24) | (std::uint32_t{b[2]} << 16) |
                     (std::uint32_t{b[1]} << 8) | b[0];
  };
  if (u16(hdr + 2) != 42) return false;  // classic TIFF only (ImageJ writes no BigTIFF)
  f.seekg(u32(hdr + 4));
  unsigned char nbuf[2];
  if (!f.read(reinterpret_cast<char*>(nbuf), 2)) return false;
  const std::uint32_t entries = u16(nbuf);
  std::vector<unsigned char> ifd(12 * std::size_t{entries});
  if (!f.read(reinterpret_cast<char*>(ifd.data()), static_cast<std::streamsize>(ifd.size())))
    return false;
  std::string description;
  double res[2] = {0, 0};
  for (std::uint32_t i = 0; i < entries; ++i) {
    const unsigned char* e = ifd.data() + 12 * i;
    const std::uint32_t tag = u16(e), type = u16(e + 2), count = u32(e + 4);
    if (tag == 270 && type == 2 && count > 0 && count < (1u << 20)) {
      description.resize(count);
      if (count <= 4) {
        std::memcpy(description.data(), e + 8, count);
      } else {
        f.seekg(u32(e + 8));
        if (!f.read(description.data(), count)) return false;
      }
    } else if ((tag == 282 || tag == 283) && type == 5 && count == 1) {
      unsigned char r[8];
      f.seekg(u32(e + 8));
      if (!f.read(reinterpret_cast<char*>(r), 8)) return false;
      const double den = u32(r + 4);
      if (den > 0) res[tag - 282] = u32(r) / den;
    }
  }
  if (description.rfind("ImageJ=", 0) != 0) return false;
  if (res[0] > 0) spacing[0] = 1.0 / res[0];
  if (res[1] > 0) spacing[1] = 1.0 / res[1];
  std::istringstream lines(description);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("spacing=", 0) == 0) {
      const double z = std::atof(line.c_str() + 8);
      if (std::isfinite(z) && z > 0) spacing[2] = z;
    }
  }
  return true;
}

// ---- reading ------------------------------------------------------------------------------------

Volume read_with(const std::string& path, itk::ImageIOBase* io, const std::string& format,
                 VolumeFileInfo* info, const std::string& shown = "") {
  const std::string& name = shown.empty() ? path : shown;
  auto reader = itk::ImageFileReader<Image3>::New();
  reader->SetImageIO(io);
  reader->SetFileName(path);
  try {
    reader->UpdateOutputInformation();
  } catch (const itk::ExceptionObject& e) {
    throw Error(name + ": cannot read the " + format + " header: " + itk_reason(e));
  }
  check_header(name, *io, *reader->GetOutput(), format, info);
  try {
    reader->Update();
  } catch (const itk::ExceptionObject& e) {
    throw Error(name + ": cannot read the " + format + " voxels: " + itk_reason(e));
  }
  return to_volume(*reader->GetOutput());
}

// A NRRD header field "key: value", or empty key for comments and key/value pairs.
std::pair<std::string, std::string> nrrd_field(const std::string& line) {
  if (line.empty() || line[0] == '#') return {};
  const auto colon = line.find(": ");
  if (colon == std::string::npos || line.find(":=") < colon) return {};
  return {line.substr(0, colon), line.substr(colon + 2)};
}

// A temporary folder removed at scope exit.
struct ScratchDir {
  fs::path path;
  ScratchDir() {
    static std::atomic<unsigned> counter{0};
    path = fs::temp_directory_path() /
           ("fvr-io-" + std::to_string(::getpid()) + "-" + std::to_string(counter.fetch_add(1)));
    fs::create_directories(path);
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// Some NRRD writers (VTK's headsq among them) give both "space" and per-axis "spacings", which
// the format forbids and ITK rejects. When "space" is the only space field it carries no
// geometry, so the file is read through a copy of its header without it, the data still read
// in place: relative data file names made absolute, attached data reached by "line skip".
// Returns false when this does not apply.
bool read_nrrd_without_space(const std::string& path, VolumeFileInfo* info, Volume& out) {
  std::ifstream f(path, std::ios::binary);
  std::vector<std::string> lines;
  for (std::string line; std::getline(f, line) && lines.size() < 10000;) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) break;
    lines.push_back(line);
  }
  if (lines.empty() || lines[0].rfind("NRRD", 0) != 0) return false;
  bool has_space = false, has_spacings = false, detached = false;
  for (const std::string& line : lines) {
    const auto [key, value] = nrrd_field(line);
    if (key == "space" || key == "space dimension") has_space = true;
    if (key == "spacings") has_spacings = true;
    if (key == "space directions" || key == "space origin" || key == "space units" ||
        key == "measurement frame")
      return false;
    if (key == "data file" || key == "datafile") detached = true;
  }
  if (!has_space || !has_spacings) return false;

  const fs::path dir = fs::absolute(fs::path(path)).parent_path();
  auto absolute = [&](const std::string& name) {
    return fs::path(name).is_absolute() ? name : (dir / name).string();
  };
  std::ostringstream hdr;
  bool in_list = false;
  long line_skip = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (in_list) {  // file names after "data file: LIST"
      hdr << absolute(lines[i]) << '\n';
      continue;
    }
    const auto [key, value] = nrrd_field(lines[i]);
    if (key == "space" || key == "space dimension") continue;
    if (key == "line skip" || key == "lineskip") {
      line_skip = std::atol(value.c_str());
      if (detached) hdr << lines[i] << '\n';
      continue;
    }
    if (key == "data file" || key == "datafile") {
      if (value.rfind("LIST", 0) == 0) {
        in_list = true;
        hdr << lines[i] << '\n';
      } else {
        // Single name, or "format min max step [subdim]": the name is the first word.
        const auto sp = value.find(' ');
        hdr << key << ": " << absolute(value.substr(0, sp))
            << (sp == std::string::npos ? "" : value.substr(sp)) << '\n';
      }
      continue;
    }
    hdr << lines[i] << '\n';
  }
  if (!detached) {
    // Attached data starts after the header lines and the blank line that ends them.
    hdr << "data file: " << fs::absolute(fs::path(path)).string() << '\n';
    hdr << "line skip: " << static_cast<long>(lines.size()) + 1 + line_skip << '\n';
  }

  ScratchDir scratch;
  const fs::path copy = scratch.path / "header.nhdr";
  {
    std::ofstream o(copy, std::ios::binary);
    o << hdr.str();
    if (!o) return false;
  }
  auto io = itk::NrrdImageIO::New();
  out = read_with(copy.string(), io, "NRRD", info, path);
  return true;
}

Volume read_nrrd(const std::string& path, VolumeFileInfo* info) {
  auto io = itk::NrrdImageIO::New();
  try {
    return read_with(path, io, "NRRD", info);
  } catch (const Error&) {
    Volume v;
    if (read_nrrd_without_space(path, info, v)) return v;
    throw;
  }
}

Volume read_dicom_series(const std::vector<std::string>& files, const std::string& shown,
                         VolumeFileInfo* info) {
  auto io = itk::GDCMImageIO::New();
  auto reader = itk::ImageSeriesReader<Image3>::New();
  reader->SetImageIO(io);
  reader->SetFileNames(files);
  try {
    reader->UpdateOutputInformation();
  } catch (const itk::ExceptionObject& e) {
    throw Error(shown + ": cannot read the DICOM series header: " + itk_reason(e));
  }
  check_header(shown, *io, *reader->GetOutput(), "DICOM", info);
  try {
    reader->Update();
  } catch (const itk::ExceptionObject& e) {
    throw Error(shown + ": cannot read the DICOM series voxels: " + itk_reason(e));
  }
  return to_volume(*reader->GetOutput());
}

// The series of a folder with the most files (the first such), or, given `member`, the series
// that holds that file. Empty when there is none.
std::vector<std::string> dicom_series(const std::string& dir, const std::string& member) {
  auto names = itk::GDCMSeriesFileNames::New();
  names->SetUseSeriesDetails(true);
  names->SetDirectory(dir);
  std::vector<std::string> best;
  std::error_code ec;
  for (const std::string& uid : names->GetSeriesUIDs()) {
    const std::vector<std::string>& files = names->GetFileNames(uid);
    if (!member.empty()) {
      for (const std::string& file : files)
        if (fs::equivalent(file, member, ec)) return files;
    } else if (files.size() > best.size()) {
      best = files;
    }
  }
  return best;
}

Volume read_dicom_dir(const std::string& dir, VolumeFileInfo* info) {
  std::vector<std::string> files;
  try {
    files = dicom_series(dir, "");
  } catch (const itk::ExceptionObject& e) {
    throw Error(dir + ": cannot scan the folder for DICOM files: " + itk_reason(e));
  }
  if (files.empty()) throw Error(dir + ": folder holds no DICOM series");
  return read_dicom_series(files, dir, info);
}

Volume read_dicom_file(const std::string& path, VolumeFileInfo* info) {
  // A file of a series stands for its whole series.
  std::vector<std::string> files;
  try {
    std::string dir = fs::path(path).parent_path().string();
    files = dicom_series(dir.empty() ? "." : dir, path);
  } catch (const itk::ExceptionObject&) {
    files.clear();
  }
  if (files.size() > 1) return read_dicom_series(files, path, info);
  auto io = itk::GDCMImageIO::New();
  return read_with(path, io, "DICOM", info);
}

template <unsigned D>
void write_typed(const std::string& path, itk::ImageIOBase* io, const Dims3& size,
                 const Vec3& spacing, const Vec3& origin, const Mat3& direction,
                 const float* data) {
  using Img = itk::Image<float, D>;
  auto img = Img::New();
  typename Img::SizeType sz;
  typename Img::SpacingType sp;
  typename Img::PointType org;
  typename Img::DirectionType dir;
  std::size_t n = 1;
  for (unsigned d = 0; d < D; ++d) {
    sz[d] = static_cast<itk::SizeValueType>(size[d]);
    sp[d] = spacing[d];
    org[d] = origin[d];
    for (unsigned c = 0; c < D; ++c) dir[d][c] = direction[3 * d + c];
    n *= static_cast<std::size_t>(size[d]);
  }
  img->SetRegions(sz);
  img->SetSpacing(sp);
  img->SetOrigin(org);
  img->SetDirection(dir);
  // The writer only reads the pixels: let the image use the caller's buffer without a copy.
  img->GetPixelContainer()->SetImportPointer(const_cast<float*>(data), n, false);
  auto writer = itk::ImageFileWriter<Img>::New();
  writer->SetImageIO(io);
  writer->SetFileName(path);
  writer->SetInput(img);
  writer->Update();
}

}  // namespace

Volume read_itk(const std::string& path, VolumeFileInfo* info) {
  quiet_itk();
  VolumeFileInfo local;
  if (!info) info = &local;
  std::error_code ec;
  if (fs::is_directory(path, ec)) return read_dicom_dir(path, info);
  require_readable_file(path);
  const std::string ext = file_extension(path);
  if (ext == ".nrrd" || ext == ".nhdr") return read_nrrd(path, info);
  if (ext == ".dcm") return read_dicom_file(path, info);
  if (ext == ".mha" || ext == ".mhd") {
    auto io = itk::MetaImageIO::New();
    return read_with(path, io, "MetaImage", info);
  }
  if (ext == ".nii" || ext == ".nii.gz") {
    auto io = itk::NiftiImageIO::New();
    return read_with(path, io, "NIfTI", info);
  }
  if (ext == ".vtk") {
    auto io = itk::VTKImageIO::New();
    return read_with(path, io, "VTK legacy", info);
  }
  if (ext == ".tif" || ext == ".tiff") {
    auto io = itk::TIFFImageIO::New();
    // Palette images hold their sample values as indices; a colour table is only display.
    io->SetExpandRGBPalette(false);
    Volume v = read_with(path, io, "TIFF", info);
    if (imagej_spacing(path, v.spacing)) info->format = "TIFF (ImageJ)";
    return v;
  }
  throw Error(path + ": no ITK reader for '" + ext + "'");
}

bool itk_can_write(const std::string& ext) {
  return ext == ".nrrd" || ext == ".nhdr" || ext == ".mha" || ext == ".mhd" || ext == ".nii" ||
         ext == ".nii.gz" || ext == ".tif" || ext == ".tiff";
}

void write_itk(const std::string& path, int ndim, const Dims3& size, const Vec3& spacing,
               const Vec3& origin, const Mat3& direction, const float* data) {
  quiet_itk();
  const std::string ext = file_extension(path);
  itk::ImageIOBase::Pointer io;
  if (ext == ".nrrd" || ext == ".nhdr")
    io = itk::NrrdImageIO::New();
  else if (ext == ".mha" || ext == ".mhd")
    io = itk::MetaImageIO::New();
  else if (ext == ".nii" || ext == ".nii.gz")
    io = itk::NiftiImageIO::New();
  else if (ext == ".tif" || ext == ".tiff")
    io = itk::TIFFImageIO::New();
  else
    throw Error("no ITK writer for '" + ext + "'");
  try {
    if (ndim == 2)
      write_typed<2>(path, io, size, spacing, origin, direction, data);
    else
      write_typed<3>(path, io, size, spacing, origin, direction, data);
  } catch (const itk::ExceptionObject& e) {
    // The staged path means nothing to the user: show its file name only.
    std::string reason = itk_reason(e);
    const std::string name = fs::path(path).filename().string();
    for (auto at = reason.find(path); at != std::string::npos; at = reason.find(path))
      reason.replace(at, path.size(), name);
    throw Error("ITK could not write it: " + reason);
  }
}

}  // namespace fvr::detail
