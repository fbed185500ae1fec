// VTK XML image data (.vti), which ITK cannot read: pugixml for the XML, zlib for the blocks.
//
// A DataArray's bytes are a header of UInt32 or UInt64 words (header_type) followed by data:
// uncompressed, the header is the byte count; zlib-compressed, it is [nblocks, block size,
// size of the last block (0: full), compressed size of each block] and the blocks follow.
// The bytes live inline (format="binary": base64; "ascii": numbers) or in <AppendedData>
// (raw bytes or base64) at the array's offset after the "_" that starts it.
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <pugixml.hpp>
#include <sstream>
#include <vector>

#include "common/sysmem.hpp"
#include "fvr/error.hpp"
#include "io/io_common.hpp"

namespace fvr::detail {
namespace {

std::optional<ScalarType> vtk_type(const std::string& t) {
  static const std::pair<const char*, ScalarType> names[] = {
      {"Int8", ScalarType::int8},       {"UInt8", ScalarType::uint8},
      {"Int16", ScalarType::int16},     {"UInt16", ScalarType::uint16},
      {"Int32", ScalarType::int32},     {"UInt32", ScalarType::uint32},
      {"Int64", ScalarType::int64},     {"UInt64", ScalarType::uint64},
      {"Float32", ScalarType::float32}, {"Float64", ScalarType::float64}};
  for (const auto& [name, type] : names)
    if (t == name) return type;
  return std::nullopt;
}

// Decodes base64 text, skipping white space. Each '='-padded quantum ends one encoded run and
// decoding goes on after it: VTK encodes a compressed array's header and its data separately.
std::vector<unsigned char> base64_decode(const char* p, const char* end, const std::string& path) {
  static const auto table = [] {
    std::array<signed char, 256> t{};
    t.fill(-1);
    const char* abc = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    for (int i = 0; i < 64; ++i)
      t[static_cast<unsigned char>(abc[i])] = static_cast<signed char>(i);
    return t;
  }();
  std::vector<unsigned char> out;
  out.reserve(static_cast<std::size_t>(end - p) / 4 * 3);
  unsigned quad[4];
  int have = 0, pad = 0;
  for (; p != end; ++p) {
    const unsigned char c = static_cast<unsigned char>(*p);
    if (std::isspace(c)) continue;
    if (c == '=') {
      if (have < 2) throw Error(path + ": malformed base64 data");
      quad[have++] = 0;
      ++pad;
    } else {
      if (table[c] < 0 || pad > 0) throw Error(path + ": malformed base64 data");
      quad[have++] = static_cast<unsigned>(table[c]);
    }
    if (have == 4) {
      const unsigned v = (quad[0] << 18) | (quad[1] << 12) | (quad[2] << 6) | quad[3];
      out.push_back(static_cast<unsigned char>(v >> 16));
      if (pad < 2) out.push_back(static_cast<unsigned char>(v >> 8));
      if (pad < 1) out.push_back(static_cast<unsigned char>(v));
      have = pad = 0;
    }
  }
  if (have != 0) throw Error(path + ": truncated base64 data");
  return out;
}

struct Layout {
  std::string path;
  bool big_endian = false;
  bool header64 = false;
  bool zlib = false;
};

std::uint64_t read_word(const unsigned char* p, const Layout& l) {
  const std::size_t n = l.header64 ? 8 : 4;
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t k = l.big_endian ? i : n - 1 - i;
    v = (v << 8) | p[k];
  }
  return v;
}

// Decodes one array's header + data (available bytes [p, p + avail)) into exactly `expected`
// bytes. Returns a pointer to them: into `p` itself when uncompressed, else into `scratch`.
const unsigned char* decode_payload(const unsigned char* p, std::size_t avail, std::size_t expected,
                                    const Layout& l, std::vector<unsigned char>& scratch) {
  const std::size_t w = l.header64 ? 8 : 4;
  auto truncated = [&] { return Error(l.path + ": array data is truncated"); };
  if (avail < w) throw truncated();
  if (!l.zlib) {
    const std::uint64_t nbytes = read_word(p, l);
    if (nbytes != expected)
      throw Error(l.path + ": array holds " + std::to_string(nbytes) + " bytes, its extent needs " +
                  std::to_string(expected));
    if (avail - w < nbytes) throw truncated();
    return p + w;
  }
  if (avail < 3 * w) throw truncated();
  const std::uint64_t nblocks = read_word(p, l), block = read_word(p + w, l),
                      last = read_word(p + 2 * w, l);
  if (nblocks > (avail - 3 * w) / w) throw truncated();
  const std::uint64_t total = nblocks == 0 ? 0 : (nblocks - 1) * block + (last != 0 ? last : block);
  if (block == 0 && nblocks > 0) throw Error(l.path + ": zlib block size is 0");
  if (total != expected)
    throw Error(l.path + ": compressed array holds " + std::to_string(total) +
                " bytes, its extent needs " + std::to_string(expected));
  scratch.resize(expected);
  const unsigned char* src = p + (3 + nblocks) * w;
  std::size_t left = avail - (3 + nblocks) * w, out = 0;
  for (std::uint64_t b = 0; b < nblocks; ++b) {
    const std::uint64_t csize = read_word(p + (3 + b) * w, l);
    const std::uint64_t usize = (b + 1 == nblocks && last != 0) ? last : block;
    if (csize > left) throw truncated();
    uLongf got = static_cast<uLongf>(usize);
    const int rc = uncompress(scratch.data() + out, &got, src, static_cast<uLong>(csize));
    if (rc != Z_OK || got != usize)
      throw Error(l.path + ": zlib block " + std::to_string(b) + " does not inflate (" +
                  (rc == Z_OK ? std::string("wrong size") : std::string(zError(rc))) + ")");
    src += csize;
    left -= csize;
    out += usize;
  }
  return scratch.data();
}

std::vector<double> numbers(const char* text) {
  std::vector<double> v;
  std::istringstream in(text ? text : "");
  for (double x; in >> x;) v.push_back(x);
  return v;
}

}  // namespace

