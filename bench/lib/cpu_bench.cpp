#include "cpu_bench.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <new>
#include <span>
#include <sstream>
#include <thread>

#include "fvr/error.hpp"
#include "fvr/filter.hpp"
#include "fvr/geometry.hpp"
#include "fvr/system.hpp"
#if FVR_BENCH_JSON  // nlohmann_json (FVR_WITH_JSON); without it, json() throws
#include <nlohmann/json.hpp>
#endif

namespace fvr::bench {

namespace {

std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream is(s);
  for (std::string l; std::getline(is, l);)
    if (!l.empty()) out.push_back(l);
  return out;
}

// Bytes of n float32 values, saturating instead of overflowing.
std::size_t float_bytes(std::size_t n) {
  return n > std::numeric_limits<std::size_t>::max() / sizeof(float)
             ? std::numeric_limits<std::size_t>::max()
             : n * sizeof(float);
}

std::size_t add_bytes(std::size_t a, std::size_t b) {
  return a > std::numeric_limits<std::size_t>::max() - b ? std::numeric_limits<std::size_t>::max()
                                                         : a + b;
}

// "min/median" of a cell, or "-" without samples.
std::string cell(const Samples& s, int digits = 2) {
  if (s.empty()) return "-";
  const Stats st = s.stats();
  return fixed(st.min, digits) + "/" + fixed(st.median, digits);
}

}  // namespace

