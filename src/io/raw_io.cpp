// Headerless raw volumes: read with an explicit layout, written as float32 little-endian.
#include <cmath>
#include <fstream>
#include <limits>
#include <vector>

#include "common/sysmem.hpp"
#include "fvr/error.hpp"
#include "fvr/io.hpp"
#include "io/io_common.hpp"

namespace fvr {

VolumeHeader read_raw_header(const std::string& path, const RawLayout& layout) {
  const auto type = detail::parse_scalar_name(layout.voxel_type);
  if (!type)
    throw ArgumentError(
        path + ": unknown raw voxel type '" + layout.voxel_type +
        "' (use int8 uint8 int16 uint16 int32 uint32 int64 uint64 float32 float64)");
  detail::validate_geometry(layout.spacing, Vec3{0, 0, 0}, identity3(), path + " (raw layout)");
  const std::size_t tsize = detail::scalar_size(*type);
  const std::size_t n = detail::checked_argument_voxel_count(layout.dims, tsize, path);
  const std::uintmax_t data_bytes = static_cast<std::uintmax_t>(n) * tsize;
  if (layout.header_bytes > std::numeric_limits<std::uintmax_t>::max() - data_bytes)
    throw ArgumentError(path + ": raw header size is too large");
  const std::uintmax_t expected = layout.header_bytes + data_bytes;
  const std::uintmax_t actual = detail::regular_file_size(path);
  if (actual != expected)
    throw FormatError(path + ": file is " + std::to_string(actual) + " bytes but " +
                      std::to_string(layout.header_bytes) + " header bytes + " +
                      detail::dims_string(layout.dims) + " " + detail::scalar_name(*type) +
                      " voxels need " + std::to_string(expected) + " bytes");

  VolumeHeader h;
  h.info.format = "raw";
  h.info.component_type = detail::scalar_name(*type);
  h.info.files = {detail::real_path(path)};
  h.dims = layout.dims;
  h.spacing = layout.spacing;
  return h;
}

Volume read_raw(const std::string& path, const RawLayout& layout) {
  read_raw_header(path, layout);
  const auto type = detail::parse_scalar_name(layout.voxel_type);
  const std::size_t tsize = detail::scalar_size(*type);
  const std::size_t n = detail::checked_argument_voxel_count(layout.dims, tsize, path);
  detail::require_host_memory(n * sizeof(float),
                              "volume " + path + " (" + detail::dims_string(layout.dims) + ")");
  Volume v;
  v.dims = layout.dims;
  v.spacing = layout.spacing;
  v.data.resize(n);

  std::ifstream f(path, std::ios::binary);
  if (!f) throw FileError(path + ": cannot open for reading");
  f.seekg(static_cast<std::streamoff>(layout.header_bytes));
  // Convert in chunks so that the file's own type never needs a full-size buffer.
  const std::size_t chunk_voxels = (std::size_t{1} << 22) / tsize;
  std::vector<unsigned char> buf(chunk_voxels * tsize);
  const bool swap = detail::needs_swap(layout.big_endian);
  for (std::size_t done = 0; done < n;) {
    const std::size_t count = std::min(chunk_voxels, n - done);
    f.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(count * tsize));
    if (static_cast<std::size_t>(f.gcount()) != count * tsize)
      throw FileError(path + ": read failed after " + std::to_string(done) + " voxels");
    detail::convert_to_float(buf.data(), count, *type, swap, v.data.data() + done);
    done += count;
  }
  detail::validate_file_volume(v, path);
  detail::protect_inputs({detail::real_path(path)});
  return v;
}

namespace detail {

void write_raw_float(const Volume& v, const std::string& path) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw FileError("cannot create the file");
  const bool swap = needs_swap(false);
  if (!swap) {
    f.write(reinterpret_cast<const char*>(v.data.data()),
            static_cast<std::streamsize>(v.data.size() * sizeof(float)));
  } else {
    std::vector<unsigned char> buf(sizeof(float) * 4096);
    for (std::size_t done = 0; done < v.data.size();) {
      const std::size_t count = std::min<std::size_t>(4096, v.data.size() - done);
      for (std::size_t i = 0; i < count; ++i) {
        const auto* b = reinterpret_cast<const unsigned char*>(&v.data[done + i]);
        for (std::size_t k = 0; k < sizeof(float); ++k)
          buf[i * sizeof(float) + k] = b[sizeof(float) - 1 - k];
      }
      f.write(reinterpret_cast<const char*>(buf.data()),
              static_cast<std::streamsize>(count * sizeof(float)));
      done += count;
    }
  }
  f.close();
  if (!f) throw FileError("write failed (disk full?)");
}

}  // namespace detail
}  // namespace fvr
