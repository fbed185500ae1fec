// `fvr bench`: per-stage timings of the pipeline (preparation, per view, batched throughput)
// for a range of volume sizes, with an accuracy check so that fast garbage can't pass.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <thread>

#include "cli/cli_common.hpp"
#include "common/sysmem.hpp"
#include "core/backends.hpp"
#include "fvr/error.hpp"
#include "fvr/geometry.hpp"
#include "fvr/phantom.hpp"
#include "fvr_config.hpp"
#if FVR_HAVE_JSON  // --json (FVR_WITH_JSON); without it, --json is a one-line error
#include <nlohmann/json.hpp>
#endif

namespace fvr::cli {

namespace {

using Clock = std::chrono::steady_clock;
#if FVR_HAVE_JSON
using nlohmann::json;
#endif

constexpr double kElevation = 20.0;  // the timed views: a turntable at this elevation
constexpr double kCheckAzimuth = 30.0, kCheckElevation = 20.0;  // the validated view
constexpr double kSuspectError = 0.05;  // relative L2 error above which a result is flagged

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

struct BenchArgs {
  std::string sizes = "128,256,512";
  RendererArgs renderer;
  int views = 32, repeats = 5, batch = 64;
  bool raycast = false, quiet = false;
  InputArgs input;
  std::string json;
};

struct Stat {
  std::vector<double> samples;
  bool empty() const { return samples.empty(); }
  double min() const {
    return empty() ? std::nan("") : *std::min_element(samples.begin(), samples.end());
  }
  double median() const {
    if (empty()) return std::nan("");
    std::vector<double> s = samples;
    std::sort(s.begin(), s.end());
    const std::size_t n = s.size();
    return n % 2 ? s[n / 2] : 0.5 * (s[n / 2 - 1] + s[n / 2]);
  }
#if FVR_HAVE_JSON
  json to_json() const {
    if (empty()) return nullptr;
    return {{"min", min()}, {"median", median()}, {"samples", samples}};
  }
#endif
};

struct SizeResult {
  std::string label;
  Dims3 dims{0, 0, 0};
  bool skipped = false;
  std::string reason;
  std::string description, raycast_description;
  MemoryPlan memory{};
  Detector detector{};
  Stat construct_ms, prepare_ms, fft3d_ms, upload_ms;
  Stat slice_ms, ifft2d_ms, crop_ms, view_ms;
  Stat batch_ms;
  Stat raycast_ms;
  std::string reference;  // what the checked view was compared with
  double rel_l2 = std::nan(""), raycast_rel_l2 = std::nan("");
};

double relative_l2(const std::vector<float>& a, const std::vector<float>& ref) {
  double num = 0.0, den = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = static_cast<double>(a[i]) - ref[i];
    num += d * d;
    den += static_cast<double>(ref[i]) * ref[i];
  }
  if (!std::isfinite(num)) return std::numeric_limits<double>::infinity();
  return den > 0 ? std::sqrt(num / den) : std::sqrt(num);
}

#if FVR_HAVE_JSON
std::string iso_date() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}
#endif

std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream is(s);
  for (std::string l; std::getline(is, l);)
    if (!l.empty()) out.push_back(l);
  return out;
}

// The device line for the report: the CPU model, or the CUDA line of the build info.
std::string device_text(Backend b) {
  if (b == Backend::cpu) return cpu_model();
  for (const std::string& l : lines_of(build_info()))
    if (l.rfind("CUDA", 0) == 0) return l;
  return "CUDA device";
}

