// fvr's own header pre-checks (see header_check.hpp). Each format's header is parsed here before
// ITK sees the file; whatever would make ITK 5.2 (NrrdIO, MetaIO, niftilib, VTKImageIO, libtiff)
// crash, hang or return wrong data is refused with one line. Memory is bounded by fixed buffers
// (data is streamed, never loaded whole); time is linear in the bytes a check needs to look at.
#include "io/header_check.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "fvr/error.hpp"

namespace fvr::detail {
namespace {

namespace fs = std::filesystem;
using u64 = std::uint64_t;
using i64 = std::int64_t;

// ---- bounds set by the libraries behind ITK 5.2 ------------------------------------------------

// NrrdIO formats its error messages with vsprintf into a 1025-byte stack buffer (biffmsg.c,
// _HACK_STRLEN = AIR_STRLEN_HUGE) and quotes header lines and file names in them.
constexpr std::size_t nrrd_field_line = 512;
// MetaIO reads field names and values into 500-byte buffers (metaUtils.cxx, MET_Read).
constexpr std::size_t metaio_line = 499;
// ... strcpy's string fields into char[255] members (metaObject.h: m_Comment, m_Name, ...) and
// the key of every field it does not know into MET_FieldRecordType::name[255] (metaTypes.h).
constexpr std::size_t metaio_string = 254;
// MET_StringToWordArray copies each word of a LIST or file-pattern ElementDataFile, unbounded,
// into a buffer of METAIO_MAX_WORD_SIZE = 80 bytes (metaTypes.h).
constexpr std::size_t metaio_word = 79;
// VTKImageIO sscanf's the SCALARS type with "%s" into char pixelType[256] (itkVTKImageIO.cxx);
// VTK's type names are at most 18 characters.
constexpr std::size_t vtk_type_max = 32;
constexpr std::size_t vtk_name_max = 256;  // VTK's own bound on titles and array names
// ITK's TIFF reader loops over pages with a uint16 counter (itkTIFFImageIO.cxx, ReadVolume).
constexpr u64 tiff_max_pages = 65535;
// Strips (or tiles) of all pages together: pages may share one offset array.
constexpr u64 tiff_max_strips = u64{1} << 24;
// NrrdIO reads ascii values with fscanf("%s") into a 1025-byte stack buffer; real numbers are
// short.
constexpr std::size_t ascii_token_max = 64;
// Lines skipped before NRRD data ("line skip"): far more than any writer uses.
constexpr i64 nrrd_max_line_skip = 1 << 16;
// Files named by a list or a pattern, and the bytes of their names (kept in HeaderFacts).
constexpr u64 max_data_files = 1 << 17;
constexpr u64 max_name_bytes = u64{1} << 25;

// ---- text ---------------------------------------------------------------------------------------

bool is_space(int c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && is_space(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

// Views into `s`, which must outlive them.
std::vector<std::string_view> words(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && is_space(static_cast<unsigned char>(s[i]))) ++i;
    const std::size_t b = i;
    while (i < s.size() && !is_space(static_cast<unsigned char>(s[i]))) ++i;
    if (i > b) out.push_back(s.substr(b, i - b));
  }
  return out;
}

// Text from a file, shown in a message: printable ASCII only, cut short.
std::string show(std::string_view s, std::size_t max = 48) {
  std::string out;
  for (char c : s) {
    if (out.size() >= max) {
      out += "...";
      break;
    }
    const auto u = static_cast<unsigned char>(c);
    out += (u >= 32 && u < 127) ? c : '?';
  }
  return out;
}

std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

std::string str(u64 v) { return std::to_string(v); }

std::string dims_text(const std::vector<i64>& d) {
  std::string s;
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (i) s += 'x';
    s += std::to_string(d[i]);
  }
  return s;
}

std::string ext_of(const std::string& path) {
  const fs::path name = fs::path(path).filename();
  std::string ext = lower(name.extension().string());
  if (ext == ".gz") ext = lower(name.stem().extension().string()) + ext;
  return ext;
}

bool to_i64(std::string_view s, i64& v) {
  if (s.size() > 1 && s[0] == '+' && s[1] != '-') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size();
}

// A number as written (nan and inf included); out of double's range gives +-inf or 0.
bool to_f64(std::string_view s, double& v) {
  if (s.size() > 1 && s[0] == '+' && s[1] != '-') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (p != s.data() + s.size()) return false;
  if (ec == std::errc::result_out_of_range) {
    const auto e = s.find_first_of("eE");
    const bool tiny = e != std::string_view::npos && e + 1 < s.size() && s[e + 1] == '-';
    v = tiny ? 0.0 : (s[0] == '-' ? -HUGE_VAL : HUGE_VAL);
    return true;
  }
  return ec == std::errc();
}

// ---- errors and geometry bounds -----------------------------------------------------------------

[[noreturn]] void bad(const std::string& path, const std::string& what) {
  throw FormatError(path + ": " + what);
}

void check_spacing(const std::string& path, const std::string& what, double v) {
  if (!(std::isfinite(v) && v >= limits::min_spacing && v <= limits::max_spacing))
    bad(path, what + " is " + num(v) + "; voxel spacing must be in [" + num(limits::min_spacing) +
                  ", " + num(limits::max_spacing) + "]");
}

void check_origin(const std::string& path, const std::string& what, double v) {
  if (!(std::isfinite(v) && std::fabs(v) <= limits::max_abs_origin))
    bad(path, what + " is " + num(v) + "; an origin must be finite and at most " +
                  num(limits::max_abs_origin) + " in magnitude");
}

void check_finite(const std::string& path, const std::string& what, double v) {
  if (!std::isfinite(v)) bad(path, what + " is " + num(v) + "; it must be finite");
}

void check_dim(const std::string& path, const std::string& what, i64 v) {
  if (v < 1 || v > limits::max_dim)
    bad(path, what + " is " + std::to_string(v) + "; sizes must be 1 to " +
                  std::to_string(limits::max_dim));
}

// |det| of the k x k matrix whose columns are the normalised `cols` (k <= 3).
double unit_det(const std::vector<std::array<double, 3>>& cols) {
  std::vector<std::array<double, 3>> u = cols;
  for (auto& c : u) {
    const double n = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    if (!(n > 0)) return 0;
    for (double& x : c) x /= n;
  }
  if (u.size() == 1) return std::fabs(u[0][0]);
  if (u.size() == 2) return std::fabs(u[0][0] * u[1][1] - u[0][1] * u[1][0]);
  return std::fabs(u[0][0] * (u[1][1] * u[2][2] - u[1][2] * u[2][1]) -
                   u[1][0] * (u[0][1] * u[2][2] - u[0][2] * u[2][1]) +
                   u[2][0] * (u[0][1] * u[1][2] - u[0][2] * u[1][1]));
}

// Bytes of the voxels `dims` declare, overflow-checked and within limits::max_data_bytes.
u64 declared_bytes(const std::string& path, const std::vector<i64>& dims, unsigned type_size,
                   const std::string& type) {
  u64 n = type_size;
  for (i64 d : dims)
    if (__builtin_mul_overflow(n, static_cast<u64>(d), &n) || n > limits::max_data_bytes)
      bad(path, "declares " + dims_text(dims) + " " + type + " voxels, more than " +
                    str(limits::max_data_bytes >> 40) + " TiB");
  return n;
}

std::string declared(const std::vector<i64>& dims, const std::string& type, u64 bytes) {
  return dims_text(dims) + " " + type + " = " + str(bytes) + " bytes";
}

void check_data_file_count(const std::string& path, const std::vector<std::string>& names) {
  if (names.size() > max_data_files)
    bad(path, "names " + str(names.size()) + " data files (at most " + str(max_data_files) + ")");
  u64 total = 0;
  for (const std::string& n : names) total += n.size();
  if (total > max_name_bytes)
    bad(path, "the names of its data files add up to more than " + str(max_name_bytes) + " bytes");
}

// ---- files --------------------------------------------------------------------------------------

std::string file_kind(mode_t m) {
  if (S_ISDIR(m)) return "a folder";
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISSOCK(m)) return "a socket";
  return "not a plain file";
}

// A regular file (symlinks followed), read with pread. `data_name` (as the header spells it)
// marks a data file named by the header `path`.
class File {
 public:
  File(const std::string& path, const fs::path& where, const std::string& data_name = {}) {
    who_ = data_name.empty() ? path + ": " : path + ": data file " + show(data_name) + " ";
    struct stat st {};
    // stat first: opening a FIFO or a device can block or have effects.
    if (::stat(where.c_str(), &st) != 0) {
      const int e = errno;
      if (e == ENOENT || e == ENOTDIR)
        throw FileError(who_ + (data_name.empty() ? "no such file" : "does not exist"));
      throw FileError(who_ + "cannot be read (" + std::strerror(e) + ")");
    }
    if (!S_ISREG(st.st_mode))
      throw FileError(who_ + "is not a regular file (" + file_kind(st.st_mode) + ")");
    fd_ = ::open(where.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
    if (fd_ < 0) throw FileError(who_ + "cannot be read (" + std::strerror(errno) + ")");
    // The name may have changed since stat: the open file decides.
    if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
      ::close(fd_);
      throw FileError(who_ + "is not a regular file");
    }
    size_ = static_cast<u64>(st.st_size);
  }
  ~File() {
    if (fd_ >= 0) ::close(fd_);
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;

  u64 size() const { return size_; }

  // Up to n bytes at `off`; fewer only at the end of the file.
  std::size_t read(u64 off, void* dst, std::size_t n) const {
    std::size_t got = 0;
    while (got < n && off + got < size_) {
      const ssize_t r =
          ::pread(fd_, static_cast<char*>(dst) + got, n - got, static_cast<off_t>(off + got));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) throw FileError(who_ + "cannot be read (" + std::strerror(errno) + ")");
      if (r == 0) break;
      got += static_cast<std::size_t>(r);
    }
    return got;
  }

 private:
  int fd_ = -1;
  u64 size_ = 0;
  std::string who_;
};

// Sequential bytes of [begin, end) of a file through a fixed buffer.
class Reader {
 public:
  Reader(const File& f, u64 begin, u64 end) : f_(f), pos_(begin), end_(std::min(end, f.size())) {}
  int get() {
    if (i_ == n_ && !fill()) return -1;
    ++pos_;
    return buf_[i_++];
  }
  u64 pos() const { return pos_; }

 private:
  bool fill() {
    if (pos_ >= end_) return false;
    n_ = f_.read(pos_, buf_.data(),
                 static_cast<std::size_t>(std::min<u64>(buf_.size(), end_ - pos_)));
    i_ = 0;
    return n_ > 0;
  }
  const File& f_;
  u64 pos_, end_;
  std::vector<unsigned char> buf_ = std::vector<unsigned char>(1 << 16);
  std::size_t i_ = 0, n_ = 0;
};

struct Line {
  std::string text;      // at most `keep` characters, "\r" of "\r\n" dropped
  u64 length = 0;        // the whole line's length (scanning stops past `scan`)
  bool ended = false;    // by '\n'
  bool control = false;  // holds control characters (binary data) besides tab
};

// The next line; false when no byte is left.
bool next_line(Reader& r, Line& line, std::size_t keep, u64 scan = limits::max_header_bytes) {
  line.text.clear();
  line.length = 0;
  line.control = false;
  int c = r.get();
  if (c < 0) return false;
  bool cr = false;
  while (c >= 0 && c != '\n') {
    if (cr) line.control = true;  // a '\r' not followed by '\n'
    cr = c == '\r';
    if (!cr && (c == 127 || (c < 32 && c != '\t'))) line.control = true;
    if (line.length < keep) line.text.push_back(static_cast<char>(c));
    if (++line.length > scan) break;
    c = r.get();
  }
  line.ended = c == '\n';
  if (cr) {
    --line.length;
    if (!line.text.empty() && line.text.back() == '\r') line.text.pop_back();
  }
  return true;
}

bool inside(const fs::path& p, const fs::path& dir) {
  const fs::path rel = p.lexically_relative(dir);
  return !rel.empty() && *rel.begin() != "..";
}

// A data file named by the header `path`: relative to the header's folder, which it must not
// leave (after resolving symlinks) unless the policy allows it. Absolute and lexically normal.
fs::path data_path(const std::string& path, const std::string& name, const CheckPolicy& policy) {
  if (name.empty()) bad(path, "names an empty data file");
  const fs::path dir = fs::absolute(fs::path(path)).parent_path();
  const fs::path given(name);
  const fs::path full = (given.is_absolute() ? given : dir / given).lexically_normal();
  if (!policy.allow_external_data) {
    std::error_code e1, e2;
    const fs::path real_dir = fs::weakly_canonical(dir, e1);
    const fs::path real = fs::weakly_canonical(full, e2);
    if (e1 || e2 || !inside(real, real_dir))
      throw FileError(path + ": data file " + show(name) +
                      " lies outside the header's folder (external data files are not allowed)");
  }
  return full;
}

// ---- compressed and text data -------------------------------------------------------------------

struct Inflated {
  u64 out = 0;            // bytes produced, counted up to `want`
  bool complete = false;  // `want` reached
  bool corrupt = false;
  bool unended = false;  // `want` reached, but the stream stops before its end
  std::string why;       // zlib's reason when corrupt
};

constexpr int zlib_or_gzip = 15 + 32;
constexpr int gzip_only = 15 + 16;
constexpr int zlib_only = 15;

