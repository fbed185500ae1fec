// `fvr bench`: the command line of the CPU benchmark (bench/lib/cpu_bench.hpp), which times
// each stage of the pipeline for a range of volume sizes and checks one view, so that fast
// garbage can't pass.
#include <iostream>
#include <memory>
#include <optional>

#include "cli/cli_common.hpp"
#include "cpu_bench.hpp"
#include "fvr/error.hpp"
#include "fvr/io.hpp"
#include "fvr/phantom.hpp"
#include "fvr/renderer.hpp"

namespace fvr::cli {

namespace {

struct BenchArgs {
  std::string sizes = "128,256,512";
  RendererArgs renderer;
  bench::CpuBenchConfig config;
  bool quiet = false;
  InputArgs input;
  std::string json;
};

int run_bench(const BenchArgs& a) {
  RenderOptions opt = make_render_options(a.renderer);
  opt.method = Method::fourier;  // the ray sum is timed beside it with --raycast
  bench::CpuBench b(opt, a.config);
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
  if (!a.json.empty() && !bench::CpuBench::json_supported())
    throw ArgumentError(
        "--json needs nlohmann_json, which this build of fvr was configured without "
        "(FVR_WITH_JSON)");
  if (!a.json.empty()) check_writable(a.json);
  if (opt.backend == Backend::cuda && !backend_available(Backend::cuda))
    throw DeviceError("the CUDA backend is not available in this build or on this machine");

  std::optional<LoadedInput> in;
  if (have_input) {
    in = load_input(a.input, &opt);  // before any output: errors print alone
    if (!a.json.empty()) check_output_not_input(a.json, in->info.files);
  }

  if (!a.quiet) {
    // load_input keeps no analytic phantom for files and the band-limited phantoms.
    const bool exact =
        !have_input || (is_phantom_input(a.input) &&
                        !phantom_band_limited(parse_phantom_input(a.input.input)->name));
    b.print_header(std::cout, exact);
  }
  if (in)
    b.add_volume(in->name, in->volume, in->phantom ? &*in->phantom : nullptr);
  else
    for (std::int64_t n : sizes) b.add_phantom_size(n);

  if (!a.quiet) {
    b.print_table(std::cout);
    b.print_notes(std::cout);
  }
  if (!a.json.empty()) {
    // Staged beside it and renamed when whole (never a partial report, never over an input).
    StagedOutput out(a.json);
    bench::write_text_file(out.path(),
                           b.json(sizes, have_input ? std::optional(a.input.input) : std::nullopt),
                           a.json);
    out.commit();
    if (!a.quiet) std::cout << "wrote " << a.json << "\n";
  }
  if (b.failed()) throw Error("some sizes failed (see the table)");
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
  app->add_option("--views", a->config.views, "timed single views per size")
      ->type_name("N")
      ->capture_default_str();
  app->add_option("--repeats", a->config.repeats, "renderer constructions and batch runs per size")
      ->type_name("N")
      ->capture_default_str();
  app->add_option("--batch", a->config.batch, "views per render_batch for the throughput")
      ->type_name("N")
      ->capture_default_str();
  app->add_flag("--raycast", a->config.raycast, "also time the ray-sum renderer (3 views)");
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