// Runs every stage for one volume. `phantom` (if any) gives the exact reference.
void bench_volume(const Volume& vol, const Phantom* phantom, const RenderOptions& opt,
                  const BenchArgs& a, SizeResult& res) {
  res.dims = vol.dims;
  res.memory = plan_memory(vol.dims, vol.spacing, opt);

  // Preparation, over fresh constructions (the previous renderer freed first).
  std::unique_ptr<Renderer> r;
  for (int i = 0; i < a.repeats; ++i) {
    r.reset();
    auto t0 = Clock::now();
    r = make_renderer(vol, opt);
    res.construct_ms.samples.push_back(ms_since(t0));
    const StageTimes t = r->times();
    res.prepare_ms.samples.push_back(t.prepare_ms);
    res.fft3d_ms.samples.push_back(t.fft3d_ms);
    res.upload_ms.samples.push_back(t.upload_ms);
  }
  res.description = r->description();
  res.detector = r->detector();
  const std::size_t npix = static_cast<std::size_t>(res.detector.width) * res.detector.height;

  // Per view, after one warm-up view that isn't in the timed set.
  std::vector<float> out(npix);
  r->render(rotation_from_azimuth_elevation(7.0, kElevation), std::span<float>(out));
  for (const Mat3& v : turntable(a.views, kElevation)) {
    r->render(v, std::span<float>(out));
    const StageTimes t = r->times();
    res.slice_ms.samples.push_back(t.slice_ms);
    res.ifft2d_ms.samples.push_back(t.ifft2d_ms);
    res.crop_ms.samples.push_back(t.crop_ms);
    res.view_ms.samples.push_back(t.total_ms);
  }

  // Batched throughput.
  {
    const std::vector<Mat3> views = turntable(a.batch, kElevation);
    std::vector<float> many(npix * views.size());
    for (int i = 0; i < a.repeats; ++i) {
      auto t0 = Clock::now();
      r->render_batch(views, std::span<float>(many));
      res.batch_ms.samples.push_back(ms_since(t0));
    }
  }

  // Validation: the check view against the analytic projection, or the ray sum for files.
  const Mat3 check = rotation_from_azimuth_elevation(kCheckAzimuth, kCheckElevation);
  r->render(check, std::span<float>(out));
  const std::vector<float> fourier_view = out;
  r.reset();
  std::vector<float> ref;
  RenderOptions ray_opt = opt;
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
  res.rel_l2 = relative_l2(fourier_view, ref);

  if (a.raycast) {
    if (!ray) ray = make_renderer(vol, ray_opt);
    res.raycast_description = ray->description();
    // The check view doubles as the ray sum's warm-up.
    ray->render(check, std::span<float>(out));
    if (phantom) res.raycast_rel_l2 = relative_l2(out, ref);
    const int n = std::min(a.views, 3);
    for (const Mat3& v : turntable(n, kElevation)) {
      ray->render(v, std::span<float>(out));
      res.raycast_ms.samples.push_back(ray->times().total_ms);
    }
  }
}

// Whether the size fits: the volume, then the larger of the renderer's plan (for the CPU) and
// the ray sum's copy of the volume (the two never live together), and the batch's images.
// Empty when it does, else the reason.
std::string memory_shortfall(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt,
                             const BenchArgs& a, bool volume_loaded, bool ray_reference) {
  const std::size_t voxels = static_cast<std::size_t>(dims[0] * dims[1] * dims[2]);
  const MemoryPlan plan = plan_memory(dims, spacing, opt);
  Volume shape;
  shape.dims = dims;
  shape.spacing = spacing;
  const Detector d = resolve_detector(opt.detector, shape);
  const std::size_t npix = static_cast<std::size_t>(d.width) * d.height;
  std::size_t need = float_bytes(npix * (static_cast<std::size_t>(a.batch) + 3));
  if (!volume_loaded) need += float_bytes(voxels);
  const std::size_t fourier = opt.backend == Backend::cpu ? plan.total_bytes : 0;
  const std::size_t ray = a.raycast || ray_reference ? float_bytes(voxels) : 0;
  need += std::max(fourier, ray);
  const std::size_t avail = detail::available_host_memory();
  if (need <= avail) return "";
  return "needs " + detail::format_bytes(need) + " of host memory, " + detail::format_bytes(avail) +
         " available";
}

// Runs one size, turning a failure into a row that says why (and a non-zero exit).
void bench_guarded(const Volume& vol, const Phantom* phantom, const RenderOptions& opt,
                   const BenchArgs& a, SizeResult& res, bool& failed) {
  auto fail = [&](const std::string& why) {
    SizeResult r;
    r.label = res.label;
    r.dims = vol.dims;
    r.skipped = true;
    r.reason = "failed: " + why;
    res = std::move(r);
    failed = true;
  };
  try {
    bench_volume(vol, phantom, opt, a, res);
  } catch (const Error& e) {
    fail(e.what());
  } catch (const std::bad_alloc&) {
    fail("out of memory");
  }
}