// Inflates [begin, end) of a file counting its output up to `want` (keeping the first `keep_max`
// bytes in `keep`); `members`: go on through concatenated gzip members; `to_end`: also require
// the stream to reach its end (and its check) or go on past `want`, as NrrdIO's reader does.
Inflated inflate_count(const File& f, u64 begin, u64 end, u64 want, int window_bits, bool members,
                       std::vector<unsigned char>* keep = nullptr, std::size_t keep_max = 0,
                       bool to_end = false) {
  Inflated res;
  if (want == 0) {
    res.complete = true;
    return res;
  }
  z_stream zs{};
  if (inflateInit2(&zs, window_bits) != Z_OK) throw MemoryError("zlib cannot start inflating");
  std::vector<unsigned char> in(1 << 16), out(1 << 18);
  u64 pos = begin;
  auto refill = [&] {
    if (zs.avail_in == 0 && pos < end) {
      const std::size_t n =
          f.read(pos, in.data(), static_cast<std::size_t>(std::min<u64>(in.size(), end - pos)));
      pos += n;
      zs.next_in = in.data();
      zs.avail_in = static_cast<uInt>(n);
    }
  };
  while (true) {
    refill();
    // No further than `want`, as the readers inflate exactly the bytes they need.
    const auto room = static_cast<uInt>(std::min<u64>(out.size(), want - res.out));
    zs.next_out = out.data();
    zs.avail_out = room;
    const uInt in_before = zs.avail_in;
    const int ret = inflate(&zs, Z_NO_FLUSH);
    const std::size_t produced = room - zs.avail_out;
    const bool progress = produced > 0 || zs.avail_in != in_before;
    if (keep && keep->size() < keep_max)
      keep->insert(keep->end(), out.data(),
                   out.data() + std::min(produced, keep_max - keep->size()));
    res.out += produced;
    if (ret < 0 && ret != Z_BUF_ERROR) {
      res.corrupt = true;
      res.why = zs.msg ? zs.msg : "corrupt data";
      break;
    }
    if (res.out >= want) {
      res.complete = true;
      if (to_end && ret != Z_STREAM_END) {
        // One byte more: zlib then finishes the stream (end code, trailer) if it ends here.
        refill();
        unsigned char one;
        zs.next_out = &one;
        zs.avail_out = 1;
        const int r2 = inflate(&zs, Z_NO_FLUSH);
        if (r2 < 0 && r2 != Z_BUF_ERROR) {
          res.corrupt = true;
          res.why = zs.msg ? zs.msg : "corrupt data";
        } else if (r2 != Z_STREAM_END && zs.avail_out == 1) {
          res.unended = true;
        }
      }
      break;
    }
    if (ret == Z_STREAM_END) {
      refill();
      if (members && zs.avail_in >= 2 && zs.next_in[0] == 0x1f && zs.next_in[1] == 0x8b) {
        inflateReset(&zs);
        continue;
      }
      break;
    }
    if (ret == Z_OK || ret == Z_BUF_ERROR) {
      if (zs.avail_in == 0 && pos >= end && !progress) break;  // input ends mid-stream
      if (progress || zs.avail_in == 0) continue;
    }
    res.corrupt = true;
    res.why = zs.msg ? zs.msg : "corrupt data";
    break;
  }
  inflateEnd(&zs);
  return res;
}

std::string inflate_problem(const Inflated& z, const std::string& codec) {
  if (z.unended)
    return "its " + codec + " stream is cut short (no end after " + str(z.out) + " bytes)";
  if (z.corrupt)
    return "its " + codec + " data is corrupt after " + str(z.out) + " bytes (" + show(z.why) + ")";
  return "its " + codec + " data inflates to " + str(z.out) + " bytes";
}

// How ascii values must be written for the library that reads them.
enum class Numbers {
  integers,       // [+-]digits: NrrdIO's sscanf("%d") and istream >> int stop at '.' or 'e'
  decimals,       // and [.digits][e[+-]digits]: istream >> double takes no nan or inf
  decimals_words  // and nan, inf: NrrdIO reads those for floating-point types
};

bool ascii_number(const std::string& t, Numbers kind) {
  std::size_t i = (t[0] == '+' || t[0] == '-') ? 1 : 0;
  auto digits = [&] {
    const std::size_t b = i;
    while (i < t.size() && t[i] >= '0' && t[i] <= '9') ++i;
    return i - b;
  };
  if (kind == Numbers::decimals_words) {
    const std::string l = lower(std::string_view(t).substr(i));
    if (l == "nan" || l == "inf" || l == "infinity") return true;
  }
  const std::size_t whole = digits();
  if (kind == Numbers::integers) return whole > 0 && i == t.size();
  std::size_t frac = 0;
  if (i < t.size() && t[i] == '.') {
    ++i;
    frac = digits();
  }
  if (whole + frac == 0) return false;
  if (i < t.size() && (t[i] == 'e' || t[i] == 'E')) {
    ++i;
    if (i < t.size() && (t[i] == '+' || t[i] == '-')) ++i;
    if (digits() == 0) return false;
  }
  return i == t.size();
}

