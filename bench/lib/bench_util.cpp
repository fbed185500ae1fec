#include "bench_util.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <numeric>

#include "fvr/error.hpp"

namespace fvr::bench {

double rel_l2(std::span<const float> a, std::span<const float> ref) {
  if (a.size() != ref.size()) return std::numeric_limits<double>::quiet_NaN();
  double num = 0.0, den = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = static_cast<double>(a[i]) - ref[i];
    num += d * d;
    den += static_cast<double>(ref[i]) * ref[i];
  }
  if (!std::isfinite(num) || !std::isfinite(den)) return std::numeric_limits<double>::infinity();
  if (den == 0.0) return num == 0.0 ? 0.0 : std::numeric_limits<double>::infinity();
  return std::sqrt(num / den);
}

Stats Stats::single(double v) {
  Stats s;
  s.min = s.median = s.mean = s.max = v;
  s.count = 1;
  return s;
}

Stats stats(std::span<const double> samples) {
  Stats s;
  if (samples.empty()) return s;
  std::vector<double> v(samples.begin(), samples.end());
  // NaN last, so that min, median and max describe the numbers.
  std::sort(v.begin(), v.end(),
            [](double x, double y) { return std::isnan(y) ? !std::isnan(x) : x < y; });
  const std::size_t n = v.size();
  s.count = n;
  s.min = v.front();
  s.max = v.back();
  s.median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(n);
  return s;
}

double wall_ms(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string scientific(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*e", digits, v);
  return buf;
}

std::string utc_time(const char* format) {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[128];
  return std::strftime(buf, sizeof buf, format, &tm) ? buf : "";
}

std::string cpu_model() {
  std::ifstream f("/proc/cpuinfo");
  for (std::string line; std::getline(f, line);) {
    if (line.rfind("model name", 0) != 0) continue;
    const std::size_t c = line.find(':');
    if (c == std::string::npos) continue;
    const std::size_t b = line.find_first_not_of(" \t", c + 1);
    const std::size_t e = line.find_last_not_of(" \t\r");
    if (b != std::string::npos && e >= b) return line.substr(b, e - b + 1);
  }
  return "unknown CPU";
}

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string json_string(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string json_stats(const Stats& s) {
  return "{\"min\": " + json_number(s.min) + ", \"median\": " + json_number(s.median) +
         ", \"mean\": " + json_number(s.mean) + ", \"max\": " + json_number(s.max) +
         ", \"count\": " + std::to_string(s.count) + "}";
}

std::string json_stat(std::string_view key, const Stats& s) {
  return json_string(key) + ": " + json_stats(s);
}

namespace {
std::string staging_name(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  const std::filesystem::path p(path);
  std::string name = ".";  // appended, not "." + ...: GCC 12 warns falsely (-Wrestrict) on that
  name += p.filename().string();
  name += ".tmp-" + std::to_string(getpid()) + "-" + std::to_string(counter++);
  return (p.parent_path() / name).string();
}
}  // namespace

StagedFile::StagedFile(std::string path) : path_(std::move(path)), tmp_(staging_name(path_)) {
  file_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!file_) throw FileError("cannot write '" + path_ + "'");
}

StagedFile::~StagedFile() {
  if (committed_) return;
  file_.close();
  std::error_code ec;
  std::filesystem::remove(tmp_, ec);
}

void StagedFile::commit() {
  file_.flush();
  const bool written = static_cast<bool>(file_);
  file_.close();
  std::error_code ec;
  if (!written || file_.fail()) {
    std::filesystem::remove(tmp_, ec);
    throw FileError("write to '" + path_ + "' failed (disk full?)");
  }
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) {
    std::filesystem::remove(tmp_, ec);
    throw FileError("cannot write '" + path_ + "'");
  }
  committed_ = true;
}

void write_text_file(const std::string& path, std::string_view text, const std::string& target) {
  const std::string& shown = target.empty() ? path : target;
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw FileError("cannot write '" + shown + "'");
  f << text;
  f.close();
  if (f.fail()) throw FileError("write to '" + shown + "' failed (disk full?)");
}

void write_file_staged(const std::string& path, std::string_view text) {
  StagedFile out(path);
  out.stream() << text;
  out.commit();
}

}  // namespace fvr::bench