std::string cell(const Stat& s, int digits = 2) {
  if (s.empty()) return "-";
  return fixed(s.min(), digits) + "/" + fixed(s.median(), digits);
}

void print_table(const std::vector<SizeResult>& results, const RenderOptions& opt,
                 const BenchArgs& a) {
  const bool cuda = opt.backend == Backend::cuda;
  std::vector<std::string> head = {"N", "construct", "prepare", "fft3d"};
  if (cuda) head.push_back("upload");
  for (const char* h : {"slice", "ifft2d", "crop", "view", "batch views/s"}) head.push_back(h);
  if (a.raycast) head.push_back("raycast view");
  head.push_back("rel L2");
  if (a.raycast) head.push_back("raycast L2");

  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> skipped;
  for (const SizeResult& r : results) {
    if (r.skipped) {
      const bool fail = r.reason.rfind("failed:", 0) == 0;
      skipped.push_back(r.label + (fail ? ": " : ": skipped: ") + r.reason);
      continue;
    }
    std::vector<std::string> row = {r.label, cell(r.construct_ms, 1), cell(r.prepare_ms),
                                    cell(r.fft3d_ms)};
    if (cuda) row.push_back(cell(r.upload_ms));
    for (const Stat* s : {&r.slice_ms, &r.ifft2d_ms, &r.crop_ms, &r.view_ms})
      row.push_back(cell(*s, 3));
    // Views per second: best from the fastest batch, median from the median batch.
    row.push_back(fixed(a.batch / r.batch_ms.min() * 1e3, 1) + "/" +
                  fixed(a.batch / r.batch_ms.median() * 1e3, 1));
    if (a.raycast) row.push_back(cell(r.raycast_ms, 1));
    char e[48];
    std::snprintf(e, sizeof e, "%.2e%s", r.rel_l2, r.rel_l2 > kSuspectError ? " (!)" : "");
    row.push_back(e);
    if (a.raycast) {
      std::snprintf(e, sizeof e, "%.2e", r.raycast_rel_l2);
      row.push_back(std::isnan(r.raycast_rel_l2) ? "-" : e);
    }
    rows.push_back(row);
  }
  std::vector<std::size_t> w(head.size());
  for (std::size_t c = 0; c < head.size(); ++c) {
    w[c] = head[c].size();
    for (const auto& row : rows) w[c] = std::max(w[c], row[c].size());
  }
  auto print = [&](const std::vector<std::string>& row) {
    for (std::size_t c = 0; c < row.size(); ++c)
      std::cout << (c ? "  " : "") << std::string(w[c] - row[c].size(), ' ') << row[c];
    std::cout << "\n";
  };
  print(head);
  for (const auto& row : rows) print(row);
  for (const std::string& s : skipped) std::cout << s << "\n";
}

#if FVR_HAVE_JSON
json stat_block(const SizeResult& r, const BenchArgs& a) {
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
                      {"construct_ms", r.construct_ms.to_json()},
                      {"prepare_ms", r.prepare_ms.to_json()},
                      {"fft3d_ms", r.fft3d_ms.to_json()},
                      {"upload_ms", r.upload_ms.to_json()}};
  j["per_view"] = {{"views", a.views},
                   {"elevation_deg", kElevation},
                   {"slice_ms", r.slice_ms.to_json()},
                   {"ifft2d_ms", r.ifft2d_ms.to_json()},
                   {"crop_ms", r.crop_ms.to_json()},
                   {"total_ms", r.view_ms.to_json()}};
  j["batch"] = {{"views", a.batch},
                {"ms", r.batch_ms.to_json()},
                {"views_per_s_best", a.batch / r.batch_ms.min() * 1e3},
                {"views_per_s_median", a.batch / r.batch_ms.median() * 1e3}};
  auto num = [](double x) { return std::isfinite(x) ? json(x) : json(nullptr); };
  j["validation"] = {{"azimuth_deg", kCheckAzimuth},
                     {"elevation_deg", kCheckElevation},
                     {"reference", r.reference},
                     {"rel_l2", num(r.rel_l2)}};
  if (a.raycast)
    j["raycast"] = {{"renderer", r.raycast_description},
                    {"ms", r.raycast_ms.to_json()},
                    {"rel_l2", num(r.raycast_rel_l2)}};
  return j;
}