// Counts white-space separated numbers from `begin` until `want` of them. Returns an error
// phrase (empty when fine): a byte that cannot be part of a number, an overlong token, or a
// token that is not a number of the kind the reader takes.
std::string scan_numbers(const File& f, u64 begin, u64 want, u64& count, Numbers kind) {
  Reader r(f, begin, f.size());
  std::string tok;
  u64 tok_at = 0;
  count = 0;
  auto finish = [&]() -> std::string {
    if (!ascii_number(tok, kind))
      return "'" + show(tok) + "' at offset " + str(tok_at) + " is not " +
             (kind == Numbers::integers ? "a whole number" : "a decimal number");
    ++count;
    tok.clear();
    return {};
  };
  while (count < want) {
    const int c = r.get();
    if (c < 0 || is_space(c)) {
      if (!tok.empty())
        if (std::string e = finish(); !e.empty()) return e;
      if (c < 0) break;
      continue;
    }
    const bool number_char = (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') ||
                             (c >= 'A' && c <= 'Z') || c == '+' || c == '-' || c == '.';
    if (!number_char) {
      char b[8];
      std::snprintf(b, sizeof b, "0x%02x", c);
      return std::string("byte ") + b + " at offset " + str(r.pos() - 1) +
             " is not part of a number";
    }
    if (tok.empty()) tok_at = r.pos() - 1;
    if (tok.size() >= ascii_token_max)
      return "a token at offset " + str(tok_at) + " is longer than " + str(ascii_token_max) +
             " characters";
    tok.push_back(static_cast<char>(c));
  }
  return {};
}

// Counts hex digits (white space between them allowed) until `want`.
std::string scan_hex(const File& f, u64 begin, u64 want, u64& count) {
  Reader r(f, begin, f.size());
  count = 0;
  while (count < want) {
    const int c = r.get();
    if (c < 0) break;
    if (is_space(c)) continue;
    if (!std::isxdigit(c)) {
      char b[8];
      std::snprintf(b, sizeof b, "0x%02x", c);
      return std::string("byte ") + b + " at offset " + str(r.pos() - 1) + " is not a hex digit";
    }
    ++count;
  }
  return {};
}

// ---- file-name patterns ("%03d") ----------------------------------------------------------------

// True when `fmt` holds exactly one integer conversion (one of `convs`, with flags "-+ 0" and
// width and precision of at most two digits) and otherwise only literal text and "%%": then
// snprintf with it and one int is safe, whatever the file said.
bool valid_pattern(std::string_view fmt, std::string_view convs) {
  int conversions = 0;
  for (std::size_t i = 0; i < fmt.size(); ++i) {
    if (fmt[i] != '%') continue;
    if (++i < fmt.size() && fmt[i] == '%') continue;
    while (i < fmt.size() && std::strchr("-+ 0", fmt[i]) && fmt[i] != '\0') ++i;
    for (int n = 0; i < fmt.size() && std::isdigit(static_cast<unsigned char>(fmt[i])); ++i)
      if (++n > 2) return false;
    if (i < fmt.size() && fmt[i] == '.') {
      ++i;
      for (int n = 0; i < fmt.size() && std::isdigit(static_cast<unsigned char>(fmt[i])); ++i)
        if (++n > 2) return false;
    }
    if (i >= fmt.size() || convs.find(fmt[i]) == std::string_view::npos) return false;
    ++conversions;
  }
  return conversions == 1;
}

std::string pattern_name(const std::string& fmt, i64 value) {
  char b[1024];
  std::snprintf(b, sizeof b, fmt.c_str(), static_cast<int>(value));
  return b;
}

// ================================================================================================
// NRRD
// ================================================================================================

enum class NF {
  content,
  number,
  type,
  block_size,
  dimension,
  space,
  space_dimension,
  sizes,
  spacings,
  thicknesses,
  axis_mins,
  axis_maxs,
  space_directions,
  centers,
  kinds,
  labels,
  units,
  min,
  max,
  old_min,
  old_max,
  endian,
  encoding,
  line_skip,
  byte_skip,
  sample_units,
  space_units,
  space_origin,
  measurement_frame,
  data_file
};

const std::map<std::string, NF, std::less<>>& nrrd_fields() {
  static const std::map<std::string, NF, std::less<>> m = {
      {"content", NF::content},
      {"number", NF::number},
      {"type", NF::type},
      {"block size", NF::block_size},
      {"blocksize", NF::block_size},
      {"dimension", NF::dimension},
      {"space", NF::space},
      {"space dimension", NF::space_dimension},
      {"spacedimension", NF::space_dimension},
      {"sizes", NF::sizes},
      {"spacings", NF::spacings},
      {"thicknesses", NF::thicknesses},
      {"axis mins", NF::axis_mins},
      {"axismins", NF::axis_mins},
      {"axis maxs", NF::axis_maxs},
      {"axismaxs", NF::axis_maxs},
      {"space directions", NF::space_directions},
      {"centers", NF::centers},
      {"centerings", NF::centers},
      {"kinds", NF::kinds},
      {"labels", NF::labels},
      {"units", NF::units},
      {"min", NF::min},
      {"max", NF::max},
      {"old min", NF::old_min},
      {"oldmin", NF::old_min},
      {"old max", NF::old_max},
      {"oldmax", NF::old_max},
      {"endian", NF::endian},
      {"encoding", NF::encoding},
      {"line skip", NF::line_skip},
      {"lineskip", NF::line_skip},
      {"byte skip", NF::byte_skip},
      {"byteskip", NF::byte_skip},
      {"sample units", NF::sample_units},
      {"sampleunits", NF::sample_units},
      {"space units", NF::space_units},
      {"space origin", NF::space_origin},
      {"measurement frame", NF::measurement_frame},
      {"data file", NF::data_file},
      {"datafile", NF::data_file}};
  return m;
}

struct ScalarType {
  const char* fvr;
  unsigned size;
};

// NRRD's type spellings (NrrdIO's nrrdType equivalents), case-insensitive.
bool nrrd_type(const std::string& spelled, ScalarType& t) {
  static const std::map<std::string, ScalarType, std::less<>> m = {
      {"signed char", {"int8", 1}},
      {"int8", {"int8", 1}},
      {"int8_t", {"int8", 1}},
      {"uchar", {"uint8", 1}},
      {"unsigned char", {"uint8", 1}},
      {"uint8", {"uint8", 1}},
      {"uint8_t", {"uint8", 1}},
      {"short", {"int16", 2}},
      {"short int", {"int16", 2}},
      {"signed short", {"int16", 2}},
      {"signed short int", {"int16", 2}},
      {"int16", {"int16", 2}},
      {"int16_t", {"int16", 2}},
      {"ushort", {"uint16", 2}},
      {"unsigned short", {"uint16", 2}},
      {"unsigned short int", {"uint16", 2}},
      {"uint16", {"uint16", 2}},
      {"uint16_t", {"uint16", 2}},
      {"int", {"int32", 4}},
      {"signed int", {"int32", 4}},
      {"int32", {"int32", 4}},
      {"int32_t", {"int32", 4}},
      {"uint", {"uint32", 4}},
      {"unsigned int", {"uint32", 4}},
      {"uint32", {"uint32", 4}},
      {"uint32_t", {"uint32", 4}},
      {"longlong", {"int64", 8}},
      {"long long", {"int64", 8}},
      {"long long int", {"int64", 8}},
      {"signed long long", {"int64", 8}},
      {"signed long long int", {"int64", 8}},
      {"int64", {"int64", 8}},
      {"int64_t", {"int64", 8}},
      {"ulonglong", {"uint64", 8}},
      {"unsigned long long", {"uint64", 8}},
      {"unsigned long long int", {"uint64", 8}},
      {"uint64", {"uint64", 8}},
      {"uint64_t", {"uint64", 8}},
      {"float", {"float32", 4}},
      {"double", {"float64", 8}}};
  std::string norm;
  const std::string l = lower(spelled);
  for (std::string_view w : words(l)) {
    if (!norm.empty()) norm += ' ';
    norm += w;
  }
  const auto it = m.find(norm);
  if (it == m.end()) return false;
  t = it->second;
  return true;
}

// Space names and their dimension; 0 for unknown.
int nrrd_space_dim(const std::string& name) {
  static const std::map<std::string, int, std::less<>> m = {{"right-anterior-superior", 3},
                                                            {"ras", 3},
                                                            {"left-anterior-superior", 3},
                                                            {"las", 3},
                                                            {"left-posterior-superior", 3},
                                                            {"lps", 3},
                                                            {"scanner-xyz", 3},
                                                            {"3d-right-handed", 3},
                                                            {"3d-left-handed", 3},
                                                            {"right-anterior-superior-time", 4},
                                                            {"rast", 4},
                                                            {"left-anterior-superior-time", 4},
                                                            {"last", 4},
                                                            {"left-posterior-superior-time", 4},
                                                            {"lpst", 4},
                                                            {"scanner-xyz-time", 4},
                                                            {"3d-right-handed-time", 4},
                                                            {"3d-left-handed-time", 4}};
  const auto it = m.find(lower(trim(name)));
  return it == m.end() ? 0 : it->second;
}

// NRRD kinds: 1 domain (a grid axis for ITK), 2 range (components), 0 unknown name.
int nrrd_kind(std::string_view k) {
  static const std::set<std::string, std::less<>> domain = {"domain", "space", "time", "???",
                                                            "none"};
  static const std::set<std::string, std::less<>> range = {"list",
                                                           "point",
                                                           "vector",
                                                           "covariant-vector",
                                                           "normal",
                                                           "stub",
                                                           "scalar",
                                                           "complex",
                                                           "2-vector",
                                                           "3-color",
                                                           "rgb-color",
                                                           "hsv-color",
                                                           "xyz-color",
                                                           "4-color",
                                                           "rgba-color",
                                                           "3-vector",
                                                           "3-gradient",
                                                           "3-normal",
                                                           "4-vector",
                                                           "quaternion",
                                                           "2d-symmetric-matrix",
                                                           "2d-masked-symmetric-matrix",
                                                           "2d-matrix",
                                                           "2d-masked-matrix",
                                                           "3d-symmetric-matrix",
                                                           "3d-masked-symmetric-matrix",
                                                           "3d-matrix",
                                                           "3d-masked-matrix"};
  const std::string l = lower(k);
  if (domain.count(l)) return 1;
  if (range.count(l)) return 2;
  return 0;
}

// "(x,y,z)" vectors or "none", as in "space directions" and "space origin".
bool nrrd_vectors(std::string_view s, std::vector<std::optional<std::vector<double>>>& out) {
  out.clear();
  std::size_t i = 0;
  while (true) {
    while (i < s.size() && is_space(static_cast<unsigned char>(s[i]))) ++i;
    if (i >= s.size()) return true;
    if (s.substr(i, 4) == "none" &&
        (i + 4 == s.size() || is_space(static_cast<unsigned char>(s[i + 4])))) {
      out.emplace_back(std::nullopt);
      i += 4;
      continue;
    }
    if (s[i] != '(') return false;
    const std::size_t close = s.find(')', i);
    if (close == std::string_view::npos) return false;
    std::vector<double> v;
    std::string_view inner = s.substr(i + 1, close - i - 1);
    while (true) {
      const std::size_t comma = inner.find(',');
      double x;
      if (!to_f64(trim(inner.substr(0, comma)), x)) return false;
      v.push_back(x);
      if (comma == std::string_view::npos) break;
      inner.remove_prefix(comma + 1);
    }
    out.emplace_back(std::move(v));
    i = close + 1;
  }
}

struct NrrdHeader {
  int dim = 0;
  std::string type;
  ScalarType st{nullptr, 0};
  std::vector<i64> sizes;
  std::vector<double> spacings;
  std::vector<std::optional<std::vector<double>>> dirs, origin;
  std::vector<int> kinds;  // 1 domain, 2 range; empty = all domain
  int space_dim = 0;
  std::string encoding;  // canonical: raw gzip ascii hex
  int endian = 0;        // -1 little, 1 big
  i64 line_skip = 0, byte_skip = 0;
  enum class Files { attached, single, list, pattern } files = Files::attached;
  std::vector<std::string> names;  // single and list
  std::string fmt;
  i64 pmin = 0, pmax = 0, pstep = 0;
  int subdim = 0;  // 0: dimension - 1
  std::map<NF, int> line_of;
};

void nrrd_field(const std::string& path, int line_no, NF field, const std::string& name,
                std::string_view value, NrrdHeader& h) {
  const std::string at = "header line " + std::to_string(line_no) + " (" + name + ")";
  auto per_axis = [&]() {
    if (h.dim == 0) bad(path, at + " comes before 'dimension'");
    const auto w = words(value);
    if (static_cast<int>(w.size()) != h.dim)
      bad(path, at + " has " + str(w.size()) + " values; dimension is " + std::to_string(h.dim));
    return w;
  };
  switch (field) {
    case NF::dimension: {
      i64 d;
      if (!to_i64(trim(value), d)) bad(path, at + ": '" + show(value) + "' is not a number");
      if (d < 1 || d > 4)
        bad(path, "dimension is " + std::to_string(d) +
                      "; fvr reads 1 to 4 axes (axes beyond the third of size 1)");
      h.dim = static_cast<int>(d);
      break;
    }
    case NF::type:
      h.type = std::string(trim(value));
      if (lower(h.type) == "block") bad(path, "type block is not a scalar type; fvr reads numbers");
      if (!nrrd_type(h.type, h.st)) bad(path, at + ": unknown type '" + show(h.type) + "'");
      break;
    case NF::block_size:
      break;  // only meaningful with type block, refused above or below
    case NF::sizes: {
      const auto w = per_axis();
      for (std::size_t i = 0; i < w.size(); ++i) {
        i64 v;
        if (!to_i64(w[i], v)) bad(path, at + ": '" + show(w[i]) + "' is not a whole number");
        check_dim(path, "sizes[" + str(i + 1) + "]", v);
        h.sizes.push_back(v);
      }
      break;
    }
    case NF::spacings: {
      for (std::string_view w : per_axis()) {
        double v;
        if (!to_f64(w, v)) bad(path, at + ": '" + show(w) + "' is not a number");
        h.spacings.push_back(v);
      }
      break;
    }
    case NF::thicknesses:
    case NF::axis_mins:
    case NF::axis_maxs:
      for (std::string_view w : per_axis()) {
        double v;
        if (!to_f64(w, v)) bad(path, at + ": '" + show(w) + "' is not a number");
      }
      break;
    case NF::centers:
      for (std::string_view w : per_axis()) {
        const std::string l = lower(w);
        if (l != "cell" && l != "node" && l != "???" && l != "none")
          bad(path, at + ": unknown centering '" + show(w) + "'");
      }
      break;
    case NF::kinds:
      for (std::string_view w : per_axis()) {
        const int k = nrrd_kind(w);
        if (k == 0) bad(path, at + ": unknown kind '" + show(w) + "'");
        h.kinds.push_back(k);
      }
      break;
    case NF::space: {
      const int d = nrrd_space_dim(std::string(value));
      if (d == 0) bad(path, at + ": unknown space '" + show(value) + "'");
      if (d > 3) bad(path, "space " + show(value) + " has a time axis; fvr reads 3D volumes");
      if (h.space_dim && h.space_dim != d) bad(path, at + " disagrees with 'space dimension'");
      h.space_dim = d;
      break;
    }
    case NF::space_dimension: {
      i64 d;
      if (!to_i64(trim(value), d) || d < 1 || d > 3)
        bad(path, at + ": '" + show(value) + "' must be 1, 2 or 3");
      if (h.space_dim && h.space_dim != d) bad(path, at + " disagrees with 'space'");
      h.space_dim = static_cast<int>(d);
      break;
    }
    case NF::space_directions: {
      if (h.dim == 0) bad(path, at + " comes before 'dimension'");
      if (!nrrd_vectors(value, h.dirs)) bad(path, at + ": expected '(x,y,z)' vectors or 'none'");
      if (static_cast<int>(h.dirs.size()) != h.dim)
        bad(path,
            at + " has " + str(h.dirs.size()) + " vectors; dimension is " + std::to_string(h.dim));
      break;
    }
    case NF::space_origin:
      if (!nrrd_vectors(value, h.origin) || h.origin.size() != 1 || !h.origin[0])
        bad(path, at + ": expected one '(x,y,z)' vector");
      break;
    case NF::endian: {
      const std::string l = lower(trim(value));
      if (l != "little" && l != "big")
        bad(path, at + ": '" + show(value) + "' is not little or big");
      h.endian = l == "little" ? -1 : 1;
      break;
    }
    case NF::encoding: {
      const std::string l = lower(trim(value));
      if (l == "raw")
        h.encoding = "raw";
      else if (l == "gzip" || l == "gz")
        h.encoding = "gzip";
      else if (l == "ascii" || l == "text" || l == "txt")
        h.encoding = "ascii";
      else if (l == "hex")
        h.encoding = "hex";
      else if (l == "bzip2" || l == "bz2")
        bad(path, "encoding bzip2 is not supported (ITK's NrrdIO is built without bzip2)");
      else
        bad(path, at + ": unknown encoding '" + show(value) + "'");
      break;
    }
    case NF::line_skip:
    case NF::byte_skip: {
      i64 v;
      if (!to_i64(trim(value), v)) bad(path, at + ": '" + show(value) + "' is not a whole number");
      if (field == NF::line_skip) {
        if (v < 0 || v > nrrd_max_line_skip)
          bad(path, "line skip is " + std::to_string(v) + "; it must be 0 to " +
                        std::to_string(nrrd_max_line_skip));
        h.line_skip = v;
      } else {
        if (v < -1 || v > static_cast<i64>(limits::max_data_bytes))
          bad(path, "byte skip is " + std::to_string(v) + "; it must be -1 to " +
                        str(limits::max_data_bytes));
        h.byte_skip = v;
      }
      break;
    }
    case NF::data_file: {
      const std::string_view v = trim(value);
      const auto w = words(v);
      if (w.empty()) bad(path, at + " names no file");
      if (w[0] == "LIST") {
        if (w.size() > 2) bad(path, at + ": expected 'LIST [subdim]'");
        if (w.size() == 2) {
          i64 s;
          if (!to_i64(w[1], s) || s < 1 || s > h.dim)
            bad(path, at + ": bad subdim '" + show(w[1]) + "'");
          h.subdim = static_cast<int>(s);
        }
        h.files = NrrdHeader::Files::list;
      } else if (v.find('%') != std::string_view::npos) {
        if (w.size() != 4 && w.size() != 5)
          bad(path, at + ": a file pattern is 'format min max step [subdim]'");
        h.fmt = std::string(w[0]);
        if (!valid_pattern(h.fmt, "du"))
          bad(path, at + ": pattern '" + show(h.fmt) +
                        "' must hold one %d or %u conversion (width at most 2 digits)");
        i64 n[4] = {0, 0, 0, 0};
        for (std::size_t i = 1; i < w.size(); ++i)
          if (!to_i64(w[i], n[i - 1]) || n[i - 1] < INT32_MIN || n[i - 1] > INT32_MAX)
            bad(path, at + ": '" + show(w[i]) + "' is not a whole number");
        h.pmin = n[0];
        h.pmax = n[1];
        h.pstep = n[2];
        if (w.size() == 5) {
          if (n[3] < 1 || n[3] > h.dim) bad(path, at + ": bad subdim " + std::to_string(n[3]));
          h.subdim = static_cast<int>(n[3]);
        }
        h.files = NrrdHeader::Files::pattern;
      } else {
        if (v.size() > nrrd_field_line) bad(path, at + ": the file name is too long");
        h.names.emplace_back(v);
        h.files = NrrdHeader::Files::single;
      }
      break;
    }
    default:
      break;  // content, number, labels, units, min, max, ...: informative only
  }
}

// The offset after `n` lines from `pos`; false when the file has fewer.
bool skip_lines(const File& f, u64& pos, i64 n) {
  Reader r(f, pos, f.size());
  for (i64 i = 0; i < n; ++i) {
    int c;
    do c = r.get();
    while (c >= 0 && c != '\n');
    if (c < 0) return false;
  }
  pos = r.pos();
  return true;
}

// The data of one piece (attached data or one data file) starting at `pos` of `f`.
void nrrd_piece(const std::string& path, const File& f, u64 pos, const std::string& label,
                const NrrdHeader& h, u64 bytes, const std::string& decl) {
  if (!skip_lines(f, pos, h.line_skip))
    bad(path,
        label + " holds fewer than the " + std::to_string(h.line_skip) + " lines of 'line skip'");
  const std::string need = ", the header declares " + decl;
  if (h.encoding == "raw") {
    if (h.byte_skip == -1) {
      if (f.size() - pos < bytes)
        bad(path, label + " holds " + str(f.size() - pos) + " bytes" + need);
      return;
    }
    pos += static_cast<u64>(h.byte_skip);
    const u64 have = f.size() > pos ? f.size() - pos : 0;
    if (have < bytes)
      bad(path, label + " holds " + str(have) + " bytes" +
                    (h.byte_skip ? " after 'byte skip'" : "") + need);
    return;
  }
  if (h.byte_skip == -1) bad(path, "byte skip -1 is only allowed with encoding raw");
  if (h.encoding == "gzip") {
    // NrrdIO applies the byte skip to the inflated data.
    const Inflated z = inflate_count(f, pos, f.size(), bytes + static_cast<u64>(h.byte_skip),
                                     gzip_only, true, nullptr, 0, true);
    if (!z.complete || z.corrupt || z.unended)
      bad(path, label + ": " + inflate_problem(z, "gzip") + need);
    return;
  }
  pos += static_cast<u64>(h.byte_skip);
  u64 count = 0;
  if (h.encoding == "ascii") {
    const u64 values = bytes / h.st.size;
    const bool fp = h.st.fvr[0] == 'f';
    const std::string e =
        scan_numbers(f, pos, values, count, fp ? Numbers::decimals_words : Numbers::integers);
    if (!e.empty())
      bad(path, "encoding ascii, but in " + label + " " + e +
                    " (ascii data must be numbers and white space)");
    if (count < values)
      bad(path, label + " holds " + str(count) + " ascii numbers, the header declares " +
                    str(values) + " (" + decl + ")");
    return;
  }
  const std::string e = scan_hex(f, pos, 2 * bytes, count);
  if (!e.empty()) bad(path, "encoding hex, but in " + label + " " + e);
  if (count < 2 * bytes)
    bad(path, label + " holds " + str(count / 2) + " hex-encoded bytes" + need);
}

}  // namespace

