// Format dispatch, output staging and the small helpers every reader and writer shares.
#include "io/io_common.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <system_error>
#include <vector>

#include "fvr/error.hpp"
#include "fvr/image.hpp"
#include "fvr/io.hpp"

namespace fs = std::filesystem;

namespace fvr {
namespace detail {

std::size_t scalar_size(ScalarType t) {
  switch (t) {
    case ScalarType::int8:
    case ScalarType::uint8:
      return 1;
    case ScalarType::int16:
    case ScalarType::uint16:
      return 2;
    case ScalarType::int32:
    case ScalarType::uint32:
    case ScalarType::float32:
      return 4;
    case ScalarType::int64:
    case ScalarType::uint64:
    case ScalarType::float64:
      return 8;
  }
  return 0;
}

const char* scalar_name(ScalarType t) {
  switch (t) {
    case ScalarType::int8:
      return "int8";
    case ScalarType::uint8:
      return "uint8";
    case ScalarType::int16:
      return "int16";
    case ScalarType::uint16:
      return "uint16";
    case ScalarType::int32:
      return "int32";
    case ScalarType::uint32:
      return "uint32";
    case ScalarType::int64:
      return "int64";
    case ScalarType::uint64:
      return "uint64";
    case ScalarType::float32:
      return "float32";
    case ScalarType::float64:
      return "float64";
  }
  return "?";
}

std::optional<ScalarType> parse_scalar_name(const std::string& name) {
  for (ScalarType t : {ScalarType::int8, ScalarType::uint8, ScalarType::int16, ScalarType::uint16,
                       ScalarType::int32, ScalarType::uint32, ScalarType::int64, ScalarType::uint64,
                       ScalarType::float32, ScalarType::float64}) {
    if (name == scalar_name(t)) return t;
  }
  return std::nullopt;
}

namespace {

template <typename T>
void convert_typed(const unsigned char* src, std::size_t n, bool swap, float* dst) {
  unsigned char b[sizeof(T)];
  for (std::size_t i = 0; i < n; ++i, src += sizeof(T)) {
    std::memcpy(b, src, sizeof(T));
    if (swap) std::reverse(b, b + sizeof(T));
    T v;
    std::memcpy(&v, b, sizeof(T));
    dst[i] = static_cast<float>(v);
  }
}

}  // namespace

void convert_to_float(const unsigned char* src, std::size_t n, ScalarType t, bool swap,
                      float* dst) {
  switch (t) {
    case ScalarType::int8:
      return convert_typed<std::int8_t>(src, n, false, dst);
    case ScalarType::uint8:
      return convert_typed<std::uint8_t>(src, n, false, dst);
    case ScalarType::int16:
      return convert_typed<std::int16_t>(src, n, swap, dst);
    case ScalarType::uint16:
      return convert_typed<std::uint16_t>(src, n, swap, dst);
    case ScalarType::int32:
      return convert_typed<std::int32_t>(src, n, swap, dst);
    case ScalarType::uint32:
      return convert_typed<std::uint32_t>(src, n, swap, dst);
    case ScalarType::int64:
      return convert_typed<std::int64_t>(src, n, swap, dst);
    case ScalarType::uint64:
      return convert_typed<std::uint64_t>(src, n, swap, dst);
    case ScalarType::float32:
      return convert_typed<float>(src, n, swap, dst);
    case ScalarType::float64:
      return convert_typed<double>(src, n, swap, dst);
  }
}

bool needs_swap(bool file_big_endian) {
  return file_big_endian != (std::endian::native == std::endian::big);
}

std::size_t checked_voxel_count(const Dims3& dims, std::size_t bytes_per_voxel,
                                const std::string& what) {
  if (dims[0] <= 0 || dims[1] <= 0 || dims[2] <= 0)
    throw Error(what + ": dimensions " + std::to_string(dims[0]) + " x " + std::to_string(dims[1]) +
                " x " + std::to_string(dims[2]) + " are not all positive");
  // Keep every byte count derived from the voxel count (float32 copy, file type) in range.
  const std::size_t per = std::max<std::size_t>(bytes_per_voxel, sizeof(float));
  const std::size_t limit = std::numeric_limits<std::size_t>::max() / per;
  std::size_t n = 1;
  for (std::int64_t d : dims) {
    if (static_cast<std::uint64_t>(d) > limit / n)
      throw Error(what + ": dimensions " + dims_string(dims) + " are too large");
    n *= static_cast<std::size_t>(d);
  }
  return n;
}

std::string one_line(const std::string& s) {
  std::string out;
  bool space = false;
  for (char c : s) {
    if (std::isspace(static_cast<unsigned char>(c))) {
      space = !out.empty();
      continue;
    }
    if (space) out += ' ';
    space = false;
    out += c;
  }
  return out;
}

std::string dims_string(const Dims3& d) {
  return std::to_string(d[0]) + "x" + std::to_string(d[1]) + "x" + std::to_string(d[2]);
}

std::uintmax_t regular_file_size(const std::string& path) {
  require_readable_file(path);
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) throw Error(path + ": cannot get the file size: " + ec.message());
  return size;
}

void require_readable_file(const std::string& path) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) throw Error(path + ": no such file");
  if (fs::is_directory(st)) throw Error(path + ": is a folder, expected a file");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(path + ": cannot open for reading: " + std::strerror(errno));
}

