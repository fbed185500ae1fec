#pragma once
/// \file bench_util.hpp
/// What fvr's benchmarks share (fvr bench, fvr_bench_cuda, fvr_accuracy): the relative L2 error,
/// one set of statistics with one definition of the median, a wall clock, JSON and text
/// formatting, and staged output (a report is written whole or not at all). CPU-only, public
/// fvr headers only, so that the CUDA benchmark links it without the file formats.
#include <chrono>
#include <cstddef>
#include <fstream>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace fvr::bench {

// ---- accuracy ----------------------------------------------------------------------------------

/// ||a - ref||_2 / ||ref||_2, accumulated in double. NaN when the sizes differ; +inf when the
/// difference is not finite (a NaN or infinite pixel) or when `ref` is all zero and `a` is not
/// (0 when both are); so that the worst of several errors (std::max) never hides a bad one.
double rel_l2(std::span<const float> a, std::span<const float> ref);

// ---- statistics --------------------------------------------------------------------------------

/// Summary of a set of samples. The median of an even count is the mean of the two middle
/// samples (of 1, 2, 3, 4: 2.5); of an odd count, the middle one. Without samples every field
/// is NaN (JSON null, "-" in tables).
struct Stats {
  double min = std::numeric_limits<double>::quiet_NaN();
  double median = std::numeric_limits<double>::quiet_NaN();
  double mean = std::numeric_limits<double>::quiet_NaN();
  double max = std::numeric_limits<double>::quiet_NaN();
  std::size_t count = 0;

  /// A figure measured once, as Stats: every field `v`, count 1.
  static Stats single(double v);
  bool empty() const { return count == 0; }
};

/// The statistics of `samples` (any order; NaN samples are counted and make the mean NaN).
Stats stats(std::span<const double> samples);

/// Samples as they are measured, kept (the JSON of `fvr bench` lists them) and summarised.
struct Samples {
  std::vector<double> values;
  void add(double v) { values.push_back(v); }
  bool empty() const { return values.empty(); }
  Stats stats() const { return bench::stats(values); }
};

// ---- timing ------------------------------------------------------------------------------------

using Clock = std::chrono::steady_clock;

/// Milliseconds of wall clock (steady) since `t0`. Device work must be synchronised first.
double wall_ms(Clock::time_point t0);

/// A wall clock started at construction (or restart()).
class WallTimer {
 public:
  WallTimer() : t0_(Clock::now()) {}
  void restart() { t0_ = Clock::now(); }
  double ms() const { return wall_ms(t0_); }

 private:
  Clock::time_point t0_;
};

// ---- text and JSON -----------------------------------------------------------------------------

/// "%.*f": fixed(3.14159, 2) is "3.14".
std::string fixed(double v, int digits);
/// "%.*e": scientific(0.000123, 2) is "1.23e-04".
std::string scientific(double v, int digits);
/// The current time in UTC through strftime, by default ISO 8601: "2026-12-20T04:05:06Z".
std::string utc_time(const char* format = "%Y-%m-%dT%H:%M:%SZ");
/// "model name" of the first CPU in /proc/cpuinfo, or "unknown CPU".
std::string cpu_model();

/// A JSON number: the shortest text that reads back to `v`; "null" for NaN and infinities
/// (which JSON has no spelling for).
std::string json_number(double v);
/// A JSON string: `s` quoted, with '"', '\\' and control characters escaped.
std::string json_string(std::string_view s);
/// {"min": .., "median": .., "mean": .., "max": .., "count": N}
std::string json_stats(const Stats& s);
/// "key": {"min": .., ...}, a member of an object being written by hand.
std::string json_stat(std::string_view key, const Stats& s);

// ---- staged output -----------------------------------------------------------------------------

/// A file written whole or not at all. The content goes to a hidden temporary file beside the
/// target (".NAME.tmp-PID-K", same folder, so the rename is atomic); commit() checks the write
/// and renames it into place. Destruction without commit() (an exception, a failed run) removes
/// the temporary: no partial file, and an older file at the target is left as it was.
/// fvr::StagedOutput (fvr/io.hpp) does the same with the input checks, and is what `fvr bench`
/// uses; it lives in the file-format library, which fvr_bench_cuda does not link (it runs on GPU
/// machines without the I/O libraries), hence this one.
class StagedFile {
 public:
  /// Opens the temporary; throws fvr::FileError if it cannot be created.
  explicit StagedFile(std::string path);
  ~StagedFile();
  StagedFile(const StagedFile&) = delete;
  StagedFile& operator=(const StagedFile&) = delete;

  std::ostream& stream() { return file_; }
  const std::string& path() const { return path_; }
  /// Closes the temporary and renames it to path(); throws fvr::FileError (the temporary
  /// removed) if the write or the rename failed.
  void commit();

 private:
  std::string path_, tmp_;
  std::ofstream file_;
  bool committed_ = false;
};

/// Writes `text` to `path` through a StagedFile.
void write_file_staged(const std::string& path, std::string_view text);

/// Writes `text` to `path` (created or replaced) directly, e.g. into the path an
/// fvr::StagedOutput gives; throws fvr::FileError naming `target` (default: `path`) on failure.
void write_text_file(const std::string& path, std::string_view text,
                     const std::string& target = "");

}  // namespace fvr::bench