HeaderFacts check_nrrd(const std::string& path, const CheckPolicy& policy) {
  File f(path, path);
  Reader r(f, 0, f.size());
  HeaderFacts facts;
  facts.format = "NRRD";
  Line line;
  if (!next_line(r, line, 16) || line.text.size() != 8 || line.text.rfind("NRRD000", 0) != 0 ||
      line.text[7] < '1' || line.text[7] > '5')
    bad(path, "is not a NRRD file (it must begin with NRRD0001 ... NRRD0005)");

  NrrdHeader h;
  bool blank = false;
  int line_no = 1;
  while (next_line(r, line, limits::max_header_line)) {
    ++line_no;
    const std::string at = "header line " + std::to_string(line_no);
    if (r.pos() > limits::max_header_bytes)
      bad(path, "the header is longer than " + str(limits::max_header_bytes) + " bytes");
    if (line.length > limits::max_header_line)
      bad(path,
          at + " is " + (line.length > limits::max_header_bytes ? "over " : "") + str(line.length) +
              " characters long (at most " + str(limits::max_header_line) + ")" +
              (line.control ? ": binary data, is the blank line ending the header missing?" : ""));
    if (line.control)
      bad(path, at + " holds binary data: the blank line that ends a NRRD header is missing");
    if (!line.ended)  // NrrdIO drops a last line that has no line end
      bad(path, at + " (the last of the header) does not end with a line end");
    if (line.text.empty()) {
      blank = true;
      break;
    }
    if (h.files == NrrdHeader::Files::list) {  // the file names after "data file: LIST"
      if (line.length > nrrd_field_line)
        bad(path, at + " names a data file of " + str(line.length) + " characters (at most " +
                      str(nrrd_field_line) + ")");
      if (h.names.size() >= max_data_files)
        bad(path, "lists more than " + str(max_data_files) + " data files");
      h.names.emplace_back(trim(line.text));
      continue;
    }
    if (line.text[0] == '#') continue;
    const std::size_t kv = line.text.find(":=");
    const std::size_t sep = line.text.find(": ");
    if (kv != std::string::npos && (sep == std::string::npos || kv < sep)) continue;  // key:=value
    if (sep == std::string::npos)
      bad(path, at + " ('" + show(line.text) +
                    "') is not a field 'name: value', a comment '#...' or 'key:=value'");
    const std::string_view spelled = std::string_view(line.text).substr(0, sep);
    if (trim(spelled) != spelled)
      bad(path,
          at + ": field name '" + show(spelled) + "' has spaces around it (NrrdIO refuses it)");
    const std::string name = lower(spelled);
    const auto it = nrrd_fields().find(name);
    if (it == nrrd_fields().end()) bad(path, at + ": unknown field '" + show(name) + "'");
    if (it->second != NF::content && line.length > nrrd_field_line)
      bad(path, at + " ('" + name + "') is " + str(line.length) +
                    " characters long; NrrdIO takes field lines of at most " +
                    str(nrrd_field_line));
    if (!h.line_of.emplace(it->second, line_no).second)
      bad(path, at + ": field '" + name + "' is given twice");
    nrrd_field(path, line_no, it->second, name, std::string_view(line.text).substr(sep + 2), h);
  }

  const bool attached = h.files == NrrdHeader::Files::attached;
  if (attached && ext_of(path) == ".nhdr")
    bad(path, "a detached header (.nhdr) needs a 'data file' field");
  if (attached && !blank)
    bad(path,
        "the header does not end with a blank line (the data of an attached NRRD follows it)");
  if (h.dim == 0) bad(path, "the header has no 'dimension' field");
  if (h.type.empty()) bad(path, "the header has no 'type' field");
  if (h.sizes.empty()) bad(path, "the header has no 'sizes' field");
  if (h.encoding.empty()) bad(path, "the header has no 'encoding' field");
  if (h.st.size > 1 && h.encoding != "ascii" && h.endian == 0)
    bad(path, "the header has no 'endian' field, needed for type " + show(h.type));

  // Axes: domain axes are ITK's grid; a range axis (components) must have size 1.
  std::vector<int> domain;
  for (int i = 0; i < h.dim; ++i) {
    const bool range = !h.kinds.empty() && h.kinds[static_cast<std::size_t>(i)] == 2;
    if (!range) {
      domain.push_back(i);
    } else if (h.sizes[static_cast<std::size_t>(i)] > 1) {
      bad(path, "axis " + std::to_string(i + 1) + " is a non-spatial axis (kind) of " +
                    std::to_string(h.sizes[static_cast<std::size_t>(i)]) +
                    " samples; fvr needs one scalar per voxel");
    }
  }
  if (domain.empty()) bad(path, "has no spatial axis");
  for (std::size_t k = 3; k < domain.size(); ++k)
    if (h.sizes[static_cast<std::size_t>(domain[k])] > 1)
      bad(path, "is a " + str(domain.size()) + "D image (axis " + std::to_string(domain[k] + 1) +
                    " has " + std::to_string(h.sizes[static_cast<std::size_t>(domain[k])]) +
                    " samples); fvr reads 3D volumes");
  if (h.space_dim && h.space_dim != static_cast<int>(domain.size()))
    bad(path, "the space has " + std::to_string(h.space_dim) + " dimensions but the image " +
                  str(domain.size()) + " spatial axes");

  Vec3 spacing{1, 1, 1};
  bool has_spacing = false;
  if (!h.spacings.empty() && !h.dirs.empty())
    bad(path, "gives both 'spacings' and 'space directions'");
  if (!h.spacings.empty()) {
    for (std::size_t k = 0; k < domain.size(); ++k) {
      const double s = h.spacings[static_cast<std::size_t>(domain[k])];
      check_spacing(path, "spacings[" + std::to_string(domain[k] + 1) + "]", s);
      if (k < 3) spacing[k] = s;
    }
    has_spacing = true;
  }
  if (!h.dirs.empty()) {
    if (!h.space_dim) bad(path, "gives 'space directions' without 'space' or 'space dimension'");
    std::vector<std::array<double, 3>> cols;
    for (int i = 0; i < h.dim; ++i) {
      const auto& d = h.dirs[static_cast<std::size_t>(i)];
      const bool is_domain = std::find(domain.begin(), domain.end(), i) != domain.end();
      const std::string what = "space directions[" + std::to_string(i + 1) + "]";
      if (!is_domain) {
        if (d) bad(path, what + " must be 'none' for a non-spatial axis");
        continue;
      }
      if (!d) bad(path, what + " is 'none' for a spatial axis");
      if (static_cast<int>(d->size()) != h.space_dim)
        bad(path, what + " has " + str(d->size()) + " components; the space has " +
                      std::to_string(h.space_dim));
      std::array<double, 3> c{0, 0, 0};
      double n2 = 0;
      for (std::size_t j = 0; j < d->size(); ++j) {
        check_finite(path, what + "[" + str(j + 1) + "]", (*d)[j]);
        c[j] = (*d)[j];
        n2 += c[j] * c[j];
      }
      const double norm = std::sqrt(n2);
      check_spacing(path, "the length of " + what, norm);
      if (cols.size() < 3) spacing[cols.size()] = norm;
      cols.push_back(c);
    }
    if (unit_det(cols) < 1e-6) bad(path, "the space directions are linearly dependent");
    has_spacing = true;
  }
  if (!h.origin.empty()) {
    if (!h.space_dim) bad(path, "gives 'space origin' without 'space' or 'space dimension'");
    if (static_cast<int>(h.origin[0]->size()) != h.space_dim)
      bad(path, "space origin has " + str(h.origin[0]->size()) + " components; the space has " +
                    std::to_string(h.space_dim));
    for (std::size_t j = 0; j < h.origin[0]->size(); ++j)
      check_origin(path, "space origin[" + str(j + 1) + "]", (*h.origin[0])[j]);
  }

  facts.voxel_type = h.st.fvr;
  for (std::size_t k = 0; k < 3; ++k)
    facts.dims[k] = k < domain.size() ? h.sizes[static_cast<std::size_t>(domain[k])] : 1;
  if (has_spacing) facts.spacing = spacing;
  const u64 bytes = declared_bytes(path, h.sizes, h.st.size, h.st.fvr);
  facts.data_bytes = bytes;
  const std::string decl = declared(h.sizes, h.st.fvr, bytes);

  if (attached) {
    nrrd_piece(path, f, r.pos(), "the data after the header", h, bytes, decl);
    return facts;
  }

  // Detached data: one file, a list or a pattern, each holding an equal piece.
  std::vector<std::string> names = h.names;
  if (h.files == NrrdHeader::Files::pattern) {
    if (h.pstep == 0) bad(path, "data file pattern '" + show(h.fmt) + "' has step 0");
    if ((h.pstep > 0 && h.pmin > h.pmax) || (h.pstep < 0 && h.pmin < h.pmax))
      bad(path, "data file pattern runs from " + std::to_string(h.pmin) + " to " +
                    std::to_string(h.pmax) + " by " + std::to_string(h.pstep) +
                    ": it names no file");
    const u64 n = static_cast<u64>((h.pmax - h.pmin) / h.pstep) + 1;
    if (n > max_data_files)
      bad(path, "data file pattern names more than " + str(max_data_files) + " files");
    for (i64 v = h.pmin; names.size() < n; v += h.pstep) names.push_back(pattern_name(h.fmt, v));
  }
  if (names.empty()) bad(path, "'data file: LIST' is followed by no file name");
  const u64 nfiles = names.size();
  const int subdim = h.subdim ? h.subdim : h.dim - 1;
  if (h.files != NrrdHeader::Files::single) {
    if (subdim < h.dim) {
      u64 pieces = 1;
      for (int i = subdim; i < h.dim; ++i)
        pieces *= static_cast<u64>(h.sizes[static_cast<std::size_t>(i)]);
      if (pieces != nfiles)
        bad(path, "names " + str(nfiles) + " data files; sizes " + dims_text(h.sizes) + " in " +
                      std::to_string(subdim) + "D pieces need " + str(pieces));
    } else {
      const u64 last = static_cast<u64>(h.sizes.back());
      if (nfiles > last || last % nfiles)
        bad(path, "names " + str(nfiles) + " data files, which do not divide the " + str(last) +
                      " slices of the last axis");
    }
  }
  const u64 piece = bytes / nfiles;
  const std::string piece_decl =
      nfiles == 1 ? decl : str(piece) + " bytes (" + decl + " in " + str(nfiles) + " files)";
  check_data_file_count(path, names);
  for (const std::string& name : names) {
    const fs::path p = data_path(path, name, policy);
    File df(path, p, name);
    nrrd_piece(path, df, 0, "data file " + show(name), h, piece, piece_decl);
    facts.data_files.push_back(p.string());
  }
  return facts;
}

// ================================================================================================
// MetaImage
// ================================================================================================

namespace {

bool met_type(const std::string& s, ScalarType& t) {
  // MetaIO's sizes (metaTypes.h MET_ValueTypeSize): MET_LONG and MET_ULONG are 4 bytes.
  static const std::map<std::string, ScalarType, std::less<>> m = {
      {"MET_CHAR", {"int8", 1}},       {"MET_UCHAR", {"uint8", 1}},
      {"MET_SHORT", {"int16", 2}},     {"MET_USHORT", {"uint16", 2}},
      {"MET_INT", {"int32", 4}},       {"MET_UINT", {"uint32", 4}},
      {"MET_LONG", {"int32", 4}},      {"MET_ULONG", {"uint32", 4}},
      {"MET_LONG_LONG", {"int64", 8}}, {"MET_ULONG_LONG", {"uint64", 8}},
      {"MET_FLOAT", {"float32", 4}},   {"MET_DOUBLE", {"float64", 8}}};
  const auto it = m.find(s);
  if (it == m.end()) return false;
  t = it->second;
  return true;
}

bool met_bool(std::string_view v, bool& b) {
  const std::string l = lower(trim(v));
  if (l == "true" || l == "1" || l == "t") return (b = true);
  if (l == "false" || l == "0" || l == "f") return !(b = false);
  return false;
}

struct MetaField {
  std::string value;
  int line = 0;
};

std::vector<double> met_numbers(const std::string& path, const std::string& key, const MetaField& f,
                                std::size_t want) {
  const auto w = words(f.value);
  if (w.size() != want) bad(path, key + " has " + str(w.size()) + " values; it needs " + str(want));
  std::vector<double> v;
  for (std::string_view t : w) {
    double x;
    if (!to_f64(t, x)) bad(path, key + ": '" + show(t) + "' is not a number");
    v.push_back(x);
  }
  return v;
}

}  // namespace