void write_json_file(const json& j, const std::string& path) {
  // Beside the target, then renamed: never a half-written report.
  const std::string tmp = path + ".fvr-tmp";
  {
    std::ofstream f(tmp);
    if (!f) throw FileError("cannot write '" + path + "'");
    f << j.dump(2) << "\n";
    if (!f) throw FileError("write to '" + path + "' failed (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw FileError("cannot write '" + path + "'");
  }
}
#endif

int run_bench(const BenchArgs& a) {
  RenderOptions opt = make_render_options(a.renderer);
  opt.method = Method::fourier;  // the ray sum is timed beside it with --raycast
  if (a.views < 1 || a.repeats < 1 || a.batch < 1)
    throw ArgumentError("--views, --repeats and --batch must be at least 1");
  std::vector<std::int64_t> sizes;
  const bool have_input = !a.input.input.empty();
  if (!have_input) {
    sizes = parse_integers(a.sizes, "--sizes", 1, 64);
    for (std::int64_t n : sizes) {
      if (n < 4 || n > 4096)
        throw ArgumentError("--sizes: sizes must be 4 to 4096 voxels, got " + std::to_string(n));
      gaussian_phantom({n, n, n}, {1, 1, 1});  // throws now, not mid-table, if n is too small
    }
  }
#if !FVR_HAVE_JSON
  if (!a.json.empty())
    throw ArgumentError(
        "--json needs nlohmann_json, which this build of fvr was configured without "
        "(FVR_WITH_JSON)");
#endif
  if (!a.json.empty()) check_writable(a.json);
  if (opt.backend == Backend::cuda && !backend_available(Backend::cuda))
    throw DeviceError("the CUDA backend is not available in this build or on this machine");

  std::optional<LoadedInput> in;
  if (have_input) in = load_input(a.input, &opt);  // before any output: errors print alone

  const int threads = detail::resolve_threads(opt.threads);
  if (!a.quiet) {
    std::cout
        << "fvr bench: fourier/" << backend_name(opt.backend) << ", filter "
        << filter_name(opt.filter) << (opt.compensate ? "" : " uncompensated") << ", pad "
        << opt.pad << ", " << threads << " CPU threads\n"
        << "device: " << device_text(opt.backend) << "\n"
        << "ms as min/median; construct = make_renderer() in all (planning included), of which\n"
        << "prepare = padding and compensation, fft3d = the 3D FFT; preparation over " << a.repeats
        << " constructions, per view over " << a.views << " turntable views (elevation "
        << kElevation << "), batches of " << a.batch << " views (" << a.repeats << " runs)\n"
        << "rel L2: one view (azimuth " << kCheckAzimuth << ", elevation " << kCheckElevation
        << ") against "
        << (have_input && (!is_phantom_input(a.input) ||
                           phantom_band_limited(parse_phantom_input(a.input.input)->name))
                ? "the ray sum"  // load_input keeps no analytic phantom for these
                : "the exact analytic projection")
        << "\n"
        << std::flush;
  }

  std::vector<SizeResult> results;
  bool failed = false;
  if (in) {
    SizeResult res;
    res.label = in->name;
    res.dims = in->volume.dims;
    res.reason = memory_shortfall(in->volume.dims, in->volume.spacing, opt, a, true, !in->phantom);
    res.skipped = !res.reason.empty();
    if (!res.skipped)
      bench_guarded(in->volume, in->phantom ? &*in->phantom : nullptr, opt, a, res, failed);
    results.push_back(std::move(res));
  } else {
    for (std::int64_t n : sizes) {
      SizeResult res;
      res.label = std::to_string(n);
      res.dims = {n, n, n};
      const Vec3 spacing{1, 1, 1};
      res.reason = memory_shortfall(res.dims, spacing, opt, a, false, false);
      res.skipped = !res.reason.empty();
      if (!res.skipped) {
        const Phantom ph = gaussian_phantom(res.dims, spacing);
        const Volume vol = sample_phantom(ph, res.dims, spacing);
        bench_guarded(vol, &ph, opt, a, res, failed);
      }
      results.push_back(std::move(res));
    }
  }

  if (!a.quiet) {
    print_table(results, opt, a);
    for (const SizeResult& r : results) {
      if (r.skipped) continue;
      std::cout << "renderer " << r.label << ": " << r.description << "\n";
      if (r.rel_l2 > kSuspectError || !std::isfinite(r.rel_l2))
        std::cout
            << "warning: size " << r.label << " renders with a large error (" << r.rel_l2
            << " against the " << r.reference
            << "); check the images before trusting the timings (sharp-edged volumes err more)\n";
    }
  }

#if FVR_HAVE_JSON
  if (!a.json.empty()) {
    json j;
    j["tool"] = "fvr bench";
    j["version"] = FVR_VERSION;
    j["date"] = iso_date();
    j["host"] = {{"cpu", cpu_model()},
                 {"hardware_threads", std::thread::hardware_concurrency()},
                 {"threads", threads}};
    j["device"] = device_text(opt.backend);
    j["build"] = lines_of(build_info());
    j["options"] = {{"method", "fourier"},
                    {"backend", backend_name(opt.backend)},
                    {"filter", filter_name(opt.filter)},
                    {"pad", opt.pad},
                    {"compensate", opt.compensate},
                    {"full_period", opt.full_period},
                    {"sizes", sizes},
                    {"input", have_input ? json(a.input.input) : json(nullptr)},
                    {"views", a.views},
                    {"repeats", a.repeats},
                    {"batch", a.batch},
                    {"raycast", a.raycast},
                    {"ray_step", opt.ray_step},
                    {"threads", threads}};
    json rows = json::array();
    for (const SizeResult& r : results) rows.push_back(stat_block(r, a));
    j["results"] = rows;
    write_json_file(j, a.json);
    if (!a.quiet) std::cout << "wrote " << a.json << "\n";
  }
#endif
  if (failed) throw Error("some sizes failed (see the table)");
  return 0;
}

}  // namespace

