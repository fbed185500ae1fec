#pragma once
/// \file cpu_bench.hpp
/// The benchmark behind `fvr bench`: per-stage timings of the Fourier renderer (preparation,
/// single views, batched throughput) for N^3 Gaussian phantoms or a given volume, with one view
/// checked against the exact analytic projection (or the ray sum), so that fast garbage can't
/// pass. Any backend make_renderer() offers; the CUDA backend's own benchmark, which reaches
/// into the device side, is bench/bench_cuda.cpp. Public fvr API only.
#include <cstdint>
#include <iosfwd>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "bench_util.hpp"
#include "fvr/phantom.hpp"
#include "fvr/renderer.hpp"
#include "fvr/volume.hpp"

namespace fvr::bench {

inline constexpr double cpu_bench_elevation = 20.0;      ///< the timed views: a turntable here
inline constexpr double cpu_bench_check_azimuth = 30.0;  ///< the validated view
inline constexpr double cpu_bench_check_elevation = 20.0;
inline constexpr double cpu_bench_suspect_error = 0.05;  ///< rel L2 above which a row is flagged

/// How much to measure per volume.
struct CpuBenchConfig {
  int views = 32;        ///< timed single views (after one warm-up view)
  int repeats = 5;       ///< renderer constructions, and batch runs
  int batch = 64;        ///< views per render_batch()
  bool raycast = false;  ///< also time the ray sum (min(views, 3) views)
};

/// The measurements of one volume (a row of the table, an entry of the JSON's "results").
struct CpuBenchResult {
  std::string label;  ///< the size N, or the input as given
  Dims3 dims{0, 0, 0};
  bool skipped = false;  ///< not measured: `reason` says why (it fails with "failed: ")
  std::string reason;
  std::string description, raycast_description;  ///< Renderer::description()
  MemoryPlan memory{};
  Detector detector{};
  Samples construct_ms, prepare_ms, fft3d_ms, upload_ms;  ///< per construction
  Samples slice_ms, ifft2d_ms, crop_ms, view_ms;          ///< per single view
  Samples batch_ms;                                       ///< per batch
  Samples raycast_ms;                                     ///< per ray-sum view
  std::string reference;  ///< what the checked view was compared with: "analytic" or "ray sum"
  double rel_l2 = std::numeric_limits<double>::quiet_NaN();
  double raycast_rel_l2 = std::numeric_limits<double>::quiet_NaN();
  bool failed() const { return skipped && reason.rfind("failed:", 0) == 0; }
};

/// CPU threads the options use (RenderOptions::threads, 0: every hardware thread).
int cpu_threads(const RenderOptions& opt);
/// The device line of the report: the CPU model, or the CUDA line of build_info().
std::string device_text(Backend b);

/// Runs the benchmark over volumes with fixed options, collecting one result per volume.
class CpuBench {
 public:
  /// Throws fvr::ArgumentError if a count of `cfg` is below 1; `opt` is taken as given
  /// (method Fourier; the ray sum is timed beside it with cfg.raycast).
  CpuBench(const RenderOptions& opt, const CpuBenchConfig& cfg);

  /// The lines printed before measuring: options, device, what the columns mean.
  /// `exact_reference`: whether the checked view is compared with the analytic projection.
  void print_header(std::ostream& os, bool exact_reference) const;

  /// Measures the Gaussian phantom of n^3 voxels (unit spacing) against its exact projection;
  /// a size that does not fit in host memory is a skipped row.
  void add_phantom_size(std::int64_t n);
  /// Measures `volume` (already in memory); `exact` (when given) is the analytic phantom it
  /// samples, else the ray sum is the reference.
  void add_volume(const std::string& label, const Volume& volume, const Phantom* exact);

  const std::vector<CpuBenchResult>& results() const { return results_; }
  /// Whether a volume failed mid-measurement (an fvr::Error or an allocation failure).
  bool failed() const;

  /// The table (min/median per cell), then one line per skipped or failed row.
  void print_table(std::ostream& os) const;
  /// The renderer of each row, and a warning for rows whose error is suspect.
  void print_notes(std::ostream& os) const;

  /// Whether json() works: this build has nlohmann_json (FVR_WITH_JSON).
  static bool json_supported();
  /// The whole report as JSON (tool, version, date, host, build, options, results): what
  /// `fvr bench --json` writes. `sizes` and `input` are recorded in the options.
  std::string json(const std::vector<std::int64_t>& sizes,
                   const std::optional<std::string>& input) const;

 private:
  void measure(const Volume& vol, const Phantom* phantom, CpuBenchResult& res) const;
  std::string memory_shortfall(const Dims3& dims, const Vec3& spacing, bool volume_loaded,
                               bool ray_reference) const;
  void guarded(const Volume& vol, const Phantom* phantom, CpuBenchResult& res);

  RenderOptions opt_;
  CpuBenchConfig cfg_;
  std::vector<CpuBenchResult> results_;
};

}  // namespace fvr::bench