HeaderFacts check_metaimage(const std::string& path, const CheckPolicy& policy) {
  File f(path, path);
  Reader r(f, 0, f.size());
  HeaderFacts facts;
  facts.format = "MetaImage";
  // Fields that need NDims first (MetaIO reads their count from it).
  static const std::set<std::string, std::less<>> per_dim = {
      "DimSize",          "ElementSpacing",
      "ElementSize",      "Offset",
      "Position",         "Origin",
      "ImagePosition",    "ElementOrigin",
      "CenterOfRotation", "TransformMatrix",
      "Rotation",         "Orientation",
      "ElementDirection", "AnatomicalOrientation",
      "SequenceID"};
  static const std::set<std::string, std::less<>> strings = {
      "Comment",       "ObjectType", "ObjectSubType",         "Name",         "AcquisitionDate",
      "TransformType", "Modality",   "AnatomicalOrientation", "DistanceUnits"};
  std::map<std::string, MetaField, std::less<>> fields;
  Line line;
  int line_no = 0;
  bool has_data_file = false;
  while (next_line(r, line, limits::max_header_line)) {
    ++line_no;
    const std::string at = "header line " + std::to_string(line_no);
    if (r.pos() > limits::max_header_bytes)
      bad(path, "the header is longer than " + str(limits::max_header_bytes) + " bytes");
    if (line.length > metaio_line)
      bad(path, at + " is " + str(line.length) + " characters long (at most " + str(metaio_line) +
                    ": MetaIO reads header lines into 500-byte buffers)");
    if (line.control) bad(path, at + " holds binary data");
    if (trim(line.text).empty()) continue;
    const std::size_t sep = line.text.find_first_of("=:");
    if (sep == std::string::npos)
      bad(path, at + " ('" + show(line.text) + "') is not 'Key = Value'");
    const std::string key(trim(std::string_view(line.text).substr(0, sep)));
    const std::string value(trim(std::string_view(line.text).substr(sep + 1)));
    if (key.empty()) bad(path, at + " has no key before '='");
    if (key.size() > metaio_string)
      bad(path, at + " has a key of " + str(key.size()) +
                    " characters (MetaIO copies keys into a " + str(metaio_string + 1) +
                    "-byte buffer)");
    if (per_dim.count(key) && !fields.count("NDims"))
      bad(path, key + " (line " + std::to_string(line_no) + ") comes before NDims");
    if (strings.count(key) && value.size() > metaio_string)
      bad(path, key + " is " + str(value.size()) + " characters long (MetaIO copies it into a " +
                    str(metaio_string + 1) + "-byte buffer)");
    if (const auto it = fields.find(key); it != fields.end())
      bad(path, key + " is given twice (lines " + std::to_string(it->second.line) + " and " +
                    std::to_string(line_no) + ")");
    fields[key] = {value, line_no};
    if (key == "ElementDataFile") {
      has_data_file = true;
      break;
    }
  }
  if (!has_data_file) bad(path, "the header has no ElementDataFile field (it must come last)");
  const u64 header_end = r.pos();
  auto get = [&](const char* k) -> const MetaField* {
    const auto it = fields.find(k);
    return it == fields.end() ? nullptr : &it->second;
  };

  if (const MetaField* o = get("ObjectType"); o && lower(o->value) != "image")
    bad(path, "ObjectType is " + show(o->value) + "; fvr reads Image objects");
  const MetaField* nd = get("NDims");
  if (!nd) bad(path, "the header has no NDims field");
  i64 ndims;
  if (!to_i64(nd->value, ndims)) bad(path, "NDims '" + show(nd->value) + "' is not a whole number");
  if (ndims < 1 || ndims > 4)
    bad(path, "NDims is " + std::to_string(ndims) +
                  "; it must be 1 to 4 (fvr reads 3D volumes, extra axes of size 1)");
  const auto n = static_cast<std::size_t>(ndims);

  const MetaField* ds = get("DimSize");
  if (!ds) bad(path, "the header has no DimSize field");
  std::vector<i64> dims;
  {
    const auto w = words(ds->value);
    if (w.size() != n)
      bad(path, "DimSize has " + str(w.size()) + " values, NDims is " + std::to_string(ndims));
    for (std::size_t i = 0; i < n; ++i) {
      i64 v;
      if (!to_i64(w[i], v))
        bad(path, "DimSize[" + str(i + 1) + "] '" + show(w[i]) + "' is not a whole number");
      check_dim(path, "DimSize[" + str(i + 1) + "]", v);
      dims.push_back(v);
    }
  }
  if (n == 4 && dims[3] != 1)
    bad(path,
        "is a 4D image (DimSize[4] is " + std::to_string(dims[3]) + "); fvr reads 3D volumes");

  const MetaField* et = get("ElementType");
  if (!et) bad(path, "the header has no ElementType field");
  ScalarType st{};
  if (!met_type(et->value, st))
    bad(path, "ElementType " + show(et->value) +
                  " is not a scalar type fvr reads (MET_UCHAR ... MET_DOUBLE)");
  if (const MetaField* c = get("ElementNumberOfChannels")) {
    i64 ch;
    if (!to_i64(c->value, ch) || ch != 1)
      bad(path,
          "ElementNumberOfChannels is " + show(c->value) + "; fvr needs one scalar per voxel");
  }

  const std::size_t spatial = std::min<std::size_t>(n, 3);
  Vec3 spacing{1, 1, 1};
  bool has_spacing = false;
  for (const char* key : {"ElementSize", "ElementSpacing"}) {  // ElementSpacing wins
    if (const MetaField* s = get(key)) {
      const auto v = met_numbers(path, key, *s, n);
      for (std::size_t i = 0; i < n; ++i) {
        const std::string what = std::string(key) + "[" + str(i + 1) + "]";
        if (i < spatial) {
          check_spacing(path, what, v[i]);
          spacing[i] = v[i];
        } else {
          check_finite(path, what, v[i]);
        }
      }
      has_spacing = true;
    }
  }
  for (const char* key :
       {"Offset", "Position", "Origin", "ImagePosition", "ElementOrigin", "CenterOfRotation"})
    if (const MetaField* o = get(key)) {
      const auto v = met_numbers(path, key, *o, n);
      for (std::size_t i = 0; i < n; ++i)
        check_origin(path, std::string(key) + "[" + str(i + 1) + "]", v[i]);
    }
  for (const char* key : {"TransformMatrix", "Rotation", "Orientation", "ElementDirection"})
    if (const MetaField* m = get(key)) {
      const auto v = met_numbers(path, key, *m, n * n);
      for (std::size_t i = 0; i < v.size(); ++i)
        check_finite(path, std::string(key) + "[" + str(i + 1) + "]", v[i]);
      if (n <= 3) {
        std::vector<std::array<double, 3>> cols(n, {0, 0, 0});
        for (std::size_t i = 0; i < n; ++i)
          for (std::size_t j = 0; j < n; ++j) cols[j][i] = v[i * n + j];
        if (unit_det(cols) < 1e-6) bad(path, std::string(key) + " is singular");
      }
    }

  bool binary = true, compressed = false;
  for (const char* key :
       {"BinaryData", "CompressedData", "BinaryDataByteOrderMSB", "ElementByteOrderMSB"})
    if (const MetaField* b = get(key)) {
      bool v;
      if (!met_bool(b->value, v))
        bad(path, std::string(key) + " '" + show(b->value) + "' is not True or False");
      if (std::string_view(key) == "BinaryData") binary = v;
      if (std::string_view(key) == "CompressedData") compressed = v;
    }
  if (compressed) binary = true;  // MetaIO reads compressed data as binary
  i64 header_size = 0;
  if (const MetaField* hs = get("HeaderSize"))
    if (!to_i64(hs->value, header_size) || header_size < -1 ||
        header_size > static_cast<i64>(limits::max_data_bytes))
      bad(path, "HeaderSize '" + show(hs->value) + "' must be -1 or a byte count");
  std::optional<u64> csize;
  if (const MetaField* cs = get("CompressedDataSize")) {
    i64 v;
    if (!to_i64(cs->value, v) || v < 0)
      bad(path, "CompressedDataSize '" + show(cs->value) + "' is not a byte count");
    if (v > 0) csize = static_cast<u64>(v);
  }
  if (compressed && header_size == -1)
    bad(path, "HeaderSize -1 cannot be used with CompressedData");

  facts.voxel_type = st.fvr;
  for (std::size_t k = 0; k < 3; ++k) facts.dims[k] = k < n ? dims[k] : 1;
  if (has_spacing) facts.spacing = spacing;
  const u64 bytes = declared_bytes(path, dims, st.size, st.fvr);
  facts.data_bytes = bytes;
  const std::string decl = declared(dims, st.fvr, bytes);

  // One data region: `f` from `start`, holding `need` bytes of voxels.
  auto check_data = [&](const File& df, u64 start, const std::string& label, u64 need,
                        const std::string& need_decl, bool whole_file) {
    const std::string wanted = ", the header declares " + need_decl;
    if (header_size > 0) {
      if (!whole_file && static_cast<u64>(header_size) < start)
        bad(path, "HeaderSize " + std::to_string(header_size) +
                      " points into the header (which ends at byte " + str(start) + ")");
      start = static_cast<u64>(header_size);
    }
    const u64 have = df.size() > start ? df.size() - start : 0;
    const u64 behind = whole_file ? df.size() : have;  // bytes HeaderSize -1 may take
    if (!binary) {
      u64 count = 0;
      const u64 values = need / st.size;
      // MetaIO reads every type through istream >> double.
      const std::string e = scan_numbers(df, start, values, count, Numbers::decimals);
      if (!e.empty()) bad(path, "BinaryData is False, but in " + label + " " + e);
      if (count < values)
        bad(path, label + " holds " + str(count) + " numbers, the header declares " + str(values) +
                      " (" + need_decl + ")");
      return;
    }
    if (!compressed) {
      if (header_size == -1) {
        if (behind < need) bad(path, label + " holds " + str(behind) + " bytes" + wanted);
      } else if (have < need) {
        bad(path, label + " holds " + str(have) + " bytes" + wanted);
      }
      return;
    }
    if (csize && *csize != have)
      bad(path, "CompressedDataSize is " + str(*csize) + " but " + label + " holds " + str(have) +
                    " compressed bytes (MetaIO would " +
                    (*csize < have ? "inflate only part of them and zero the rest)"
                                   : "fail to read them)"));
    const Inflated z = inflate_count(df, start, df.size(), need, zlib_or_gzip, false);
    if (!z.complete) bad(path, label + ": " + inflate_problem(z, "compressed") + wanted);
  };

  const std::string edf = fields["ElementDataFile"].value;
  const auto w = words(edf);
  if (w.empty()) bad(path, "ElementDataFile is empty");
  if (edf == "LOCAL" || edf == "Local" || edf == "local") {
    if (compressed && !csize)
      bad(path,
          "CompressedData with ElementDataFile = LOCAL needs CompressedDataSize (MetaIO fails "
          "without it)");
    check_data(f, header_end, "the data after the header", bytes, decl, false);
    return facts;
  }

  std::vector<std::string> names;
  std::size_t file_dim = n - 1;  // each file holds the first file_dim axes
  const bool list = edf.rfind("LIST", 0) == 0;
  const bool pattern = !list && edf.find('%') != std::string::npos;
  if (list || pattern)
    for (std::string_view word : w)
      if (word.size() > metaio_word)
        bad(path, "ElementDataFile word '" + show(word) + "' is " + str(word.size()) +
                      " characters long (MetaIO copies each word into an 80-byte buffer)");
  if (list) {
    if (w[0] != "LIST" || w.size() > 2)
      bad(path, "ElementDataFile '" + show(edf) + "' must be 'LIST [nD]'");
    if (w.size() == 2) {
      std::string_view k = w[1];
      if (!k.empty() && (k.back() == 'D' || k.back() == 'd')) k.remove_suffix(1);
      i64 v;
      if (!to_i64(k, v) || v < 0 || v > ndims)
        bad(path, "ElementDataFile LIST dimension '" + show(w[1]) + "' is not 1 to NDims");
      if (v > 0) file_dim = static_cast<std::size_t>(v);  // MetaIO: 0 means NDims - 1
    }
    u64 nfiles = 1;
    for (std::size_t i = file_dim; i < n; ++i) nfiles *= static_cast<u64>(dims[i]);
    if (nfiles > max_data_files)
      bad(path, "ElementDataFile LIST would need " + str(nfiles) + " files (at most " +
                    str(max_data_files) + ")");
    while (names.size() < nfiles && next_line(r, line, limits::max_header_line)) {
      ++line_no;
      if (line.length > metaio_string)
        bad(path, "line " + std::to_string(line_no) + " names a data file of " + str(line.length) +
                      " characters (at most " + str(metaio_string) + ")");
      if (line.control) bad(path, "line " + std::to_string(line_no) + " holds binary data");
      const std::string_view name = trim(line.text);
      if (name.empty()) bad(path, "line " + std::to_string(line_no) + " of the LIST names no file");
      names.emplace_back(name);
    }
    if (names.size() < nfiles)
      bad(path, "ElementDataFile LIST names " + str(names.size()) + " files; DimSize " +
                    dims_text(dims) + " needs " + str(nfiles));
  } else if (pattern) {
    if (w.size() != 4)
      bad(path, "ElementDataFile pattern '" + show(edf) + "' must be 'format min max step'");
    const std::string fmt(w[0]);
    if (!valid_pattern(fmt, "diu"))
      bad(path, "ElementDataFile pattern '" + show(fmt) +
                    "' must hold one %d conversion (width at most 2 digits)");
    i64 v[3];
    for (int i = 0; i < 3; ++i)
      if (!to_i64(w[static_cast<std::size_t>(i) + 1], v[i]) || v[i] < INT32_MIN || v[i] > INT32_MAX)
        bad(path, "ElementDataFile pattern: '" + show(w[static_cast<std::size_t>(i) + 1]) +
                      "' is not a whole number");
    const i64 lo = v[0], hi = v[1], step = v[2];
    if (step == 0) bad(path, "ElementDataFile pattern '" + show(edf) + "' has step 0");
    if (step < 0)
      bad(path, "ElementDataFile pattern '" + show(edf) +
                    "' has a negative step (MetaIO counts up only)");
    if (lo > hi)
      bad(path, "ElementDataFile pattern '" + show(edf) + "' has min " + std::to_string(lo) +
                    " greater than max " + std::to_string(hi) + ": it names no file");
    const u64 count = static_cast<u64>((hi - lo) / step) + 1;
    if (count != static_cast<u64>(dims[n - 1]))
      bad(path, "ElementDataFile pattern '" + show(edf) + "' names " + str(count) +
                    " files; DimSize " + dims_text(dims) + " needs one per slice, " +
                    std::to_string(dims[n - 1]));
    if (count > max_data_files)
      bad(path, "ElementDataFile pattern names " + str(count) + " files (at most " +
                    str(max_data_files) + ")");
    for (i64 i = lo; names.size() < count; i += step) names.push_back(pattern_name(fmt, i));
  } else {
    names.push_back(edf);
    file_dim = n;
  }
  if (compressed && names.size() > 1 && csize)
    bad(path, "CompressedDataSize cannot describe data in " + str(names.size()) + " files");
  const u64 piece = bytes / names.size();
  const std::string piece_decl =
      names.size() == 1 ? decl
                        : str(piece) + " bytes (" + decl + " in " + str(names.size()) + " files)";
  check_data_file_count(path, names);
  for (const std::string& name : names) {
    const fs::path p = data_path(path, name, policy);
    File df(path, p, name);
    check_data(df, 0, "data file " + show(name), piece, piece_decl, true);
    facts.data_files.push_back(p.string());
  }
  return facts;
}

// ================================================================================================
// NIfTI-1
// ================================================================================================

namespace {

// NIfTI-1 header fields in the file's byte order.
struct Nifti {
  const unsigned char* p;
  bool big;
  std::uint32_t u32(std::size_t o) const {
    return big ? (std::uint32_t{p[o]} << 24) | (std::uint32_t{p[o + 1]} << 16) |
                     (std::uint32_t{p[o + 2]} << 8) | p[o + 3]
               : (std::uint32_t{p[o + 3]} << 24) | (std::uint32_t{p[o + 2]} << 16) |
                     (std::uint32_t{p[o + 1]} << 8) | p[o];
  }
  std::int32_t i32(std::size_t o) const { return static_cast<std::int32_t>(u32(o)); }
  std::int16_t i16(std::size_t o) const {
    return static_cast<std::int16_t>(big ? (p[o] << 8) | p[o + 1] : (p[o + 1] << 8) | p[o]);
  }
  float f32(std::size_t o) const {
    const std::uint32_t b = u32(o);
    float f;
    std::memcpy(&f, &b, 4);
    return f;
  }
};

bool nifti_type(int code, ScalarType& t) {
  switch (code) {
    case 2:
      t = {"uint8", 1};
      return true;
    case 4:
      t = {"int16", 2};
      return true;
    case 8:
      t = {"int32", 4};
      return true;
    case 16:
      t = {"float32", 4};
      return true;
    case 64:
      t = {"float64", 8};
      return true;
    case 256:
      t = {"int8", 1};
      return true;
    case 512:
      t = {"uint16", 2};
      return true;
    case 768:
      t = {"uint32", 4};
      return true;
    case 1024:
      t = {"int64", 8};
      return true;
    case 1280:
      t = {"uint64", 8};
      return true;
    default:
      return false;
  }
}

std::string nifti_type_name(int code) {
  switch (code) {
    case 1:
      return "binary";
    case 32:
      return "complex64";
    case 128:
      return "RGB24";
    case 1536:
      return "float128";
    case 1792:
      return "complex128";
    case 2048:
      return "complex256";
    case 2304:
      return "RGBA32";
    default:
      return "code " + std::to_string(code);
  }
}

bool has_gzip_magic(const File& f) {
  unsigned char m[2] = {0, 0};
  return f.read(0, m, 2) == 2 && m[0] == 0x1f && m[1] == 0x8b;
}

}  // namespace