StagedOutput::StagedOutput(const std::string& target) : target_(target) {
  check_writable(target);
  fs::path dir = target_.parent_path();
  if (dir.empty()) dir = ".";
  static std::atomic<unsigned> counter{0};
  for (int attempt = 0;; ++attempt) {
    std::string name = ".";  // hidden, and named after the target for whoever finds it
    name += target_.filename().string();
    name += ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter.fetch_add(1));
    const fs::path candidate = dir / name;
    std::error_code ec;
    if (fs::create_directory(candidate, ec)) {
      stage_ = candidate;
      return;
    }
    if (ec || attempt > 100)
      throw Error(target + ": cannot create a temporary folder in " + dir.string() + ": " +
                  (ec ? ec.message() : std::string("name collisions")));
  }
}

StagedOutput::~StagedOutput() {
  std::error_code ec;
  if (!stage_.empty()) fs::remove_all(stage_, ec);
}

void StagedOutput::commit() {
  fs::path dir = target_.parent_path();
  if (dir.empty()) dir = ".";
  const fs::path main = stage_ / target_.filename();
  if (!fs::is_regular_file(main)) throw Error(target_.string() + ": the writer produced no file");
  // Detached data files first, so that the header never points at a missing file.
  std::vector<fs::path> moved;
  auto move = [&](const fs::path& from) {
    std::error_code ec;
    fs::rename(from, dir / from.filename(), ec);
    if (ec) {
      for (const fs::path& m : moved) fs::remove(m, ec);
      throw Error(target_.string() + ": cannot move the finished file into place: " + ec.message());
    }
    moved.push_back(dir / from.filename());
  };
  std::vector<fs::path> others;
  for (const fs::directory_entry& e : fs::directory_iterator(stage_))
    if (e.path() != main) others.push_back(e.path());
  for (const fs::path& p : others) move(p);
  move(main);
}

}  // namespace detail

// ---- public API --------------------------------------------------------------------------------

std::string file_extension(const std::string& path) {
  const fs::path name = fs::path(path).filename();
  auto lower = [](std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
  };
  std::string ext = lower(name.extension().string());
  if (ext == ".gz") ext = lower(name.stem().extension().string()) + ext;
  return ext;
}

void check_writable(const std::string& path) {
  if (path.empty()) throw Error("output path is empty");
  const fs::path p(path);
  std::error_code ec;
  if (fs::is_directory(p, ec)) throw Error(path + ": is a folder, expected a file name");
  if (p.filename().empty()) throw Error(path + ": has no file name");
  fs::path dir = p.parent_path();
  if (dir.empty()) dir = ".";
  if (!fs::exists(dir, ec)) throw Error(path + ": folder " + dir.string() + " does not exist");
  if (!fs::is_directory(dir, ec)) throw Error(path + ": " + dir.string() + " is not a folder");
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw Error(path + ": folder " + dir.string() + " is not writable");
}

Volume read_volume(const std::string& path, VolumeFileInfo* info) {
  if (path.empty()) throw Error("volume path is empty");
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) throw Error(path + ": no such file or folder");

  VolumeFileInfo local;
  Volume v;
  if (fs::is_directory(st)) {
    v = detail::read_itk(path, &local);
  } else {
    const std::string ext = file_extension(path);
    if (ext == ".vti") {
      v = detail::read_vti(path, &local);
    } else if (ext == ".nrrd" || ext == ".nhdr" || ext == ".mha" || ext == ".mhd" ||
               ext == ".nii" || ext == ".nii.gz" || ext == ".tif" || ext == ".tiff" ||
               ext == ".vtk" || ext == ".dcm") {
      v = detail::read_itk(path, &local);
    } else if (ext == ".raw") {
      throw Error(path +
                  ": a .raw file has no header; give its layout (dims, voxel type, "
                  "byte order) to read it as raw");
    } else {
      throw Error(path + ": unknown volume format '" + ext +
                  "' (known: .nrrd .nhdr .mha .mhd .nii .nii.gz .vti .vtk .tif .tiff .dcm, "
                  "a DICOM folder, or raw with an explicit layout)");
    }
  }
  validate_volume(v, path);
  if (info) *info = local;
  return v;
}

