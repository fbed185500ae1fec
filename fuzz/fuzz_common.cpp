// Helpers of the fuzz entry functions (fuzz_entries.hpp).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "fuzz_entries.hpp"
#include "fvr/volume.hpp"

namespace fvr::fuzz {

void check_message(const char* target, const char* message) {
  const std::string_view m(message);
  if (m.empty()) throw Violation(std::string(target) + ": empty error message");
  if (m.find('\n') != std::string_view::npos || m.find('\r') != std::string_view::npos) {
    std::string shown;  // escaped, so that the report itself stays on one line
    for (char c : m.substr(0, 200))
      shown += c == '\n' ? std::string("\\n") : c == '\r' ? std::string("\\r") : std::string(1, c);
    throw Violation(std::string(target) + ": multi-line error message: " + shown);
  }
}

void check_volume(const char* target, const Volume& v) {
  const std::string t = target;
  std::size_t n = 1;
  for (int a = 0; a < 3; ++a) {
    if (v.dims[a] <= 0) throw Violation(t + ": volume read with a dimension <= 0");
    n *= static_cast<std::size_t>(v.dims[a]);
    if (!(v.spacing[a] >= 1e-9 && v.spacing[a] <= 1e9))
      throw Violation(t + ": volume read with spacing outside [1e-9, 1e9]");
    if (!(std::fabs(v.origin[a]) <= 1e12))
      throw Violation(t + ": volume read with |origin| > 1e12");
  }
  for (double x : v.direction)
    if (!std::isfinite(x)) throw Violation(t + ": volume read with a non-finite direction");
  if (v.data.size() != n) throw Violation(t + ": volume data size does not match its dims");
  for (float x : v.data)
    if (!std::isfinite(x)) throw Violation(t + ": volume read with non-finite voxels");
}

namespace {
struct Scratch {
  std::filesystem::path dir;
  Scratch() {
    const char* tmp = std::getenv("TMPDIR");
    std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/fvr-fuzz-XXXXXX";
    if (!::mkdtemp(templ.data())) throw std::runtime_error("cannot create a scratch folder");
    dir = templ;
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};
}  // namespace

std::string scratch_file(const std::string& name, std::string_view bytes) {
  static Scratch scratch;  // destroyed (and removed) at exit
  const std::string path = (scratch.dir / name).string();
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw std::runtime_error("cannot write " + path);
  return path;
}

std::string write_input_files(const std::uint8_t* data, std::size_t size, const char* const* exts,
                              std::size_t n_exts) {
  Bytes in(data, size);
  const char* ext = exts[in.u8() % n_exts];
  const std::size_t k = in.u16();
  const std::string_view rest = in.rest();
  const std::size_t cut = k == 0xFFFF ? rest.size() : std::min(k, rest.size());
  const std::string_view file = rest.substr(0, cut), detached = rest.substr(cut);
  scratch_file("data.raw", detached);
  scratch_file("fuzz.img", detached);
  return scratch_file(std::string("fuzz") + ext, file);
}

}  // namespace fvr::fuzz