HeaderFacts check_nifti(const std::string& path, const CheckPolicy& policy) {
  const std::string ext = ext_of(path);
  File f(path, path);
  HeaderFacts facts;
  facts.format = "NIfTI";
  // niftilib reads .gz through gzread, which passes plain bytes through unchanged.
  const bool gz = has_gzip_magic(f);
  std::vector<unsigned char> hdr;
  if (gz) {
    const Inflated z = inflate_count(f, 0, f.size(), 352, gzip_only, true, &hdr, 352);
    if (z.corrupt) bad(path, inflate_problem(z, "gzip"));
  } else {
    hdr.resize(352);
    hdr.resize(f.read(0, hdr.data(), 352));
  }
  if (hdr.size() < 348)
    bad(path, "holds " + str(hdr.size()) + " bytes" + (gz ? " inflated" : "") +
                  "; a NIfTI-1 header has 348");
  const Nifti le{hdr.data(), false}, be{hdr.data(), true};
  const std::int32_t sl = le.i32(0), sb = be.i32(0);
  if (sl == 540 || sb == 540) bad(path, "is a NIfTI-2 file; fvr reads NIfTI-1");
  if (sl != 348 && sb != 348)
    bad(path, "sizeof_hdr is " + std::to_string(sl) + "; a NIfTI-1 header has 348");
  const Nifti& h = sl == 348 ? le : be;

  const std::string magic(reinterpret_cast<const char*>(hdr.data()) + 344, 4);
  const bool pair = ext == ".hdr";
  if (magic != std::string("n+1\0", 4) && magic != std::string("ni1\0", 4))
    bad(path, "has no NIfTI-1 magic ('n+1' or 'ni1'); Analyze 7.5 files are not read");
  if (!pair && magic[1] != '+') bad(path, "magic 'ni1' means a .hdr/.img pair, not a single file");
  if (pair && magic[1] == '+')
    bad(path, "magic 'n+1' means a single .nii file, not a .hdr/.img pair");

  const int dim0 = h.i16(40);
  if (dim0 < 1 || dim0 > 7) bad(path, "dim[0] is " + std::to_string(dim0) + "; it must be 1 to 7");
  std::vector<i64> dims;
  for (int i = 1; i <= dim0; ++i) {
    const int d = h.i16(static_cast<std::size_t>(40 + 2 * i));
    check_dim(path, "dim[" + std::to_string(i) + "]", d);
    if (i > 3 && d != 1)
      bad(path, "dim[" + std::to_string(i) + "] is " + std::to_string(d) + ": a " +
                    std::to_string(dim0) + "D image; fvr reads 3D volumes (axes 4 to 7 of size 1)");
    dims.push_back(d);
  }
  const int datatype = h.i16(70), bitpix = h.i16(72);
  ScalarType st{};
  if (!nifti_type(datatype, st))
    bad(path, "datatype " + nifti_type_name(datatype) + " is not a scalar type fvr reads");
  if (bitpix != static_cast<int>(8 * st.size))
    bad(path, "bitpix is " + std::to_string(bitpix) + " but datatype " + st.fvr + " has " +
                  std::to_string(8 * st.size) + " bits");

  check_finite(path, "pixdim[0] (qfac)", h.f32(76));
  Vec3 spacing{1, 1, 1};
  for (int i = 1; i <= std::min(dim0, 3); ++i) {
    const double s = h.f32(static_cast<std::size_t>(76 + 4 * i));
    check_spacing(path, "pixdim[" + std::to_string(i) + "]", s);
    spacing[static_cast<std::size_t>(i - 1)] = s;
  }
  const double vox = h.f32(108);
  if (!std::isfinite(vox) || vox < (pair ? 0 : 352) ||
      vox > static_cast<double>(limits::max_header_bytes) || vox != std::floor(vox))
    bad(path, "vox_offset is " + num(vox) + "; it must be a whole number from " +
                  (pair ? "0" : "352") + " to " + str(limits::max_header_bytes));
  check_finite(path, "scl_slope", h.f32(112));
  check_finite(path, "scl_inter", h.f32(116));
  if (h.i16(252) > 0) {
    const char* q[] = {"quatern_b", "quatern_c", "quatern_d"};
    double n2 = 0;
    for (int i = 0; i < 3; ++i) {
      const double v = h.f32(static_cast<std::size_t>(256 + 4 * i));
      check_finite(path, q[i], v);
      n2 += v * v;
    }
    if (n2 > 1 + 1e-6)
      bad(path,
          "quatern_b^2 + quatern_c^2 + quatern_d^2 is " + num(n2) + "; a rotation has at most 1");
    const char* o[] = {"qoffset_x", "qoffset_y", "qoffset_z"};
    for (int i = 0; i < 3; ++i)
      check_origin(path, o[i], h.f32(static_cast<std::size_t>(268 + 4 * i)));
  }
  if (h.i16(254) > 0) {
    const char* rows[] = {"srow_x", "srow_y", "srow_z"};
    std::vector<std::array<double, 3>> cols(3, {0, 0, 0});
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        const double v = h.f32(static_cast<std::size_t>(280 + 16 * r + 4 * c));
        const std::string what = std::string(rows[r]) + "[" + std::to_string(c) + "]";
        if (c < 3) {
          check_finite(path, what, v);
          cols[static_cast<std::size_t>(c)][static_cast<std::size_t>(r)] = v;
        } else {
          check_origin(path, what, v);
        }
      }
    if (unit_det(cols) < 1e-6) bad(path, "the sform matrix (srow_x/y/z) is singular");
    // Its columns are the voxel steps in world space: spacings, with the spacing bounds (a
    // column of 1e24 sends ITK's NIfTI reader into a loop that does not end).
    for (std::size_t c = 0; c < 3; ++c) {
      const auto& v = cols[c];
      check_spacing(path, "the length of sform column " + std::to_string(c),
                    std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
    }
  }

  facts.voxel_type = st.fvr;
  for (std::size_t k = 0; k < 3; ++k) facts.dims[k] = k < dims.size() ? dims[k] : 1;
  facts.spacing = spacing;
  const u64 bytes = declared_bytes(path, dims, st.size, st.fvr);
  facts.data_bytes = bytes;
  const u64 need = static_cast<u64>(vox) + bytes;
  const std::string decl =
      "vox_offset " + str(static_cast<u64>(vox)) + " + " + declared(dims, st.fvr, bytes);

  auto check_data = [&](const File& df, const std::string& label) {
    if (has_gzip_magic(df)) {
      const Inflated z = inflate_count(df, 0, df.size(), need, gzip_only, true);
      if (!z.complete)
        bad(path, label + inflate_problem(z, "gzip") + ", the header declares " + decl);
    } else if (df.size() < need) {
      bad(path, label + "holds " + str(df.size()) + " bytes, the header declares " + decl);
    }
  };
  if (!pair) {
    check_data(f, "");
    return facts;
  }
  // The .img beside the .hdr (niftilib also tries .img.gz).
  const std::string stem = fs::path(path).filename().replace_extension().string();
  std::string name = stem + ".img";
  std::error_code ec;
  const fs::path dir = fs::path(path).parent_path();
  if (!fs::exists(dir / name, ec) && fs::exists(dir / (name + ".gz"), ec)) name += ".gz";
  const fs::path p = data_path(path, name, policy);
  File df(path, p, name);
  check_data(df, "data file " + show(name) + ": ");
  facts.data_files.push_back(p.string());
  return facts;
}

// ================================================================================================
// VTK legacy
// ================================================================================================

namespace {

bool vtk_type(const std::string& t, ScalarType& st) {
  // ITK's names (ImageIOBase::GetComponentTypeFromString, VTKImageIO); long is 8 bytes on LP64.
  static const std::map<std::string, ScalarType, std::less<>> m = {
      {"unsigned_char", {"uint8", 1}},
      {"char", {"int8", 1}},
      {"unsigned_short", {"uint16", 2}},
      {"short", {"int16", 2}},
      {"unsigned_int", {"uint32", 4}},
      {"int", {"int32", 4}},
      {"unsigned_long", {"uint64", sizeof(unsigned long)}},
      {"long", {"int64", sizeof(long)}},
      {"unsigned_long_long", {"uint64", 8}},
      {"long_long", {"int64", 8}},
      {"vtktypeuint64", {"uint64", 8}},
      {"vtktypeint64", {"int64", 8}},
      {"float", {"float32", 4}},
      {"double", {"float64", 8}}};
  const auto it = m.find(t);
  if (it == m.end()) return false;
  st = it->second;
  return true;
}

// What ITK's VTKImageIO takes a lower-cased header line for: it searches substrings, in this
// order, in every line after DIMENSIONS.
const char* vtk_itk_kind(const std::string& l) {
  if (l.find("spacing") != std::string::npos || l.find("aspect_ratio") != std::string::npos)
    return "spacing";
  if (l.find("origin") != std::string::npos) return "origin";
  if (l.find("vector") != std::string::npos) return "vector";
  if (l.find("color_scalars") != std::string::npos) return "color_scalars";
  if (l.find("scalars") != std::string::npos) return "scalars";
  if (l.find("tensors") != std::string::npos) return "tensors";
  return "";
}

}  // namespace

HeaderFacts check_vtk_legacy(const std::string& path, const CheckPolicy&) {
  File f(path, path);
  Reader r(f, 0, f.size());
  HeaderFacts facts;
  facts.format = "VTK legacy";
  Line line;
  int line_no = 0;
  // The next non-empty line, as ITK's reader takes them (at most 5 empty lines in a row).
  auto next = [&](const char* what) {
    int empty = 0;
    while (true) {
      if (r.pos() > limits::max_header_bytes)
        bad(path, "the header is longer than " + str(limits::max_header_bytes) + " bytes");
      if (!next_line(r, line, limits::max_header_line))
        bad(path, std::string("the file ends before ") + what);
      ++line_no;
      if (line.length > limits::max_header_line)
        bad(path, "line " + std::to_string(line_no) + " is " + str(line.length) +
                      " characters long (at most " + str(limits::max_header_line) + ")");
      if (line.control) bad(path, "line " + std::to_string(line_no) + " holds binary data");
      if (!line.ended) bad(path, std::string("the file ends within ") + what);
      if (!line.text.empty() && trim(line.text).empty())
        bad(path, "line " + std::to_string(line_no) + " holds only white space");
      if (!line.text.empty()) return;
      if (++empty > 5) bad(path, "more than 5 empty lines in a row before " + std::string(what));
    }
  };
  auto at = [&] { return "line " + std::to_string(line_no); };

  next("the version line");
  if (lower(line.text).rfind("# vtk datafile version", 0) != 0)
    bad(path, "line 1 is not '# vtk DataFile Version N.N'");
  next("the title");
  if (line.length > vtk_name_max)
    bad(path, "the title is " + str(line.length) + " characters long (at most " +
                  str(vtk_name_max) + ")");
  next("ASCII or BINARY");
  const std::string mode = lower(trim(line.text));
  if (mode != "ascii" && mode != "binary")
    bad(path, at() + " ('" + show(line.text) + "') must be ASCII or BINARY");
  next("DATASET");
  {
    const std::string l = lower(line.text);
    const auto w = words(l);
    if (w.empty() || w[0] != "dataset") bad(path, at() + " must be 'DATASET STRUCTURED_POINTS'");
    if (w.size() != 2 || w[1] != "structured_points")
      bad(path, "DATASET " + show(w.size() > 1 ? w[1] : "") +
                    ": fvr reads image data (DATASET STRUCTURED_POINTS) only");
  }
  next("DIMENSIONS");
  std::vector<i64> dims;
  {
    const std::string l = lower(line.text);
    const auto w = words(l);
    if (w.empty() || w[0] != "dimensions")
      bad(path,
          at() + " must be 'DIMENSIONS nx ny nz' (ITK's reader expects it right after DATASET)");
    if (w.size() != 4) bad(path, "DIMENSIONS needs 3 values");
    for (std::size_t i = 1; i < 4; ++i) {
      i64 v;
      if (!to_i64(w[i], v)) bad(path, "DIMENSIONS: '" + show(w[i]) + "' is not a whole number");
      check_dim(path, "DIMENSIONS[" + str(i) + "]", v);
      dims.push_back(v);
    }
  }
  u64 voxels = 1;
  for (i64 d : dims) voxels *= static_cast<u64>(d);

  Vec3 spacing{1, 1, 1};
  bool has_spacing = false, point_data = false;
  ScalarType st{};
  while (true) {
    next("SCALARS");
    const std::string l = lower(line.text);
    const auto w = words(l);
    const std::string kw(w[0]);
    const std::string itk = vtk_itk_kind(l);
    auto expect_itk = [&](const std::string& want) {
      if (itk != want)
        bad(path, at() + " ('" + show(line.text) + "') would be misread by ITK's VTK reader (as " +
                      (itk.empty() ? std::string("nothing") : itk) + ")");
    };
    auto three = [&](const char* what, auto&& check) {
      if (w.size() != 4) bad(path, std::string(what) + " needs 3 values");
      for (std::size_t i = 1; i < 4; ++i) {
        double v;
        if (!to_f64(w[i], v))
          bad(path, std::string(what) + ": '" + show(w[i]) + "' is not a number");
        check(std::string(what) + "[" + str(i) + "]", v, i - 1);
      }
    };
    if (kw == "spacing" || kw == "aspect_ratio") {
      expect_itk("spacing");
      three(kw == "spacing" ? "SPACING" : "ASPECT_RATIO",
            [&](const std::string& what, double v, std::size_t i) {
              check_spacing(path, what, v);
              spacing[i] = v;
            });
      has_spacing = true;
    } else if (kw == "origin") {
      expect_itk("origin");
      three("ORIGIN",
            [&](const std::string& what, double v, std::size_t) { check_origin(path, what, v); });
    } else if (kw == "point_data") {
      expect_itk("");
      i64 v;
      if (w.size() != 2 || !to_i64(w[1], v)) bad(path, "POINT_DATA needs one whole number");
      if (v < 0 || static_cast<u64>(v) != voxels)
        bad(path, "POINT_DATA is " + std::to_string(v) + " but DIMENSIONS " + dims_text(dims) +
                      " make " + str(voxels) + " points");
      point_data = true;
    } else if (kw == "scalars") {
      expect_itk("scalars");
      if (!point_data) bad(path, "SCALARS comes before POINT_DATA");
      if (w.size() < 3 || w.size() > 4) bad(path, at() + " must be 'SCALARS name type [1]'");
      if (w[1].size() > vtk_name_max)
        bad(path, "the SCALARS name is " + str(w[1].size()) + " characters long (at most " +
                      str(vtk_name_max) + ")");
      if (w[2].size() > vtk_type_max)
        bad(path, "the SCALARS type is " + str(w[2].size()) + " characters long (at most " +
                      str(vtk_type_max) + "; ITK's VTK reader copies it into a 256-byte buffer)");
      if (!vtk_type(std::string(w[2]), st))
        bad(path, "SCALARS type '" + show(w[2]) + "' is not a type ITK's VTK reader reads");
      if (w.size() == 4 && w[3] != "1")
        bad(path, "SCALARS has " + show(w[3]) + " components; fvr needs one scalar per voxel");
      next("LOOKUP_TABLE");
      const std::string lt = lower(line.text);
      const auto t = words(lt);
      if (t[0] != "lookup_table" || t.size() != 2)
        bad(path, at() + " must be 'LOOKUP_TABLE name' after SCALARS");
      if (t[1].size() > vtk_name_max) bad(path, "the LOOKUP_TABLE name is too long");
      break;
    } else if (kw == "color_scalars") {
      bad(path, "COLOR_SCALARS: fvr needs one scalar per voxel");
    } else if (kw == "cell_data") {
      bad(path, "CELL_DATA: fvr reads point data (POINT_DATA and SCALARS)");
    } else if (kw == "field") {
      bad(path, "FIELD data is not read (ITK's VTK reader would skip it wrongly)");
    } else if (kw == "vectors" || kw == "normals" || kw == "tensors" ||
               kw == "texture_coordinates" || kw == "lookup_table") {
      bad(path, show(w[0]) + " before SCALARS: fvr reads one SCALARS array");
    } else {
      bad(path, at() + " ('" + show(line.text) + "') is not a VTK structured points keyword");
    }
  }

  facts.voxel_type = st.fvr;
  facts.dims = {dims[0], dims[1], dims[2]};
  if (has_spacing) facts.spacing = spacing;
  const u64 bytes = declared_bytes(path, dims, st.size, st.fvr);
  facts.data_bytes = bytes;
  const std::string decl = declared(dims, st.fvr, bytes);
  const u64 start = r.pos();
  if (mode == "binary") {
    if (f.size() - start < bytes)
      bad(path, "holds " + str(f.size() - start) + " bytes of data, the header declares " + decl);
  } else {
    u64 count = 0;
    const std::string e = scan_numbers(f, start, voxels, count,
                                       st.fvr[0] == 'f' ? Numbers::decimals : Numbers::integers);
    if (!e.empty())
      bad(path, "ASCII data, but " + e + " (ascii data must be numbers and white space)");
    if (count < voxels)
      bad(path, "holds " + str(count) + " ascii numbers, the header declares " + str(voxels));
  }
  return facts;
}