Volume read_vti(const std::string& path, VolumeFileInfo* info) {
  const std::uintmax_t file_size = regular_file_size(path);
  require_host_memory(static_cast<std::size_t>(file_size), "file " + path);
  std::string bytes;
  {
    std::ifstream f(path, std::ios::binary);
    bytes.resize(static_cast<std::size_t>(file_size));
    if (!f.read(bytes.data(), static_cast<std::streamsize>(bytes.size())))
      throw Error(path + ": read failed");
  }

  // Appended raw data is not XML: parse the text before it, closed by hand. Without appended
  // data the file is parsed in place (inline arrays can be most of a large file).
  pugi::xml_document doc;
  pugi::xml_parse_result parsed;
  std::size_t appended = std::string::npos;
  const std::size_t appended_end = bytes.size();
  const std::size_t tag = bytes.find("<AppendedData");
  if (tag != std::string::npos) {
    const std::size_t gt = bytes.find('>', tag);
    const std::size_t underscore = gt == std::string::npos ? gt : bytes.find('_', gt);
    if (underscore == std::string::npos) throw Error(path + ": malformed <AppendedData>");
    appended = underscore + 1;
    const std::string xml = bytes.substr(0, gt + 1) + "</AppendedData></VTKFile>";
    parsed = doc.load_buffer(xml.data(), xml.size());
  } else {
    parsed = doc.load_buffer_inplace(bytes.data(), bytes.size());
  }
  if (!parsed)
    throw Error(path + ": not valid XML (" + parsed.description() + " at byte " +
                std::to_string(parsed.offset) + ")");

  const pugi::xml_node root = doc.child("VTKFile");
  if (!root) throw Error(path + ": no <VTKFile> element");
  if (std::string(root.attribute("type").as_string()) != "ImageData")
    throw Error(path + ": VTK XML type is '" + root.attribute("type").as_string() +
                "', expected ImageData");
  Layout layout;
  layout.path = path;
  const std::string order = root.attribute("byte_order").as_string("LittleEndian");
  if (order != "LittleEndian" && order != "BigEndian")
    throw Error(path + ": unknown byte_order '" + order + "'");
  layout.big_endian = order == "BigEndian";
  const std::string header_type = root.attribute("header_type").as_string("UInt32");
  if (header_type != "UInt32" && header_type != "UInt64")
    throw Error(path + ": unknown header_type '" + header_type + "'");
  layout.header64 = header_type == "UInt64";
  const std::string compressor = root.attribute("compressor").as_string("");
  if (!compressor.empty() && compressor != "vtkZLibDataCompressor")
    throw Error(path + ": compressor " + compressor + " is not supported (only zlib)");
  layout.zlib = !compressor.empty();

  const pugi::xml_node image = root.child("ImageData");
  if (!image) throw Error(path + ": no <ImageData> element");
  const std::vector<double> whole = numbers(image.attribute("WholeExtent").as_string());
  if (whole.size() != 6) throw Error(path + ": WholeExtent must have 6 numbers");
  Volume v;
  for (int d = 0; d < 3; ++d)
    v.dims[d] = static_cast<std::int64_t>(whole[2 * d + 1] - whole[2 * d]) + 1;
  const std::vector<double> spacing = numbers(image.attribute("Spacing").as_string("1 1 1"));
  const std::vector<double> origin = numbers(image.attribute("Origin").as_string("0 0 0"));
  if (spacing.size() != 3 || origin.size() != 3)
    throw Error(path + ": Spacing and Origin must have 3 numbers");
  if (const pugi::xml_attribute dir = image.attribute("Direction")) {
    const std::vector<double> m = numbers(dir.as_string());
    if (m.size() != 9) throw Error(path + ": Direction must have 9 numbers");
    std::copy(m.begin(), m.end(), v.direction.begin());
  }
  for (int d = 0; d < 3; ++d) v.spacing[d] = spacing[d];
  // Origin is the point of extent index 0; fvr's voxel 0 is the extent's first index.
  for (int r = 0; r < 3; ++r) {
    v.origin[r] = origin[r];
    for (int c = 0; c < 3; ++c) v.origin[r] += v.direction[3 * r + c] * whole[2 * c] * spacing[c];
  }

  // Locate the arrays first, so that the memory check comes before any decoding.
  struct PieceArray {
    pugi::xml_node array;
    std::int64_t ext[6];
  };
  std::vector<PieceArray> pieces;
  std::optional<ScalarType> type;
  for (pugi::xml_node piece : image.children("Piece")) {
    PieceArray pa;
    const std::vector<double> e = numbers(piece.attribute("Extent").as_string());
    if (e.size() != 6) throw Error(path + ": Piece Extent must have 6 numbers");
    for (int i = 0; i < 6; ++i) pa.ext[i] = static_cast<std::int64_t>(e[i]);
    for (int d = 0; d < 3; ++d)
      if (pa.ext[2 * d] < whole[2 * d] || pa.ext[2 * d + 1] > whole[2 * d + 1] ||
          pa.ext[2 * d] > pa.ext[2 * d + 1])
        throw Error(path + ": Piece Extent lies outside WholeExtent");
    const pugi::xml_node pd = piece.child("PointData");
    const std::string active = pd.attribute("Scalars").as_string("");
    pugi::xml_node array;
    for (pugi::xml_node a : pd.children("DataArray")) {
      if (!array) array = a;  // no active Scalars: the first array
      if (!active.empty() && active == a.attribute("Name").as_string()) {
        array = a;
        break;
      }
    }
    if (!array) throw Error(path + ": a Piece has no PointData array");
    const int comps = array.attribute("NumberOfComponents").as_int(1);
    if (comps != 1)
      throw Error(path + ": array '" + array.attribute("Name").as_string() + "' has " +
                  std::to_string(comps) + " components per voxel; fvr needs one scalar");
    const std::string tname = array.attribute("type").as_string("");
    const auto t = vtk_type(tname);
    if (!t) throw Error(path + ": unsupported DataArray type '" + tname + "'");
    if (type && *type != *t) throw Error(path + ": pieces hold different voxel types");
    type = t;
    pa.array = array;
    pieces.push_back(pa);
  }
  if (pieces.empty()) throw Error(path + ": no <Piece> element");

  const std::size_t tsize = scalar_size(*type);
  const std::size_t n = checked_voxel_count(v.dims, tsize, path);
  if (info) {
    info->format = "VTI";
    info->component_type = scalar_name(*type);
    info->components = 1;
  }
  // The float volume, plus one decoded piece in the file's type.
  require_host_memory(n * (sizeof(float) + tsize), "volume " + path + " (" + dims_string(v.dims) +
                                                       " " + scalar_name(*type) + ")");
  v.data.assign(n, 0.0f);
  const bool swap = needs_swap(layout.big_endian);

  std::vector<unsigned char> decoded, scratch;
  std::vector<float> piece_values;
  for (const PieceArray& pa : pieces) {
    const Dims3 pd{pa.ext[1] - pa.ext[0] + 1, pa.ext[3] - pa.ext[2] + 1, pa.ext[5] - pa.ext[4] + 1};
    const std::size_t pn = checked_voxel_count(pd, tsize, path);
    const bool whole_piece = pn == n;
    float* dst = v.data.data();
    if (!whole_piece) {
      piece_values.resize(pn);
      dst = piece_values.data();
    }
    const std::string format = pa.array.attribute("format").as_string("ascii");
    if (format == "ascii") {
      const char* text = pa.array.child_value();
      char* end = nullptr;
      for (std::size_t i = 0; i < pn; ++i, text = end) {
        const double x = std::strtod(text, &end);
        if (end == text) throw Error(path + ": ascii array has fewer values than its extent");
        dst[i] = static_cast<float>(x);
      }
    } else {
      const unsigned char* raw = nullptr;
      if (format == "binary") {
        const char* text = pa.array.child_value();
        decoded = base64_decode(text, text + std::strlen(text), path);
        raw = decode_payload(decoded.data(), decoded.size(), pn * tsize, layout, scratch);
      } else if (format == "appended") {
        if (appended == std::string::npos)
          throw Error(path + ": array is appended but the file has no <AppendedData>");
        const pugi::xml_attribute off = pa.array.attribute("offset");
        if (!off) throw Error(path + ": appended array has no offset");
        const std::size_t start = appended + off.as_ullong();
        if (start >= appended_end) throw Error(path + ": appended array offset is past the end");
        const std::string encoding =
            root.child("AppendedData").attribute("encoding").as_string("raw");
        if (encoding == "raw") {
          raw = decode_payload(reinterpret_cast<const unsigned char*>(bytes.data()) + start,
                               appended_end - start, pn * tsize, layout, scratch);
        } else if (encoding == "base64") {
          std::size_t stop = bytes.find('<', start);
          if (stop == std::string::npos) stop = appended_end;
          decoded = base64_decode(bytes.data() + start, bytes.data() + stop, path);
          raw = decode_payload(decoded.data(), decoded.size(), pn * tsize, layout, scratch);
        } else {
          throw Error(path + ": unknown AppendedData encoding '" + encoding + "'");
        }
      } else {
        throw Error(path + ": unknown DataArray format '" + format + "'");
      }
      convert_to_float(raw, pn, *type, swap, dst);
      decoded = {};
    }
    if (!whole_piece) {
      const std::int64_t ox = pa.ext[0] - static_cast<std::int64_t>(whole[0]),
                         oy = pa.ext[2] - static_cast<std::int64_t>(whole[2]),
                         oz = pa.ext[4] - static_cast<std::int64_t>(whole[4]);
      for (std::int64_t k = 0; k < pd[2]; ++k)
        for (std::int64_t j = 0; j < pd[1]; ++j)
          std::copy_n(piece_values.data() + pd[0] * (j + pd[1] * k), pd[0],
                      &v.at(ox, oy + j, oz + k));
    }
  }
  return v;
}

}  // namespace fvr::detail