Command add_bench_command(CLI::App& parent) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* app = parent.add_subcommand(
      "bench", "Time each stage of the pipeline on Gaussian phantoms (or a volume) and check it");
  app->add_option("--sizes", a->sizes, "phantom sizes N (N^3 voxels)")
      ->type_name("N,N,...")
      ->capture_default_str();
  app->add_option("--views", a->views, "timed single views per size")
      ->type_name("N")
      ->capture_default_str();
  app->add_option("--repeats", a->repeats, "renderer constructions and batch runs per size")
      ->type_name("N")
      ->capture_default_str();
  app->add_option("--batch", a->batch, "views per render_batch for the throughput")
      ->type_name("N")
      ->capture_default_str();
  app->add_flag("--raycast", a->raycast, "also time the ray-sum renderer (3 views)");
  app->add_option("--input", a->input.input, "a volume to time instead of the phantoms")
      ->type_name("VOLUME");
  app->add_option("--json", a->json, "write every number to this JSON file")->type_name("FILE");
  app->add_flag("-q,--quiet", a->quiet, "print nothing (with --json)");
  // The renderer options that make sense for timing the Fourier renderer.
  const std::string g = "Renderer";
  RendererArgs& r = a->renderer;
  app->add_option("--backend", r.backend, "cpu or cuda")
      ->type_name("NAME")
      ->capture_default_str()
      ->group(g);
  app->add_option("--filter", r.filter, "nearest, trilinear, sinc[:W], cubic, kb[:W[:BETA]]")
      ->type_name("NAME")
      ->capture_default_str()
      ->group(g);
  app->add_option("--pad", r.pad, "zero-padding factor, 1 to 8")
      ->type_name("F")
      ->capture_default_str()
      ->group(g);
  app->add_flag("--no-compensation", r.no_compensation, "skip the filter pre-compensation")
      ->group(g);
  app->add_flag("--full-period", r.full_period, "inverse FFT over the padded extent")->group(g);
  app->add_option("--size", r.size, "detector pixels (default: the volume's extent)")
      ->type_name("WxH|N")
      ->group(g);
  app->add_option("--threads", r.threads, "CPU threads (0: all cores)")
      ->type_name("N")
      ->capture_default_str()
      ->group(g);
  return {app, [a] { return run_bench(*a); }};
}

}  // namespace fvr::cli