// ================================================================================================
// TIFF
// ================================================================================================

namespace {

std::size_t tiff_type_size(unsigned type, bool big) {
  switch (type) {
    case 1:
    case 2:
    case 6:
    case 7:
      return 1;
    case 3:
    case 8:
      return 2;
    case 4:
    case 9:
    case 11:
    case 13:
      return 4;
    case 5:
    case 10:
    case 12:
      return 8;
    case 16:
    case 17:
    case 18:
      return big ? 8 : 0;
    default:
      return 0;
  }
}

const char* tiff_tag_name(unsigned tag) {
  switch (tag) {
    case 254:
      return "NewSubfileType";
    case 256:
      return "ImageWidth";
    case 257:
      return "ImageLength";
    case 258:
      return "BitsPerSample";
    case 259:
      return "Compression";
    case 262:
      return "PhotometricInterpretation";
    case 270:
      return "ImageDescription";
    case 273:
      return "StripOffsets";
    case 274:
      return "Orientation";
    case 277:
      return "SamplesPerPixel";
    case 278:
      return "RowsPerStrip";
    case 279:
      return "StripByteCounts";
    case 282:
      return "XResolution";
    case 283:
      return "YResolution";
    case 284:
      return "PlanarConfiguration";
    case 296:
      return "ResolutionUnit";
    case 317:
      return "Predictor";
    case 320:
      return "ColorMap";
    case 322:
      return "TileWidth";
    case 323:
      return "TileLength";
    case 324:
      return "TileOffsets";
    case 325:
      return "TileByteCounts";
    case 339:
      return "SampleFormat";
    default:
      return "";
  }
}

// Field types (bit 1 << type) and counts of the tags fvr interprets, as the TIFF specification
// gives them: libtiff ignores a tag of another type or count ("Incompatible type ... tag
// ignored") and ITK then works from its default, e.g. a page without NewSubfileType.
struct TiffTagRule {
  unsigned types;
  bool single;  // count 1
};
constexpr unsigned t_short = 1u << 3, t_long = 1u << 4, t_rational = 1u << 5, t_ascii = 1u << 2,
                   t_long8 = 1u << 16;
bool tiff_tag_rule(unsigned tag, TiffTagRule& r) {
  switch (tag) {
    case 254:
      r = {t_long, true};
      return true;
    case 256:
    case 257:
    case 278:
    case 322:
    case 323:
      r = {t_short | t_long, true};
      return true;
    case 259:
    case 262:
    case 274:
    case 277:
    case 284:
    case 296:
    case 317:
      r = {t_short, true};
      return true;
    case 258:
    case 339:
    case 320:
      r = {t_short, false};
      return true;
    case 273:
    case 279:
    case 324:
    case 325:
      r = {t_short | t_long | t_long8, false};
      return true;
    case 282:
    case 283:
      r = {t_rational, true};
      return true;
    case 270:
      r = {t_ascii, false};
      return true;
    default:
      return false;
  }
}

// Tags libtiff reads with a fixed count (tif_dirinfo.c); 0 for the others.
u64 tiff_fixed_count(unsigned tag) {
  switch (tag) {
    case 254:
    case 255:
    case 256:
    case 257:
    case 259:
    case 262:
    case 263:
    case 264:
    case 265:
    case 266:
    case 274:
    case 277:
    case 278:
    case 282:
    case 283:
    case 284:
    case 286:
    case 287:
    case 290:
    case 296:
    case 317:
    case 322:
    case 323:
    case 332:
    case 334:
    case 531:
      return 1;
    case 297:
    case 318:
    case 321:
    case 336:
    case 530:
      return 2;
    case 319:
    case 532:
      return 6;
    case 306:
      return 20;
    default:
      return 0;
  }
}

struct TiffEntry {
  unsigned tag = 0, type = 0;
  u64 count = 0;
  u64 at = 0;  // file offset of the values (inline ones included)
};

class Tiff {
 public:
  Tiff(const std::string& path, const File& f) : path_(path), f_(f) {}
  bool be = false, big = false;

  u64 uint(const unsigned char* b, std::size_t n) const {
    u64 v = 0;
    for (std::size_t i = 0; i < n; ++i) v = be ? (v << 8) | b[i] : v | (u64{b[i]} << (8 * i));
    return v;
  }
  u64 read_uint(u64 off, std::size_t n) const {
    unsigned char b[8];
    if (f_.read(off, b, n) != n) bad(path_, "ends inside a TIFF structure at offset " + str(off));
    return uint(b, n);
  }
  // Value `i` of an integer entry (BYTE, SHORT, LONG, LONG8, IFD types).
  u64 value(const TiffEntry& e, u64 i, const std::string& page) const {
    const std::size_t s = tiff_type_size(e.type, big);
    if (!(e.type == 1 || e.type == 3 || e.type == 4 || e.type == 13 || e.type == 16 ||
          e.type == 18))
      bad(path_, page + ": tag " + std::to_string(e.tag) + " (" + tiff_tag_name(e.tag) +
                     ") has field type " + std::to_string(e.type) + ", not an unsigned integer");
    return read_uint(e.at + i * s, s);
  }
  // Values [first, first + n) of an integer array entry, read at once.
  void values(const TiffEntry& e, u64 first, std::size_t n, std::vector<u64>& out,
              const std::string& page) const {
    const std::size_t s = tiff_type_size(e.type, big);
    value(e, first, page);  // checks the type
    std::vector<unsigned char> raw(n * s);
    if (f_.read(e.at + first * s, raw.data(), raw.size()) != raw.size())
      bad(path_, "ends inside a TIFF structure at offset " + str(e.at + first * s));
    out.resize(n);
    for (std::size_t i = 0; i < n; ++i) out[i] = uint(raw.data() + i * s, s);
  }
  u64 scalar(const TiffEntry& e, const std::string& page) const {
    if (e.count < 1)
      bad(path_,
          page + ": tag " + std::to_string(e.tag) + " (" + tiff_tag_name(e.tag) + ") has no value");
    return value(e, 0, page);
  }
  double rational(const TiffEntry& e) const {
    if (e.type != 5 || e.count < 1) return 0;
    const double n = static_cast<double>(read_uint(e.at, 4)),
                 d = static_cast<double>(read_uint(e.at + 4, 4));
    return d > 0 ? n / d : 0;
  }

 private:
  std::string path_;
  const File& f_;
};

struct TiffPage {
  u64 width = 0, height = 0, bits = 1, spp = 1, format = 1, compression = 1, planar = 1,
      orientation = 1, predictor = 1, rows_per_strip = 0xFFFFFFFFu;
  u64 photometric = ~u64{0};
  bool has_subfile = false;
  u64 subfile = 0;
  std::map<unsigned, TiffEntry> tags;
};

// Bytes of whole rows a PackBits strip decodes to, row by row as libtiff's PackBitsDecode does
// for each scanline; `crossed` when a run runs past a row's end (libtiff then discards the rest
// of the run and reads on misaligned).
u64 packbits_count(const File& f, u64 off, u64 len, u64 row_bytes, u64 rows, bool& crossed) {
  Reader r(f, off, off + len);
  u64 left = len;
  crossed = false;
  for (u64 row = 0; row < rows; ++row) {
    u64 occ = row_bytes;
    while (left > 0 && occ > 0) {
      const int n = static_cast<signed char>(r.get());
      --left;
      if (n == -128) continue;
      u64 run = n < 0 ? static_cast<u64>(1 - n) : static_cast<u64>(n) + 1;
      if (run > occ) {
        crossed = true;
        return row * row_bytes;
      }
      const u64 consumed = n < 0 ? 1 : run;
      if (left < consumed) return row * row_bytes;
      for (u64 i = 0; i < consumed; ++i) r.get();
      left -= consumed;
      occ -= run;
    }
    if (occ > 0) return row * row_bytes;
  }
  return rows * row_bytes;
}

// Bytes a TIFF LZW strip decodes to (as libtiff's LZWDecode and LZWDecodeCompat), up to `want`.
u64 lzw_count(const File& f, u64 off, u64 len, u64 want) {
  unsigned char head[2] = {0, 0};
  const bool compat = f.read(off, head, 2) == 2 && head[0] == 0 && (head[1] & 1);
  Reader r(f, off, off + len);
  std::vector<u64> length(5120, 0);  // libtiff's table: 4096 codes plus slack
  unsigned nbits = 9, next = 258;
  long old = -1;
  bool cleared = false;
  std::uint32_t acc = 0;
  unsigned nacc = 0;
  u64 out = 0;
  auto code_len = [&](unsigned c) -> u64 { return c < 256 ? 1 : length[c]; };
  while (out < want) {
    while (nacc < nbits) {
      const int c = r.get();
      if (c < 0) return out;
      if (compat)
        acc |= static_cast<std::uint32_t>(c) << nacc;
      else
        acc = (acc << 8) | static_cast<std::uint32_t>(c);
      nacc += 8;
    }
    unsigned code;
    if (compat) {
      code = acc & ((1u << nbits) - 1);
      acc >>= nbits;
    } else {
      code = (acc >> (nacc - nbits)) & ((1u << nbits) - 1);
      acc &= (1u << (nacc - nbits)) - 1;
    }
    nacc -= nbits;
    // libtiff starts a strip with no previous code: anything but Clear corrupts its table.
    if (!cleared && code != 256) return out;
    if (code == 257) break;  // end of information
    if (code == 256) {       // clear
      cleared = true;
      nbits = 9;
      next = 258;
      old = -1;
      continue;
    }
    u64 l;
    if (old < 0) {
      if (code > 255) return out;  // corrupt: the first code after a clear is a byte
      l = 1;
    } else {
      if (code < next)
        l = code_len(code);
      else if (code == next)
        l = code_len(static_cast<unsigned>(old)) + 1;
      else
        return out;                           // corrupt
      if (next >= length.size()) return out;  // libtiff: "Corrupted LZW table"
      length[next] = code_len(static_cast<unsigned>(old)) + 1;
      ++next;
      if (next >= (compat ? (1u << nbits) : (1u << nbits) - 1) && nbits < 12) ++nbits;
    }
    out += l;
    old = code;
  }
  return out;
}

}  // namespace

