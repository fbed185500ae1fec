// VTK XML image data (.vti), which ITK cannot read: pugixml for the XML, zlib for the blocks.
//
// A DataArray's bytes are a header of UInt32 or UInt64 words (header_type) followed by data:
// uncompressed, the header is the byte count; zlib-compressed, it is [nblocks, block size,
// size of the last block (0: full), compressed size of each block] and the blocks follow.
// The bytes live inline (format="binary": base64; "ascii": numbers) or in <AppendedData>
// (raw bytes or base64) at the array's offset after the "_" that starts it.
//
// The file is hostile until proven otherwise: every size and offset from it is checked in
// 64-bit arithmetic that cannot wrap, every array is located and its header checked against
// the bytes actually present before the volume is allocated, and inflation is bounded by the
// declared size. Fuzzed by fuzz/fuzz_vti.cpp.
#include "io/vti_reader.hpp"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <pugixml.hpp>
#include <vector>

#include "common/sysmem.hpp"
#include "fvr/error.hpp"
#include "io/header_check.hpp"
#include "io/io_common.hpp"

namespace fvr::detail {
namespace {

constexpr std::size_t kMaxAttribute = 4096;  // characters of a numeric attribute
constexpr std::size_t kMaxPieces = 256;      // each may decode the rest of the file: bounded
// deflate cannot expand more than 1032:1 (258 bytes per 2 bits); a block claiming more is
// refused before anything is allocated for it.
constexpr std::uint64_t kMaxInflateRatio = 1032;

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

// File text for a message: at most 40 printable characters, quoted.
std::string quote(std::string_view s) {
  std::string out = "'";
  for (char c : s.substr(0, 40)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return out + (s.size() > 40 ? "...'" : "'");
}

std::optional<ScalarType> vtk_type(std::string_view t) {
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

struct Layout {
  std::string name;
  bool big_endian = false;
  bool header64 = false;
  bool zlib = false;
};

FormatError format_error(const Layout& l, const std::string& what) {
  return FormatError(l.name + ": " + what);
}

// Exactly `count` whitespace-separated finite numbers.
std::vector<double> numbers(const Layout& l, const char* what, std::string_view text,
                            std::size_t count) {
  auto bad = [&] {
    return format_error(l, std::string(what) + " must be " + std::to_string(count) +
                               " finite numbers, got " + quote(text));
  };
  if (text.size() > kMaxAttribute) throw bad();
  std::vector<double> v;
  for (std::size_t i = 0;;) {
    while (i < text.size() && is_space(text[i])) ++i;
    if (i == text.size()) break;
    std::size_t j = i;
    while (j < text.size() && !is_space(text[j])) ++j;
    const std::string tok(text.substr(i, j - i));
    char* end = nullptr;
    const double x = std::strtod(tok.c_str(), &end);
    if (end != tok.c_str() + tok.size() || !std::isfinite(x) || v.size() == count) throw bad();
    v.push_back(x);
    i = j;
  }
  if (v.size() != count) throw bad();
  return v;
}

// An unsigned decimal integer attribute (surrounding blanks allowed).
std::optional<std::uint64_t> parse_uint(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  std::uint64_t v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

using Extent = std::array<std::int64_t, 6>;

// "x0 x1 y0 y1 z0 z1": integers of VTK's int range, lo <= hi, at most limits::max_dim samples.
Extent parse_extent(const Layout& l, const char* what, std::string_view text) {
  const std::vector<double> e = numbers(l, what, text, 6);
  Extent out{};
  for (int i = 0; i < 6; ++i) {
    if (e[i] != std::floor(e[i]) || std::fabs(e[i]) > 2147483647.0)
      throw format_error(
          l, std::string(what) + " must be 6 integers of at most 2^31 in size, got " + quote(text));
    out[i] = static_cast<std::int64_t>(e[i]);
  }
  for (int d = 0; d < 3; ++d) {
    const std::int64_t n = out[2 * d + 1] - out[2 * d] + 1;
    if (n < 1 || n > limits::max_dim)
      throw format_error(l, std::string(what) + " " + quote(text) + " gives " + std::to_string(n) +
                                " samples along " + "xyz"[d] + " (1 to " +
                                std::to_string(limits::max_dim) + " allowed)");
  }
  return out;
}

// Decodes base64 text, skipping white space. Each '='-padded quantum ends one encoded run and
// decoding goes on after it: VTK encodes a compressed array's header and its data separately.
std::vector<unsigned char> base64_decode(const char* p, const char* end, const Layout& l) {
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
    if (is_space(static_cast<char>(c))) continue;
    if (c == '=') {
      if (have < 2) throw format_error(l, "malformed base64 data");
      quad[have++] = 0;
      ++pad;
    } else {
      if (table[c] < 0 || pad > 0) throw format_error(l, "malformed base64 data");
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
  if (have != 0) throw format_error(l, "truncated base64 data");
  return out;
}

std::uint64_t read_word(const unsigned char* p, const Layout& l) {
  const std::size_t n = l.header64 ? 8 : 4;
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t k = l.big_endian ? i : n - 1 - i;
    v = (v << 8) | p[k];
  }
  return v;
}

// One array's header + data, checked against the bytes present: [p, p + avail).
struct Payload {
  const unsigned char* p = nullptr;
  std::size_t avail = 0;
  std::uint64_t nblocks = 0, block = 0, last = 0;  // zlib only
};

// Checks the array's header against `expected` decoded bytes and the bytes present, in
// arithmetic that cannot wrap: after this, decode() reads and writes only inside its buffers.
Payload check_payload(const unsigned char* p, std::size_t avail, std::uint64_t expected,
                      const Layout& l) {
  const std::uint64_t w = l.header64 ? 8 : 4;
  auto truncated = [&] { return format_error(l, "array data is truncated"); };
  Payload pl{p, avail};
  if (avail < w) throw truncated();
  if (!l.zlib) {
    const std::uint64_t nbytes = read_word(p, l);
    if (nbytes != expected)
      throw format_error(l, "array holds " + std::to_string(nbytes) + " bytes, its extent needs " +
                                std::to_string(expected));
    if (avail - w < nbytes) throw truncated();
    return pl;
  }
  if (avail < 3 * w) throw truncated();
  pl.nblocks = read_word(p, l);
  pl.block = read_word(p + w, l);
  pl.last = read_word(p + 2 * w, l);
  if (pl.nblocks > (avail - 3 * w) / w) throw truncated();
  if (pl.nblocks > 0 && pl.block == 0) throw format_error(l, "zlib block size is 0");
  if (pl.last > pl.block)
    throw format_error(l, "zlib last block of " + std::to_string(pl.last) +
                              " bytes is larger than the block size " + std::to_string(pl.block));
  std::uint64_t total = 0;
  if (pl.nblocks > 0 && (__builtin_mul_overflow(pl.nblocks - 1, pl.block, &total) ||
                         __builtin_add_overflow(total, pl.last != 0 ? pl.last : pl.block, &total)))
    throw format_error(l, "zlib block sizes overflow (" + std::to_string(pl.nblocks) + " x " +
                              std::to_string(pl.block) + " bytes)");
  if (total != expected)
    throw format_error(l, "compressed array holds " + std::to_string(total) +
                              " bytes, its extent needs " + std::to_string(expected));
  std::uint64_t left = avail - (3 + pl.nblocks) * w;
  for (std::uint64_t b = 0; b < pl.nblocks; ++b) {
    const std::uint64_t csize = read_word(p + (3 + b) * w, l);
    const std::uint64_t usize = (b + 1 == pl.nblocks && pl.last != 0) ? pl.last : pl.block;
    if (csize > left) throw truncated();
    left -= csize;
    if (usize / kMaxInflateRatio > csize + 64)
      throw format_error(l, "zlib block " + std::to_string(b) + " of " + std::to_string(csize) +
                                " bytes cannot inflate to " + std::to_string(usize));
  }
  return pl;
}

// The checked array's data, exactly `expected` bytes: in the payload itself when uncompressed,
// else inflated into `scratch`.
const unsigned char* decode(const Payload& pl, std::size_t expected, const Layout& l,
                            std::vector<unsigned char>& scratch) {
  const std::size_t w = l.header64 ? 8 : 4;
  if (!l.zlib) return pl.p + w;
  scratch.resize(expected);
  const unsigned char* src = pl.p + (3 + pl.nblocks) * w;
  std::size_t out = 0;
  for (std::uint64_t b = 0; b < pl.nblocks; ++b) {
    const std::uint64_t csize = read_word(pl.p + (3 + b) * w, l);
    const std::uint64_t usize = (b + 1 == pl.nblocks && pl.last != 0) ? pl.last : pl.block;
    // uncompress writes at most `got` bytes: the declared block size bounds the inflation.
    uLongf got = static_cast<uLongf>(usize);
    const int rc = uncompress(scratch.data() + out, &got, src, static_cast<uLong>(csize));
    if (rc != Z_OK || got != usize)
      throw format_error(l, "zlib block " + std::to_string(b) + " does not inflate (" +
                                (rc == Z_OK          ? std::string("wrong size")
                                 : rc == Z_BUF_ERROR ? std::string("more data than declared")
                                                     : std::string(zError(rc))) +
                                ")");
    src += csize;
    out += usize;
  }
  return scratch.data();
}

// One piece's array, located and checked before anything is allocated for the volume.
struct Piece {
  Extent ext{};
  Dims3 dims{};
  std::size_t n = 0;
  std::string format;
  const char* text = nullptr;          // ascii
  std::vector<unsigned char> decoded;  // base64 (inline or appended)
  Payload payload;                     // binary / appended
};

std::uint64_t mul_sat(std::uint64_t a, std::uint64_t b) {
  std::uint64_t r = 0;
  return __builtin_mul_overflow(a, b, &r) ? std::numeric_limits<std::uint64_t>::max() : r;
}

}  // namespace

Volume read_vti_buffer(std::string_view bytes, const std::string& name, VolumeFileInfo* info,
                       const std::function<void(const VolumeHeader&)>& on_header) {
  Layout layout;
  layout.name = name;
  const Layout& l = layout;

  // pugixml skips text outside the root element: a file that does not start with markup is
  // garbage, not VTI.
  std::string_view start = bytes;
  if (start.substr(0, 3) == "\xEF\xBB\xBF") start.remove_prefix(3);  // UTF-8 byte order mark
  while (!start.empty() && is_space(start.front())) start.remove_prefix(1);
  if (start.empty() || start.front() != '<') throw format_error(l, "not an XML file");

  // Appended raw data is not XML: parse the text before it, closed by hand.
  pugi::xml_document doc;
  pugi::xml_parse_result parsed;
  std::size_t appended = std::string::npos;
  const std::size_t tag = bytes.find("<AppendedData");
  if (tag != std::string::npos) {
    const std::size_t gt = bytes.find('>', tag);
    const std::size_t underscore = gt == std::string::npos ? gt : bytes.find('_', gt);
    if (underscore == std::string::npos) throw format_error(l, "malformed <AppendedData>");
    appended = underscore + 1;
    std::string xml(bytes.substr(0, gt + 1));
    xml += "</AppendedData></VTKFile>";
    parsed = doc.load_buffer(xml.data(), xml.size());
  } else {
    parsed = doc.load_buffer(bytes.data(), bytes.size());
  }
  if (!parsed)
    throw format_error(l, std::string("not valid XML (") + parsed.description() + " at byte " +
                              std::to_string(parsed.offset) + ")");

  const pugi::xml_node root = doc.child("VTKFile");
  if (!root) throw format_error(l, "no <VTKFile> element");
  const std::string_view file_type = root.attribute("type").as_string();
  if (file_type != "ImageData")
    throw format_error(l, "VTK XML type is " + quote(file_type) + ", expected ImageData");
  const std::string_view order = root.attribute("byte_order").as_string("LittleEndian");
  if (order != "LittleEndian" && order != "BigEndian")
    throw format_error(l, "unknown byte_order " + quote(order));
  layout.big_endian = order == "BigEndian";
  const std::string_view header_type = root.attribute("header_type").as_string("UInt32");
  if (header_type != "UInt32" && header_type != "UInt64")
    throw format_error(l, "unknown header_type " + quote(header_type));
  layout.header64 = header_type == "UInt64";
  const std::string_view compressor = root.attribute("compressor").as_string("");
  if (!compressor.empty() && compressor != "vtkZLibDataCompressor")
    throw format_error(l, "compressor " + quote(compressor) + " is not supported (only zlib)");
  layout.zlib = !compressor.empty();

  const pugi::xml_node image = root.child("ImageData");
  if (!image) throw format_error(l, "no <ImageData> element");
  const Extent whole = parse_extent(l, "WholeExtent", image.attribute("WholeExtent").as_string());
  Volume v;
  for (int d = 0; d < 3; ++d) v.dims[d] = whole[2 * d + 1] - whole[2 * d] + 1;
  const std::vector<double> spacing =
      numbers(l, "Spacing", image.attribute("Spacing").as_string("1 1 1"), 3);
  const std::vector<double> origin =
      numbers(l, "Origin", image.attribute("Origin").as_string("0 0 0"), 3);
  if (const pugi::xml_attribute dir = image.attribute("Direction")) {
    const std::vector<double> m = numbers(l, "Direction", dir.as_string(), 9);
    std::copy(m.begin(), m.end(), v.direction.begin());
  }
  // The bounds every reader applies (io_common.hpp), before any size is derived from them.
  validate_geometry({spacing[0], spacing[1], spacing[2]}, {origin[0], origin[1], origin[2]},
                    v.direction, l.name);
  for (int d = 0; d < 3; ++d) v.spacing[d] = spacing[d];
  // Origin is the point of extent index 0; fvr's voxel 0 is the extent's first index.
  for (int r = 0; r < 3; ++r) {
    v.origin[r] = origin[r];
    for (int c = 0; c < 3; ++c)
      v.origin[r] += v.direction[3 * r + c] * static_cast<double>(whole[2 * c]) * spacing[c];
    if (!(std::fabs(v.origin[r]) <= limits::max_abs_origin))
      throw format_error(l, "the first voxel of WholeExtent lies beyond 1e12 from the origin");
  }

  // Pass 1: locate every array and check its header against the bytes present, so that a
  // short or lying file fails before the volume is allocated.
  std::vector<Piece> pieces;
  std::optional<ScalarType> type;
  std::uint64_t piece_voxels = 0;
  for (pugi::xml_node node : image.children("Piece")) {
    if (pieces.size() == kMaxPieces)
      throw format_error(l, "more than " + std::to_string(kMaxPieces) + " <Piece> elements");
    Piece pc;
    pc.ext = parse_extent(l, "Piece Extent", node.attribute("Extent").as_string());
    for (int d = 0; d < 3; ++d) {
      if (pc.ext[2 * d] < whole[2 * d] || pc.ext[2 * d + 1] > whole[2 * d + 1])
        throw format_error(l, "Piece Extent lies outside WholeExtent");
      pc.dims[d] = pc.ext[2 * d + 1] - pc.ext[2 * d] + 1;
    }
    for (const Piece& other : pieces) {
      bool overlap = true;
      for (int d = 0; d < 3; ++d)
        overlap = overlap && pc.ext[2 * d] <= other.ext[2 * d + 1] &&
                  other.ext[2 * d] <= pc.ext[2 * d + 1];
      if (overlap) throw format_error(l, "two Pieces overlap");
    }
    const pugi::xml_node pd = node.child("PointData");
    const std::string_view active = pd.attribute("Scalars").as_string("");
    pugi::xml_node array;
    for (pugi::xml_node a : pd.children("DataArray")) {
      if (!array) array = a;  // no active Scalars: the first array
      if (!active.empty() && active == a.attribute("Name").as_string()) {
        array = a;
        break;
      }
    }
    if (!array) throw format_error(l, "a Piece has no PointData array");
    const std::string_view aname = array.attribute("Name").as_string();
    if (const pugi::xml_attribute c = array.attribute("NumberOfComponents")) {
      const auto comps = parse_uint(c.as_string());
      if (!comps) throw format_error(l, "bad NumberOfComponents " + quote(c.as_string()));
      if (*comps != 1)
        throw format_error(l, "array " + quote(aname) + " has " + std::to_string(*comps) +
                                  " components per voxel; fvr needs one scalar");
    }
    const std::string_view tname = array.attribute("type").as_string("");
    const auto t = vtk_type(tname);
    if (!t) throw format_error(l, "unsupported DataArray type " + quote(tname));
    if (type && *type != *t) throw format_error(l, "pieces hold different voxel types");
    type = t;
    pc.n = checked_voxel_count(pc.dims, scalar_size(*t), name);
    piece_voxels += pc.n;  // each piece lies inside the whole extent: no overflow

    const std::uint64_t expected = static_cast<std::uint64_t>(pc.n) * scalar_size(*t);
    pc.format = array.attribute("format").as_string("ascii");
    if (pc.format == "ascii") {
      pc.text = array.child_value();
      // n values need at least 2n - 1 characters: a cheap bound before the real parse.
      if (std::strlen(pc.text) / 2 + 1 < pc.n)
        throw format_error(l, "ascii array has fewer values than its extent");
    } else if (pc.format == "binary") {
      const char* text = array.child_value();
      pc.decoded = base64_decode(text, text + std::strlen(text), l);
      pc.payload = check_payload(pc.decoded.data(), pc.decoded.size(), expected, l);
    } else if (pc.format == "appended") {
      if (appended == std::string::npos)
        throw format_error(l, "array is appended but the file has no <AppendedData>");
      const pugi::xml_attribute off = array.attribute("offset");
      const auto offset = parse_uint(off.as_string());
      if (!off || !offset) throw format_error(l, "appended array has no valid offset");
      if (*offset >= bytes.size() - appended)
        throw format_error(l, "appended array offset is past the end");
      const std::size_t start = appended + static_cast<std::size_t>(*offset);
      const std::string_view encoding =
          root.child("AppendedData").attribute("encoding").as_string("raw");
      if (encoding == "raw") {
        pc.payload = check_payload(reinterpret_cast<const unsigned char*>(bytes.data()) + start,
                                   bytes.size() - start, expected, l);
      } else if (encoding == "base64") {
        std::size_t stop = bytes.find('<', start);
        if (stop == std::string::npos) stop = bytes.size();
        pc.decoded = base64_decode(bytes.data() + start, bytes.data() + stop, l);
        pc.payload = check_payload(pc.decoded.data(), pc.decoded.size(), expected, l);
      } else {
        throw format_error(l, "unknown AppendedData encoding " + quote(encoding));
      }
    } else {
      throw format_error(l, "unknown DataArray format " + quote(pc.format));
    }
    pieces.push_back(std::move(pc));
  }
  if (pieces.empty()) throw format_error(l, "no <Piece> element");

  const std::size_t tsize = scalar_size(*type);
  const std::size_t n = checked_voxel_count(v.dims, tsize, name);
  // Pieces lie inside the whole extent and do not overlap: equal counts mean they cover it.
  if (piece_voxels != n)
    throw format_error(l, "the Pieces hold " + std::to_string(piece_voxels) +
                              " voxels, WholeExtent needs " + std::to_string(n));
  if (mul_sat(n, tsize) > limits::max_data_bytes)
    throw format_error(l, "WholeExtent " + dims_string(v.dims) + " declares more than 4 TiB");
  if (info) {
    info->format = "VTI";
    info->component_type = scalar_name(*type);
    info->components = 1;
  }
  if (on_header) {
    VolumeHeader h;
    if (info) h.info = *info;
    h.info.format = "VTI";
    h.info.component_type = scalar_name(*type);
    h.dims = v.dims;
    h.spacing = v.spacing;
    h.origin = v.origin;
    h.direction = v.direction;
    on_header(h);
  }
  // The float volume, plus one inflated piece in the file's type (n * tsize <= 4 TiB: the
  // sum cannot wrap).
  require_host_memory(n * (sizeof(float) + tsize), "volume " + name + " (" + dims_string(v.dims) +
                                                       " " + scalar_name(*type) + ")");
  v.data.assign(n, 0.0f);
  const bool swap = needs_swap(layout.big_endian);

  // Pass 2: decode.
  std::vector<unsigned char> scratch;
  std::vector<float> piece_values;
  for (Piece& pc : pieces) {
    const bool whole_piece = pc.n == n;
    float* dst = v.data.data();
    if (!whole_piece) {
      piece_values.resize(pc.n);
      dst = piece_values.data();
    }
    if (pc.format == "ascii") {
      const char* text = pc.text;
      char* end = nullptr;
      for (std::size_t i = 0; i < pc.n; ++i, text = end) {
        const double x = std::strtod(text, &end);
        if (end == text) throw format_error(l, "ascii array has fewer values than its extent");
        dst[i] = static_cast<float>(x);
      }
      while (is_space(*text)) ++text;
      if (*text != '\0')
        throw format_error(l, "ascii array has more values than its extent, or text after them");
    } else {
      const unsigned char* raw = decode(pc.payload, pc.n * tsize, l, scratch);
      convert_to_float(raw, pc.n, *type, swap, dst);
      pc.decoded = {};
    }
    if (!whole_piece) {
      const std::int64_t ox = pc.ext[0] - whole[0], oy = pc.ext[2] - whole[2],
                         oz = pc.ext[4] - whole[4];
      const Dims3& pd = pc.dims;
      for (std::int64_t k = 0; k < pd[2]; ++k)
        for (std::int64_t j = 0; j < pd[1]; ++j)
          std::copy_n(piece_values.data() + pd[0] * (j + pd[1] * k), pd[0],
                      &v.at(ox, oy + j, oz + k));
    }
  }
  validate_file_volume(v, name);
  return v;
}

Volume read_vti(const std::string& path, VolumeFileInfo* info) {
  // Checked before opening: opening a FIFO would block, /dev/zero would never end.
  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(st)) throw FileError(path + ": no such file");
  if (!std::filesystem::is_regular_file(st)) throw FileError(path + ": is not a regular file");
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) throw FileError(path + ": cannot open for reading");
  const std::streamoff size = f.tellg();
  if (size < 0) throw FileError(path + ": cannot get the file size");
  // The bytes, plus pugixml's copy of the XML text.
  require_host_memory(mul_sat(static_cast<std::uint64_t>(size), 2), "file " + path);
  std::string bytes(static_cast<std::size_t>(size), '\0');
  f.seekg(0);
  if (!f.read(bytes.data(), static_cast<std::streamsize>(bytes.size())))
    throw FileError(path + ": read failed");
  return read_vti_buffer(bytes, path, info);
}

}  // namespace fvr::detail