int cpu_threads(const RenderOptions& opt) {
  // RenderOptions::threads as the CPU backend resolves it.
  if (opt.threads > 0) return opt.threads;
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

std::string device_text(Backend b) {
  if (b == Backend::cpu) return cpu_model();
  for (const std::string& l : lines_of(build_info()))
    if (l.rfind("CUDA", 0) == 0) return l;
  return "CUDA device";
}

CpuBench::CpuBench(const RenderOptions& opt, const CpuBenchConfig& cfg) : opt_(opt), cfg_(cfg) {
  if (cfg.views < 1 || cfg.repeats < 1 || cfg.batch < 1)
    throw ArgumentError("--views, --repeats and --batch must be at least 1");
}

void CpuBench::print_header(std::ostream& os, bool exact_reference) const {
  os << "fvr bench: fourier/" << backend_name(opt_.backend) << ", filter "
     << filter_name(opt_.filter) << (opt_.compensate ? "" : " uncompensated") << ", pad "
     << opt_.pad << ", " << cpu_threads(opt_) << " CPU threads\n"
     << "device: " << device_text(opt_.backend) << "\n"
     << "ms as min/median; construct = make_renderer() in all (planning included), of which\n"
     << "prepare = padding and compensation, fft3d = the 3D FFT; preparation over " << cfg_.repeats
     << " constructions, per view over " << cfg_.views << " turntable views (elevation "
     << cpu_bench_elevation << "), batches of " << cfg_.batch << " views (" << cfg_.repeats
     << " runs)\n"
     << "rel L2: one view (azimuth " << cpu_bench_check_azimuth << ", elevation "
     << cpu_bench_check_elevation << ") against "
     << (exact_reference ? "the exact analytic projection" : "the ray sum") << "\n"
     << std::flush;
}

// Runs every stage for one volume. `phantom` (if any) gives the exact reference.
void CpuBench::measure(const Volume& vol, const Phantom* phantom, CpuBenchResult& res) const {
  const CpuBenchConfig& a = cfg_;
  res.dims = vol.dims;
  res.memory = plan_memory(vol.dims, vol.spacing, opt_);

  // Preparation, over fresh constructions (the previous renderer freed first).
  std::unique_ptr<Renderer> r;
  for (int i = 0; i < a.repeats; ++i) {
    r.reset();
    WallTimer timer;
    r = make_renderer(vol, opt_);
    res.construct_ms.add(timer.ms());
    const StageTimes t = r->times();
    res.prepare_ms.add(t.prepare_ms);
    res.fft3d_ms.add(t.fft3d_ms);
    res.upload_ms.add(t.upload_ms);
  }
  res.description = r->description();
  res.detector = r->detector();
  const std::size_t npix = static_cast<std::size_t>(res.detector.width) * res.detector.height;

  // Per view, after one warm-up view that isn't in the timed set.
  std::vector<float> out(npix);
  r->render(rotation_from_azimuth_elevation(7.0, cpu_bench_elevation), std::span<float>(out));
  for (const Mat3& v : turntable(a.views, cpu_bench_elevation)) {
    r->render(v, std::span<float>(out));
    const StageTimes t = r->times();
    res.slice_ms.add(t.slice_ms);
    res.ifft2d_ms.add(t.ifft2d_ms);
    res.crop_ms.add(t.crop_ms);
    res.view_ms.add(t.total_ms);
  }

  // Batched throughput.
  {
    const std::vector<Mat3> views = turntable(a.batch, cpu_bench_elevation);
    std::vector<float> many(npix * views.size());
    for (int i = 0; i < a.repeats; ++i) {
      WallTimer timer;
      r->render_batch(views, std::span<float>(many));
      res.batch_ms.add(timer.ms());
    }
  }

  // Validation: the check view against the analytic projection, or the ray sum for files.
  const Mat3 check =
      rotation_from_azimuth_elevation(cpu_bench_check_azimuth, cpu_bench_check_elevation);
  r->render(check, std::span<float>(out));
  const std::vector<float> fourier_view = out;
  r.reset();
  std::vector<float> ref;
  RenderOptions ray_opt = opt_;
  ray_opt.method = Method::raycast;
  ray_opt.detector = res.detector;
  std::unique_ptr<Renderer> ray;
  if (phantom) {
    ref = analytic_projection(*phantom, check, res.detector).pixels;
    res.reference = "analytic";
  } else {
    ray = make_renderer(vol, ray_opt);
    ray->render(check, std::span<float>(out));
    ref = out;
    res.reference = "ray sum";
  }
  res.rel_l2 = rel_l2(fourier_view, ref);

  if (a.raycast) {
    if (!ray) ray = make_renderer(vol, ray_opt);
    res.raycast_description = ray->description();
    // The check view doubles as the ray sum's warm-up.
    ray->render(check, std::span<float>(out));
    if (phantom) res.raycast_rel_l2 = rel_l2(out, ref);
    const int n = std::min(a.views, 3);
    for (const Mat3& v : turntable(n, cpu_bench_elevation)) {
      ray->render(v, std::span<float>(out));
      res.raycast_ms.add(ray->times().total_ms);
    }
  }
}

// Whether the size fits: the volume, then the larger of the renderer's plan (for the CPU) and
// the ray sum's copy of the volume (the two never live together), and the batch's images.
// Empty when it does, else the reason.
std::string CpuBench::memory_shortfall(const Dims3& dims, const Vec3& spacing, bool volume_loaded,
                                       bool ray_reference) const {
  const std::size_t voxels = static_cast<std::size_t>(dims[0] * dims[1] * dims[2]);
  const MemoryPlan plan = plan_memory(dims, spacing, opt_);
  Volume shape;
  shape.dims = dims;
  shape.spacing = spacing;
  const Detector d = resolve_detector(opt_.detector, shape);
  const std::size_t npix = static_cast<std::size_t>(d.width) * d.height;
  std::size_t need = float_bytes(npix * (static_cast<std::size_t>(cfg_.batch) + 3));
  if (!volume_loaded) need = add_bytes(need, float_bytes(voxels));
  const std::size_t fourier = opt_.backend == Backend::cpu ? plan.total_bytes : 0;
  const std::size_t ray = cfg_.raycast || ray_reference ? float_bytes(voxels) : 0;
  need = add_bytes(need, std::max(fourier, ray));
  const std::size_t avail = available_host_memory();
  if (need <= avail) return "";
  return "needs " + format_bytes(need) + " of host memory, " + format_bytes(avail) + " available";
}

// Runs one volume, turning a failure into a row that says why.
void CpuBench::guarded(const Volume& vol, const Phantom* phantom, CpuBenchResult& res) {
  auto fail = [&](const std::string& why) {
    CpuBenchResult r;
    r.label = res.label;
    r.dims = vol.dims;
    r.skipped = true;
    r.reason = "failed: " + why;
    res = std::move(r);
  };
  try {
    measure(vol, phantom, res);
  } catch (const Error& e) {
    fail(e.what());
  } catch (const std::bad_alloc&) {
    fail("out of memory");
  }
}

void CpuBench::add_phantom_size(std::int64_t n) {
  CpuBenchResult res;
  res.label = std::to_string(n);
  res.dims = {n, n, n};
  const Vec3 spacing{1, 1, 1};
  res.reason = memory_shortfall(res.dims, spacing, false, false);
  res.skipped = !res.reason.empty();
  if (!res.skipped) {
    const Phantom ph = gaussian_phantom(res.dims, spacing);
    const Volume vol = sample_phantom(ph, res.dims, spacing);
    guarded(vol, &ph, res);
  }
  results_.push_back(std::move(res));
}

void CpuBench::add_volume(const std::string& label, const Volume& volume, const Phantom* exact) {
  CpuBenchResult res;
  res.label = label;
  res.dims = volume.dims;
  res.reason = memory_shortfall(volume.dims, volume.spacing, true, !exact);
  res.skipped = !res.reason.empty();
  if (!res.skipped) guarded(volume, exact, res);
  results_.push_back(std::move(res));
}

bool CpuBench::failed() const {
  return std::any_of(results_.begin(), results_.end(),
                     [](const CpuBenchResult& r) { return r.failed(); });
}

void CpuBench::print_table(std::ostream& os) const {
  const bool cuda = opt_.backend == Backend::cuda;
  std::vector<std::string> head = {"N", "construct", "prepare", "fft3d"};
  if (cuda) head.push_back("upload");
  for (const char* h : {"slice", "ifft2d", "crop", "view", "batch views/s"}) head.push_back(h);
  if (cfg_.raycast) head.push_back("raycast view");
  head.push_back("rel L2");
  if (cfg_.raycast) head.push_back("raycast L2");

  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> skipped;
  for (const CpuBenchResult& r : results_) {
    if (r.skipped) {
      skipped.push_back(r.label + (r.failed() ? ": " : ": skipped: ") + r.reason);
      continue;
    }
    std::vector<std::string> row = {r.label, cell(r.construct_ms, 1), cell(r.prepare_ms),
                                    cell(r.fft3d_ms)};
    if (cuda) row.push_back(cell(r.upload_ms));
    for (const Samples* s : {&r.slice_ms, &r.ifft2d_ms, &r.crop_ms, &r.view_ms})
      row.push_back(cell(*s, 3));
    // Views per second: best from the fastest batch, median from the median batch.
    const Stats batch = r.batch_ms.stats();
    row.push_back(fixed(cfg_.batch / batch.min * 1e3, 1) + "/" +
                  fixed(cfg_.batch / batch.median * 1e3, 1));
    if (cfg_.raycast) row.push_back(cell(r.raycast_ms, 1));
    row.push_back(scientific(r.rel_l2, 2) + (r.rel_l2 > cpu_bench_suspect_error ? " (!)" : ""));
    if (cfg_.raycast)
      row.push_back(std::isnan(r.raycast_rel_l2) ? "-" : scientific(r.raycast_rel_l2, 2));
    rows.push_back(row);
  }
  std::vector<std::size_t> w(head.size());
  for (std::size_t c = 0; c < head.size(); ++c) {
    w[c] = head[c].size();
    for (const auto& row : rows) w[c] = std::max(w[c], row[c].size());
  }
  auto print = [&](const std::vector<std::string>& row) {
    for (std::size_t c = 0; c < row.size(); ++c)
      os << (c ? "  " : "") << std::string(w[c] - row[c].size(), ' ') << row[c];
    os << "\n";
  };
  print(head);
  for (const auto& row : rows) print(row);
  for (const std::string& s : skipped) os << s << "\n";
}

void CpuBench::print_notes(std::ostream& os) const {
  for (const CpuBenchResult& r : results_) {
    if (r.skipped) continue;
    os << "renderer " << r.label << ": " << r.description << "\n";
    if (r.rel_l2 > cpu_bench_suspect_error || !std::isfinite(r.rel_l2))
      os << "warning: size " << r.label << " renders with a large error (" << r.rel_l2
         << " against the " << r.reference
         << "); check the images before trusting the timings (sharp-edged volumes err more)\n";
  }
}

#if FVR_BENCH_JSON
namespace {

using nlohmann::json;

json num(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json to_json(const Samples& s) {
  if (s.empty()) return nullptr;
  const Stats st = s.stats();
  return {{"min", num(st.min)}, {"median", num(st.median)}, {"samples", s.values}};
}

json result_json(const CpuBenchResult& r, const CpuBenchConfig& a) {
  json j;
  j["size"] = r.label;
  j["dims"] = r.dims;
  j["skipped"] = r.skipped;
  if (r.skipped) {
    j["reason"] = r.reason;
    return j;
  }
  j["renderer"] = r.description;
  j["detector"] = {{"width", r.detector.width},
                   {"height", r.detector.height},
                   {"du", r.detector.du},
                   {"dv", r.detector.dv}};
  j["memory"] = {{"padded", r.memory.padded},
                 {"fft_width", r.memory.fft_width},
                 {"fft_height", r.memory.fft_height},
                 {"volume_bytes", r.memory.volume_bytes},
                 {"spectrum_bytes", r.memory.spectrum_bytes},
                 {"per_view_bytes", r.memory.per_view_bytes},
                 {"total_bytes", r.memory.total_bytes}};
  j["preparation"] = {{"constructions", a.repeats},
                      {"construct_ms", to_json(r.construct_ms)},
                      {"prepare_ms", to_json(r.prepare_ms)},
                      {"fft3d_ms", to_json(r.fft3d_ms)},
                      {"upload_ms", to_json(r.upload_ms)}};
  j["per_view"] = {{"views", a.views},
                   {"elevation_deg", cpu_bench_elevation},
                   {"slice_ms", to_json(r.slice_ms)},
                   {"ifft2d_ms", to_json(r.ifft2d_ms)},
                   {"crop_ms", to_json(r.crop_ms)},
                   {"total_ms", to_json(r.view_ms)}};
  const Stats batch = r.batch_ms.stats();
  j["batch"] = {{"views", a.batch},
                {"ms", to_json(r.batch_ms)},
                {"views_per_s_best", num(a.batch / batch.min * 1e3)},
                {"views_per_s_median", num(a.batch / batch.median * 1e3)}};
  j["validation"] = {{"azimuth_deg", cpu_bench_check_azimuth},
                     {"elevation_deg", cpu_bench_check_elevation},
                     {"reference", r.reference},
                     {"rel_l2", num(r.rel_l2)}};
  if (a.raycast)
    j["raycast"] = {{"renderer", r.raycast_description},
                    {"ms", to_json(r.raycast_ms)},
                    {"rel_l2", num(r.raycast_rel_l2)}};
  return j;
}

}  // namespace

bool CpuBench::json_supported() { return true; }

std::string CpuBench::json(const std::vector<std::int64_t>& sizes,
                           const std::optional<std::string>& input) const {
  const int threads = cpu_threads(opt_);
  nlohmann::json j;
  j["tool"] = "fvr bench";
  j["version"] = FVR_BENCH_VERSION;
  j["date"] = utc_time();
  j["host"] = {{"cpu", cpu_model()},
               {"hardware_threads", std::thread::hardware_concurrency()},
               {"threads", threads}};
  j["device"] = device_text(opt_.backend);
  j["build"] = lines_of(build_info());
  j["options"] = {{"method", "fourier"},
                  {"backend", backend_name(opt_.backend)},
                  {"filter", filter_name(opt_.filter)},
                  {"pad", opt_.pad},
                  {"compensate", opt_.compensate},
                  {"full_period", opt_.full_period},
                  {"sizes", sizes},
                  {"input", input ? nlohmann::json(*input) : nlohmann::json(nullptr)},
                  {"views", cfg_.views},
                  {"repeats", cfg_.repeats},
                  {"batch", cfg_.batch},
                  {"raycast", cfg_.raycast},
                  {"ray_step", opt_.ray_step},
                  {"threads", threads}};
  nlohmann::json rows = nlohmann::json::array();
  for (const CpuBenchResult& r : results_) rows.push_back(result_json(r, cfg_));
  j["results"] = rows;
  return j.dump(2) + "\n";
}
#else
bool CpuBench::json_supported() { return false; }

std::string CpuBench::json(const std::vector<std::int64_t>&,
                           const std::optional<std::string>&) const {
  throw ArgumentError(
      "--json needs nlohmann_json, which this build of fvr was configured without "
      "(FVR_WITH_JSON)");
}
#endif

}  // namespace fvr::bench