HeaderFacts check_tiff(const std::string& path, const CheckPolicy&) {
  File f(path, path);
  HeaderFacts facts;
  facts.format = "TIFF";
  Tiff t(path, f);
  unsigned char h[16] = {};
  if (f.read(0, h, 16) < 8) bad(path, "is too short for a TIFF file");
  if (h[0] == 'I' && h[1] == 'I')
    t.be = false;
  else if (h[0] == 'M' && h[1] == 'M')
    t.be = true;
  else
    bad(path, "is not a TIFF file (no II or MM byte order mark)");
  const u64 version = t.uint(h + 2, 2);
  u64 ifd = 0;
  if (version == 42) {
    ifd = t.uint(h + 4, 4);
  } else if (version == 43) {
    t.big = true;
    if (t.uint(h + 4, 2) != 8 || t.uint(h + 6, 2) != 0) bad(path, "has a malformed BigTIFF header");
    ifd = t.uint(h + 8, 8);
  } else {
    bad(path, "is not a TIFF file (version " + str(version) + ", expected 42 or 43)");
  }
  const std::size_t osz = t.big ? 8 : 4, csz = t.big ? 8 : 2, esz = t.big ? 20 : 12;

  std::set<u64> visited;
  std::vector<TiffPage> pages;
  if (ifd == 0) bad(path, "has no image (the first IFD offset is 0)");
  while (ifd != 0) {
    const std::string page = "page " + str(pages.size() + 1);
    if (!visited.insert(ifd).second)
      bad(path, page + ": the IFD chain loops back to offset " + str(ifd));
    if (pages.size() >= tiff_max_pages)
      bad(path, "has more than " + str(tiff_max_pages) + " pages (ITK counts pages in 16 bits)");
    if (ifd > f.size() || f.size() - ifd < csz)
      bad(path, page + ": its IFD offset " + str(ifd) + " lies past the end of the file (" +
                    str(f.size()) + " bytes)");
    const u64 n = t.read_uint(ifd, csz);
    if (n == 0 || n > 65535) bad(path, page + ": its IFD has " + str(n) + " entries");
    const u64 ifd_bytes = csz + n * esz + osz;
    if (f.size() - ifd < ifd_bytes)
      bad(path, page + ": its IFD at offset " + str(ifd) + " runs past the end of the file");
    std::vector<unsigned char> raw(static_cast<std::size_t>(ifd_bytes));
    f.read(ifd, raw.data(), raw.size());
    TiffPage pg;
    for (u64 i = 0; i < n; ++i) {
      const unsigned char* e = raw.data() + csz + i * esz;
      TiffEntry te;
      te.tag = static_cast<unsigned>(t.uint(e, 2));
      te.type = static_cast<unsigned>(t.uint(e + 2, 2));
      te.count = t.uint(e + 4, osz);
      const std::string tag =
          "tag " + std::to_string(te.tag) +
          (*tiff_tag_name(te.tag) ? std::string(" (") + tiff_tag_name(te.tag) + ")" : "");
      const std::size_t ts = tiff_type_size(te.type, t.big);
      if (ts == 0)
        bad(path, page + ": " + tag + " has unknown field type " + std::to_string(te.type));
      u64 bytes;
      if (__builtin_mul_overflow(te.count, u64{ts}, &bytes))
        bad(path, page + ": " + tag + " has " + str(te.count) + " values, too many");
      const u64 value_at = ifd + csz + i * esz + 4 + osz;
      if (bytes <= osz) {
        te.at = value_at;
      } else {
        te.at = t.uint(e + 4 + osz, osz);
        if (te.at > f.size() || f.size() - te.at < bytes)
          bad(path, page + ": the " + str(bytes) + " bytes of " + tag + " at offset " + str(te.at) +
                        " lie past the end of the file (" + str(f.size()) + " bytes)");
      }
      if (TiffTagRule rule; tiff_tag_rule(te.tag, rule)) {
        if (!(rule.types & (1u << std::min(te.type, 31u))))
          bad(path, page + ": " + tag + " has field type " + std::to_string(te.type) +
                        ", which libtiff ignores for this tag");
        if (rule.single && te.count != 1)
          bad(path, page + ": " + tag + " has " + str(te.count) +
                        " values, which libtiff ignores (it takes exactly 1)");
      }
      // ITK copies every tag's values with the count libtiff defines for it (TIFFFieldReadCount),
      // whatever the file says: a shorter field is read past its end (DateTime with 15 of its
      // 20 characters: a heap over-read found by fuzz_read).
      if (const u64 want = tiff_fixed_count(te.tag); want && te.count != want)
        bad(path,
            page + ": " + tag + " has " + str(te.count) + " values; libtiff defines " + str(want));
      if (!pg.tags.emplace(te.tag, te).second) bad(path, page + ": " + tag + " is given twice");
    }
    auto get = [&](unsigned tag, u64& v) {
      const auto it = pg.tags.find(tag);
      if (it == pg.tags.end()) return false;
      v = t.scalar(it->second, page);
      return true;
    };
    get(256, pg.width);
    get(257, pg.height);
    get(259, pg.compression);
    get(262, pg.photometric);
    get(274, pg.orientation);
    get(277, pg.spp);
    get(278, pg.rows_per_strip);
    get(284, pg.planar);
    get(317, pg.predictor);
    pg.has_subfile = get(254, pg.subfile);
    if (const auto it = pg.tags.find(258); it != pg.tags.end()) {
      pg.bits = t.scalar(it->second, page);
      for (u64 i = 1; i < std::min<u64>(it->second.count, pg.spp); ++i)
        if (t.value(it->second, i, page) != pg.bits)
          bad(path, page + ": samples of different bit depths");
    }
    if (const auto it = pg.tags.find(339); it != pg.tags.end())
      pg.format = t.scalar(it->second, page);
    pages.push_back(std::move(pg));
    ifd = t.read_uint(ifd + csz + n * esz, osz);
  }

  // The whole stack. ITK counts the pages whose NewSubfileType is exactly 0 (S) and those
  // flagged reduced-image or mask (I, skipped when read), sizes the volume S > 0 ? S : P - I
  // pages, then writes every page it does not skip at its directory index: anything but
  // "no page is 0" or "every page is 0", with no skipped page, overflows that buffer. Other
  // values (2, one page of a multi-page set, which ITK's own writer puts on every page after
  // the first) count as neither.
  u64 zero = 0;
  for (std::size_t i = 0; i < pages.size(); ++i) {
    if (pages[i].has_subfile && (pages[i].subfile & 5u) != 0)
      bad(path, "page " + str(i + 1) + " has NewSubfileType " + str(pages[i].subfile) +
                    " (a reduced image or a mask); fvr reads a stack of full pages");
    if (pages[i].has_subfile && pages[i].subfile == 0) ++zero;
  }
  if (pages.size() > 1 && zero && zero != pages.size()) {
    std::size_t other = 0;
    while (pages[other].has_subfile && pages[other].subfile == 0) ++other;
    bad(path, "page " + str(other + 1) +
                  (pages[other].has_subfile ? " has NewSubfileType " + str(pages[other].subfile)
                                            : std::string(" has no NewSubfileType tag (254)")) +
                  " but " + str(zero) + " of the " + str(pages.size()) +
                  " pages give 0: ITK would size the volume for " + str(zero) + " pages and read " +
                  str(pages.size()) + " into it (a heap overflow)");
  }

  const TiffPage& p0 = pages[0];
  u64 total_strips = 0, decoded = 0;
  for (std::size_t i = 0; i < pages.size(); ++i) {
    const TiffPage& pg = pages[i];
    const std::string page = "page " + str(i + 1);
    if (!pg.tags.count(256) || !pg.tags.count(257))
      bad(path, page + " has no ImageWidth or ImageLength");
    check_dim(path, page + ": ImageWidth", static_cast<i64>(std::min<u64>(pg.width, 1ull << 62)));
    check_dim(path, page + ": ImageLength", static_cast<i64>(std::min<u64>(pg.height, 1ull << 62)));
    if (pg.spp != 1)
      bad(path,
          page + " has " + str(pg.spp) + " samples per pixel; fvr needs one scalar per voxel");
    if (pg.bits != 8 && pg.bits != 16 && pg.bits != 32)
      bad(path, page + " has " + str(pg.bits) + "-bit samples; ITK reads 8, 16 and 32 bits");
    if (pg.format < 1 || pg.format > 3)
      bad(path, page + " has SampleFormat " + str(pg.format) +
                    "; fvr reads unsigned, signed and float samples");
    if ((pg.bits == 32) != (pg.format == 3))
      bad(path, page + " has " + str(pg.bits) + "-bit " + (pg.format == 3 ? "float" : "integer") +
                    " samples; ITK reads 32-bit samples only as float and floats only in 32 bits");
    if (pg.photometric != 0 && pg.photometric != 1 && pg.photometric != 3)
      bad(path, page +
                    (pg.photometric == ~u64{0}
                         ? std::string(" has no PhotometricInterpretation")
                         : " has PhotometricInterpretation " + str(pg.photometric)) +
                    "; fvr reads grey-level images (ITK would read others as RGB)");
    if (pg.photometric == 3) {
      const auto it = pg.tags.find(320);
      if (pg.bits > 16 || it == pg.tags.end() || it->second.count != 3 * (u64{1} << pg.bits))
        bad(path, page + " is a palette image without a ColorMap of " +
                      str(3 * (u64{1} << std::min<u64>(pg.bits, 16))) + " entries");
    }
    const u64 c = pg.compression;
    if (c != 1 && c != 5 && c != 8 && c != 32946 && c != 32773)
      bad(path, page + " has Compression " + str(c) +
                    "; fvr reads none (1), LZW (5), Deflate (8, 32946) and PackBits (32773)");
    if (pg.planar != 1 && pg.planar != 2)
      bad(path, page + " has PlanarConfiguration " + str(pg.planar));
    if (pg.orientation != 1 && pg.orientation != 4)
      bad(path, page + " has Orientation " + str(pg.orientation) +
                    "; ITK reads only 1 and 4 as grey levels");
    if (pg.predictor < 1 || pg.predictor > 3 || (pg.predictor == 3 && pg.format != 3))
      bad(path, page + " has Predictor " + str(pg.predictor));
    if (pg.width != p0.width || pg.height != p0.height || pg.bits != p0.bits ||
        pg.format != p0.format)
      bad(path, page + " is " + str(pg.width) + "x" + str(pg.height) + " with " + str(pg.bits) +
                    "-bit samples, page 1 is " + str(p0.width) + "x" + str(p0.height) + " with " +
                    str(p0.bits) + ": fvr reads a stack of equal pages");

    const u64 bps = pg.bits / 8;
    // libtiff keeps strip and tile offsets (and byte counts) in the same fields.
    const bool tiled =
        pg.tags.count(322) || pg.tags.count(323) || pg.tags.count(324) || pg.tags.count(325);
    if (tiled && (pg.tags.count(273) || pg.tags.count(279)))
      bad(path, page + " has both strip and tile tags (libtiff would mix their offsets)");
    // Offsets and byte counts, in step, of the strips (or tiles) of this page.
    auto blocks = [&](unsigned off_tag, unsigned cnt_tag, u64 expected, const char* what,
                      auto&& check_block) {
      const auto io = pg.tags.find(off_tag), ic = pg.tags.find(cnt_tag);
      if (io == pg.tags.end() || ic == pg.tags.end())
        bad(path, page + " has no " + tiff_tag_name(off_tag) + " or " + tiff_tag_name(cnt_tag));
      if (io->second.count != expected || ic->second.count != expected)
        bad(path, page + " has " + str(io->second.count) + " " + tiff_tag_name(off_tag) + " and " +
                      str(ic->second.count) + " " + tiff_tag_name(cnt_tag) + "; its " + what +
                      " need " + str(expected));
      total_strips += expected;
      if (total_strips > tiff_max_strips)
        bad(path, "has more than " + str(tiff_max_strips) + " strips or tiles in all");
      std::vector<u64> offs, lens;
      for (u64 k = 0; k < expected; ++k) {
        if (k % 4096 == 0) {
          const auto n = static_cast<std::size_t>(std::min<u64>(4096, expected - k));
          t.values(io->second, k, n, offs, page);
          t.values(ic->second, k, n, lens, page);
        }
        const u64 off = offs[k % 4096], len = lens[k % 4096];
        const std::string block = page + " " + what + " " + str(k + 1);
        if (len == 0) bad(path, block + " is empty");
        if (off > f.size() || f.size() - off < len)
          bad(path, block + " (" + str(len) + " bytes at offset " + str(off) +
                        ") runs past the end of the file (" + str(f.size()) + " bytes)");
        check_block(k, off, len, block);
      }
    };
    if (tiled) {
      u64 tw = 0, tl = 0;
      if (const auto it = pg.tags.find(322); it != pg.tags.end()) tw = t.scalar(it->second, page);
      if (const auto it = pg.tags.find(323); it != pg.tags.end()) tl = t.scalar(it->second, page);
      if (tw == 0 || tl == 0 || tw % 16 || tl % 16 || tw > (1u << 20) || tl > (1u << 20))
        bad(path,
            page + " has tiles of " + str(tw) + "x" + str(tl) + " (they must be multiples of 16)");
      const u64 across = (pg.width + tw - 1) / tw, down = (pg.height + tl - 1) / tl;
      blocks(324, 325, across * down, "tiles", [](u64, u64, u64, const std::string&) {});
      bad(path,
          page + " is tiled: ITK reads tiled TIFF only as RGBA; fvr needs one scalar per voxel");
    }
    u64 rps = pg.rows_per_strip;
    if (rps == 0) bad(path, page + " has RowsPerStrip 0");
    rps = std::min(rps, pg.height);
    const u64 strips = (pg.height + rps - 1) / rps;
    const u64 row_bytes = pg.width * bps;
    blocks(273, 279, strips, "strip", [&](u64 k, u64 off, u64 len, const std::string& block) {
      const u64 rows = std::min(rps, pg.height - k * rps);
      const u64 need = rows * row_bytes;
      u64 got = 0;
      bool crossed = false;
      Inflated z;
      // Valid strips do not overlap: decoding more than the file means shared strips.
      if (c != 1 && (decoded += len) > f.size())
        bad(path, "its compressed strips overlap (they add up to more than the file)");
      if (c == 1)
        got = len;
      else if (c == 5)
        got = lzw_count(f, off, len, need);
      else if (c == 32773)
        got = packbits_count(f, off, len, row_bytes, rows, crossed);
      else
        got = (z = inflate_count(f, off, off + len, need, zlib_only, false)).out;
      if (z.corrupt) bad(path, block + ": " + inflate_problem(z, "Deflate"));
      if (crossed)
        bad(path, block + ": a PackBits run crosses the end of row " + str(got / row_bytes + 1) +
                      " (libtiff would drop part of it and misread the rest)");
      if (got < need)
        bad(path, block + " holds " + str(std::min(got, need)) + " bytes" +
                      (c == 1 ? "" : " decoded") + "; its " + str(rows) + " rows of " +
                      str(pg.width) + " " + str(pg.bits) + "-bit samples need " + str(need));
    });
  }

  // Voxel type, dims and spacing as ITK (and fvr's ImageJ reading) will see them.
  static const char* names[3][3] = {
      {"uint8", "int8", ""}, {"uint16", "int16", ""}, {"", "", "float32"}};
  facts.voxel_type = names[p0.bits == 8 ? 0 : p0.bits == 16 ? 1 : 2][p0.format - 1];
  facts.dims = {static_cast<i64>(p0.width), static_cast<i64>(p0.height),
                static_cast<i64>(pages.size())};
  check_dim(path, "the number of pages", static_cast<i64>(pages.size()));
  facts.data_bytes = declared_bytes(path, {facts.dims[0], facts.dims[1], facts.dims[2]},
                                    static_cast<unsigned>(p0.bits / 8), facts.voxel_type);
  double xres = 0, yres = 0;
  u64 unit = 0;
  if (const auto it = p0.tags.find(282); it != p0.tags.end()) xres = t.rational(it->second);
  if (const auto it = p0.tags.find(283); it != p0.tags.end()) yres = t.rational(it->second);
  if (const auto it = p0.tags.find(296); it != p0.tags.end()) unit = t.scalar(it->second, "page 1");
  std::string description;
  if (const auto it = p0.tags.find(270);
      it != p0.tags.end() && it->second.type == 2 && it->second.count < (1u << 20)) {
    description.resize(static_cast<std::size_t>(it->second.count));
    f.read(it->second.at, description.data(), description.size());
  }
  if (description.rfind("ImageJ=", 0) == 0) {
    // fvr reads ImageJ's spacing itself: 1 / resolution in x and y, "spacing=" in z.
    Vec3 s{1, 1, 1};
    if (xres > 0) s[0] = 1 / xres;
    if (yres > 0) s[1] = 1 / yres;
    for (std::size_t at = 0; at < description.size();) {
      std::size_t end = description.find('\n', at);
      if (end == std::string::npos) end = description.size();
      const std::string_view l = std::string_view(description).substr(at, end - at);
      if (l.rfind("spacing=", 0) == 0) {
        double z;
        if (!to_f64(trim(l.substr(8)), z))
          bad(path, "the ImageJ spacing '" + show(l.substr(8)) + "' is not a number");
        s[2] = z;
      }
      at = end + 1;
    }
    check_spacing(path, "the pixel width (1 / XResolution)", s[0]);
    check_spacing(path, "the pixel height (1 / YResolution)", s[1]);
    check_spacing(path, "the ImageJ slice spacing", s[2]);
    facts.spacing = s;
  } else if ((unit == 2 || unit == 3) && xres > 0 && yres > 0) {
    const double k = unit == 2 ? 25.4 : 10.0;  // ITK: millimetres from inches or centimetres
    Vec3 s{k / xres, k / yres, 1};
    check_spacing(path, "the pixel width (from XResolution)", s[0]);
    check_spacing(path, "the pixel height (from YResolution)", s[1]);
    facts.spacing = s;
  }
  return facts;
}

HeaderFacts check_header(const std::string& path, const CheckPolicy& policy) {
  const std::string ext = ext_of(path);
  if (ext == ".nrrd" || ext == ".nhdr") return check_nrrd(path, policy);
  if (ext == ".mha" || ext == ".mhd") return check_metaimage(path, policy);
  if (ext == ".nii" || ext == ".nii.gz" || ext == ".hdr") return check_nifti(path, policy);
  if (ext == ".vtk") return check_vtk_legacy(path, policy);
  if (ext == ".tif" || ext == ".tiff") return check_tiff(path, policy);
  return {};
}

}  // namespace fvr::detail