namespace {

// Runs a writer on a staged path; its errors (which name no path) get the target's name.
template <typename Write>
void staged_write(const std::string& path, Write&& write) {
  detail::StagedOutput out(path);
  try {
    write(out.path());
  } catch (const Error& e) {
    throw Error(path + ": " + e.what());
  }
  out.commit();
}

void check_spacing(const std::string& path, const Vec3& s) {
  for (double x : s)
    if (!(std::isfinite(x) && x > 0))
      throw Error(path + ": spacing " + std::to_string(s[0]) + ", " + std::to_string(s[1]) + ", " +
                  std::to_string(s[2]) + " is not positive and finite");
}

void check_image_format(const std::string& path) {
  check_writable(path);
  const std::string ext = file_extension(path);
  if (ext == ".png")
    throw Error(path +
                ": PNG holds display values only; map the image to [0, 1] and use "
                "write_png, or choose .nrrd .mha .tif for float32 data");
  if (!detail::itk_can_write(ext))
    throw Error(path + ": cannot write images as '" + ext +
                "' (use .nrrd .nhdr .mha .mhd .nii .nii.gz .tif .tiff)");
}

}  // namespace

void write_volume(const Volume& v, const std::string& path) {
  check_writable(path);
  const std::size_t n = detail::checked_voxel_count(v.dims, sizeof(float), path);
  if (v.data.size() != n)
    throw Error(path + ": cannot write a volume of " + detail::dims_string(v.dims) + " with " +
                std::to_string(v.data.size()) + " values");
  check_spacing(path, v.spacing);
  const std::string ext = file_extension(path);
  if (ext != ".raw" && !detail::itk_can_write(ext))
    throw Error(path + ": cannot write volumes as '" + ext +
                "' (use .nrrd .nhdr .mha .mhd .nii .nii.gz .tif .tiff or .raw)");
  staged_write(path, [&](const std::string& staged) {
    if (ext == ".raw")
      detail::write_raw_float(v, staged);
    else
      detail::write_itk(staged, 3, v.dims, v.spacing, v.origin, v.direction, v.data.data());
  });
}

void write_image(const Image& img, const std::string& path) {
  check_image_format(path);
  const Dims3 size{img.width, img.height, 1};
  const std::size_t n = detail::checked_voxel_count(size, sizeof(float), path);
  if (img.pixels.size() != n)
    throw Error(path + ": image of " + std::to_string(img.width) + "x" +
                std::to_string(img.height) + " has " + std::to_string(img.pixels.size()) +
                " pixels");
  check_spacing(path, {img.du, img.dv, 1.0});
  // Origin at pixel 0 so that pixel (a, b) sits at ((a - floor(W/2)) du, (b - floor(H/2)) dv).
  const Vec3 origin{-static_cast<double>(img.width / 2) * img.du,
                    -static_cast<double>(img.height / 2) * img.dv, 0.0};
  staged_write(path, [&](const std::string& staged) {
    detail::write_itk(staged, 2, size, {img.du, img.dv, 1.0}, origin, identity3(),
                      img.pixels.data());
  });
}

void write_stack(const ImageStack& stack, const std::string& path) {
  check_image_format(path);
  const Dims3 size{stack.width, stack.height, stack.count};
  const std::size_t n = detail::checked_voxel_count(size, sizeof(float), path);
  if (stack.pixels.size() != n)
    throw Error(path + ": stack of " + detail::dims_string(size) + " has " +
                std::to_string(stack.pixels.size()) + " pixels");
  check_spacing(path, {stack.du, stack.dv, 1.0});
  const Vec3 origin{-static_cast<double>(stack.width / 2) * stack.du,
                    -static_cast<double>(stack.height / 2) * stack.dv, 0.0};
  staged_write(path, [&](const std::string& staged) {
    detail::write_itk(staged, 3, size, {stack.du, stack.dv, 1.0}, origin, identity3(),
                      stack.pixels.data());
  });
}

Image ImageStack::slice(int i) const {
  if (i < 0 || i >= count)
    throw Error("image stack: slice " + std::to_string(i) + " is out of range [0, " +
                std::to_string(count) + ")");
  const std::size_t per = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (pixels.size() < per * static_cast<std::size_t>(count))
    throw Error("image stack: " + std::to_string(pixels.size()) + " pixels for " +
                std::to_string(count) + " images of " + std::to_string(width) + "x" +
                std::to_string(height));
  Image img;
  img.width = width;
  img.height = height;
  img.du = du;
  img.dv = dv;
  const auto first =
      pixels.begin() + static_cast<std::ptrdiff_t>(per * static_cast<std::size_t>(i));
  img.pixels.assign(first, first + static_cast<std::ptrdiff_t>(per));
  return img;
}

}  // namespace fvr
