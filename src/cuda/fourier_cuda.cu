// The CUDA Fourier renderer. Preparation: upload, one fused pad + compensate + flip pass, the
// forward FFT (1D passes that skip the all-zero lines of the padded volume, or one 3D plan).
// Per view: the slice kernel, cuFFT c2r, the crop kernel; one view replays a graph whose
// kernel arguments are updated in place, batches run in chunks with one batched c2r plan.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <sstream>
#include <vector>

#include "common/fourier_plan.hpp"
#include "common/sysmem.hpp"
#include "core/backends.hpp"
#include "cuda/cuda_check.cuh"
#include "cuda/cuda_raii.cuh"
#include "cuda/cuda_renderers.hpp"
#include "cuda/kernels.cuh"
#include "fvr/error.hpp"

namespace fvr::detail {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

int mod(std::int64_t a, std::int64_t p) { return static_cast<int>(((a % p) + p) % p); }

// A run of consecutive padded indices.
struct Run {
  int begin = 0, count = 0;
};

// The padded indices that hold the n source indices (a wrapped range from (-origin) mod p), and
// the ones that don't, each as at most two runs.
std::array<Run, 2> split(int start, int count, int p) {
  Run a{start, std::min(count, p - start)};
  Run b{0, count - a.count};
  return {a, b};
}
std::array<Run, 2> data_runs(int n, int origin_mod, int p) {
  return split((p - origin_mod) % p, n, p);
}
std::array<Run, 2> zero_runs(int n, int origin_mod, int p) {
  return split(((p - origin_mod) % p + n) % p, p - n, p);
}

// Every size the renderer needs, from the plan alone.
struct Sizes {
  FourierPlan plan;
  math::SpectrumLayout layout{};
  int nx = 0, ny = 0, nz = 0;
  int px = 0, py = 0, pz = 0, hx = 0;
  int rx = 0, row = 0;   // complex elements / floats per stored row (rx > hx: padding)
  bool bricked = false;  // the spectrum is re-laid out in bricks after the FFT
  int ox = 0, oy = 0, oz = 0;  // origin mod P
  int mu = 0, mv = 0, hu = 0, w = 0, h = 0;
  std::size_t spectrum_floats = 0, slice_elems = 0, image_floats = 0, out_floats = 0;
};

// Largest group of 4 rows the re-layout stages in shared memory (H100: 227 KiB per block).
constexpr std::size_t kMaxBrickStage = std::size_t{200} << 10;

// The spectrum order: opt.spectrum_order; bricks need py % 4 == 0 and a group of 4 rows that
// fits the re-layout's shared memory, else the rows stay linear.
Sizes make_sizes(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt) {
  const SpectrumOrder order = opt.spectrum_order;
  Sizes s;
  s.plan = make_fourier_plan(dims, spacing, opt);
  s.layout = s.plan.layout();
  s.nx = static_cast<int>(dims[0]);
  s.ny = static_cast<int>(dims[1]);
  s.nz = static_cast<int>(dims[2]);
  s.px = s.layout.px;
  s.py = s.layout.py;
  s.pz = s.layout.pz;
  s.hx = s.layout.hx;
  s.rx = s.hx;
  if (order != SpectrumOrder::linear && s.py % 4 == 0) {
    const int rx = (s.hx + 1) / 2 * 2;  // bricks pair the elements of a row
    if (4 * static_cast<std::size_t>(rx) * sizeof(math::cf32) <= kMaxBrickStage) {
      s.bricked = true;
      s.rx = rx;
    }
  }
  s.layout.rx = s.rx;
  s.row = 2 * s.rx;
  s.ox = mod(s.plan.origin[0], s.px);
  s.oy = mod(s.plan.origin[1], s.py);
  s.oz = mod(s.plan.origin[2], s.pz);
  s.mu = s.plan.mu;
  s.mv = s.plan.mv;
  s.hu = s.mu / 2 + 1;
  s.w = s.plan.detector.width;
  s.h = s.plan.detector.height;
  s.spectrum_floats = static_cast<std::size_t>(s.row) * s.py * s.pz;
  s.slice_elems = static_cast<std::size_t>(s.hu) * s.mv;
  s.image_floats = static_cast<std::size_t>(s.mu) * s.mv;
  s.out_floats = static_cast<std::size_t>(s.w) * s.h;
  return s;
}

// One cuFFT plan's shape in the advanced layout (64-bit).
struct FftShape {
  int rank = 1;
  long long n[3] = {0, 0, 0}, inembed[3] = {0, 0, 0}, onembed[3] = {0, 0, 0};
  long long istride = 1, idist = 0, ostride = 1, odist = 0, batch = 1;
  cufftType type = CUFFT_C2C;
};

// make: build the plan (work area not allocated); else only ask for its work size.
std::size_t fft_plan(cufftHandle h, FftShape f, bool make) {
  std::size_t work = 0;
  if (make)
    FVR_CUFFT_CHECK(cufftMakePlanMany64(h, f.rank, f.n, f.inembed, f.istride, f.idist, f.onembed,
                                        f.ostride, f.odist, f.type, f.batch, &work));
  else
    FVR_CUFFT_CHECK(cufftGetSizeMany64(h, f.rank, f.n, f.inembed, f.istride, f.idist, f.onembed,
                                       f.ostride, f.odist, f.type, f.batch, &work));
  return work;
}

// xy pass: in-place 2D r2c over (y, x) of `planes` consecutive planes (cuFFT's batched 2D).
FftShape xy_shape(const Sizes& s, int planes) {
  FftShape f;
  f.rank = 2;
  f.n[0] = s.py, f.n[1] = s.px;
  f.inembed[0] = s.py, f.inembed[1] = s.row;
  f.onembed[0] = s.py, f.onembed[1] = s.rx;
  f.idist = static_cast<long long>(s.py) * s.row;
  f.odist = static_cast<long long>(s.py) * s.rx;
  f.batch = planes;
  f.type = CUFFT_R2C;
  return f;
}
// z pass: c2c along z of `columns` consecutive (y, x) columns.
FftShape z_shape(const Sizes& s, long long columns) {
  FftShape f;
  f.n[0] = f.inembed[0] = f.onembed[0] = s.pz;
  f.istride = f.ostride = static_cast<long long>(s.py) * s.rx;
  f.idist = f.odist = 1;
  f.batch = columns;
  return f;
}
// The whole padded volume at once.
FftShape full_shape(const Sizes& s) {
  FftShape f;
  f.rank = 3;
  f.n[0] = s.pz, f.n[1] = s.py, f.n[2] = s.px;
  f.inembed[0] = s.pz, f.inembed[1] = s.py, f.inembed[2] = s.row;
  f.onembed[0] = s.pz, f.onembed[1] = s.py, f.onembed[2] = s.rx;
  f.idist = static_cast<long long>(s.spectrum_floats);
  f.odist = static_cast<long long>(s.spectrum_floats / 2);
  f.type = CUFFT_R2C;
  return f;
}
// Inverse 2D FFT of `views` half-plane slices.
FftShape view_shape(const Sizes& s, int views) {
  FftShape f;
  f.rank = 2;
  f.n[0] = s.mv, f.n[1] = s.mu;
  f.inembed[0] = s.mv, f.inembed[1] = s.hu;
  f.onembed[0] = s.mv, f.onembed[1] = s.mu;
  f.idist = static_cast<long long>(s.slice_elems);
  f.odist = static_cast<long long>(s.image_floats);
  f.batch = views;
  f.type = CUFFT_C2R;
  return f;
}

const char* mode_name(PrepareMode m) {
  switch (m) {
    case PrepareMode::skip_zeros:
      return "skip_zeros";
    case PrepareMode::plain_3d:
      return "plain_3d";
  }
  return "?";
}

// The forward-FFT plans of one preparation mode. Both passes of skip_zeros run in chunks (of
// planes, of columns) when one plan over all of them would want a work area larger than
// `work_cap` (cuFFT's strided plans can ask for as much as the whole spectrum).
struct PreparePlans {
  PrepareMode mode = PrepareMode::skip_zeros;
  std::map<int, std::unique_ptr<CufftPlan>> xy;  // 2D r2c of the data planes, by plane count
  int plane_chunk = 0;                           // data planes per xy call
  std::unique_ptr<CufftPlan> cols, cols_last;    // the z pass: a chunk, the last chunk
  std::unique_ptr<CufftPlan> full;               // plain_3d
  long long columns = 0, chunk = 0;
  std::size_t work = 0;
};

// The xy calls of one run of data planes: (first plane, plane count).
std::vector<std::pair<int, int>> xy_pieces(const Run& r, int chunk) {
  std::vector<std::pair<int, int>> out;
  for (int z = r.begin; z < r.begin + r.count; z += chunk)
    out.emplace_back(z, std::min(chunk, r.begin + r.count - z));
  return out;
}

PreparePlans make_prepare_plans(const Sizes& s, PrepareMode mode, bool make, std::size_t work_cap) {
  PreparePlans pp;
  pp.mode = mode;
  if (pp.mode == PrepareMode::plain_3d) {
    pp.full = std::make_unique<CufftPlan>();
    pp.work = fft_plan(pp.full->get(), full_shape(s), make);
    return pp;
  }
  const auto runs = data_runs(s.nz, s.oz, s.pz);
  pp.plane_chunk = std::max(runs[0].count, runs[1].count);
  while (pp.plane_chunk > 1) {
    CufftPlan probe;
    if (fft_plan(probe.get(), xy_shape(s, pp.plane_chunk), false) <= work_cap) break;
    pp.plane_chunk = (pp.plane_chunk + 1) / 2;
  }
  for (const Run& r : runs)
    for (auto [z, count] : xy_pieces(r, pp.plane_chunk)) {
      if (pp.xy.count(count)) continue;
      auto p = std::make_unique<CufftPlan>();
      pp.work = std::max(pp.work, fft_plan(p->get(), xy_shape(s, count), make));
      pp.xy[count] = std::move(p);
    }
  pp.columns = static_cast<long long>(s.py) * s.rx;
  // Fewest chunks whose work area fits the cap (sizes asked of cuFFT without making plans).
  for (long long k = 1;; k *= 2) {
    pp.chunk = (pp.columns + k - 1) / k;
    const long long last = pp.columns - (pp.columns - 1) / pp.chunk * pp.chunk;
    CufftPlan probe;
    std::size_t w = fft_plan(probe.get(), z_shape(s, pp.chunk), false);
    if (last != pp.chunk) {
      CufftPlan probe_last;
      w = std::max(w, fft_plan(probe_last.get(), z_shape(s, last), false));
    }
    if (w <= work_cap || pp.chunk <= 64 || k >= 1024) break;
  }
  const long long last = pp.columns - (pp.columns - 1) / pp.chunk * pp.chunk;
  pp.cols = std::make_unique<CufftPlan>();
  pp.work = std::max(pp.work, fft_plan(pp.cols->get(), z_shape(s, pp.chunk), make));
  if (last != pp.chunk) {
    pp.cols_last = std::make_unique<CufftPlan>();
    pp.work = std::max(pp.work, fft_plan(pp.cols_last->get(), z_shape(s, last), make));
  }
  return pp;
}

int column_chunks(const PreparePlans& pp) {
  return pp.chunk ? static_cast<int>((pp.columns + pp.chunk - 1) / pp.chunk) : 1;
}

// A work area up to the volume's size costs nothing: the volume is freed before the FFT.
std::size_t forward_work_cap(const Sizes& s) {
  return std::max<std::size_t>(static_cast<std::size_t>(s.nx) * s.ny * s.nz * sizeof(float),
                               std::size_t{64} << 20);
}

// Views per batch chunk: about 512 MiB of slices and FFT images, 8 to 1024 views (measured on
// an H100, 2026-12-13: at N = 128, 256 -> 1024 views per chunk went 0.99 -> 0.89 us per view;
// at N = 256, 256 -> 512 went 4.22 -> 4.15; see bench/GPU_NOTES.md).
int default_batch_views(const Sizes& s) {
  const std::size_t per_view = s.slice_elems * sizeof(math::cf32) + s.image_floats * sizeof(float);
  const std::size_t target = std::size_t{512} << 20;
  return static_cast<int>(std::clamp<std::size_t>(target / per_view, 8, 1024));
}

CudaMemoryPlan memory_for(const Sizes& s, int batch, std::size_t prepare_work,
                          std::size_t view_work, int chunks, bool half) {
  CudaMemoryPlan m;
  if (half && s.bricked) m.half = s.spectrum_floats / 2 * 4;  // 4 bytes an element
  m.column_chunks = chunks;
  m.volume = static_cast<std::size_t>(s.nx) * s.ny * s.nz * sizeof(float);
  m.spectrum = s.spectrum_floats * sizeof(float);
  m.tables = static_cast<std::size_t>(s.nx + s.ny + s.nz + s.w + s.h) * 4 +
             static_cast<std::size_t>(batch) * sizeof(math::SliceGeometry);
  m.prepare_work = prepare_work;
  m.view = s.slice_elems * sizeof(math::cf32) + s.image_floats * sizeof(float) +
           s.out_floats * sizeof(float);
  m.batch_views = batch;
  m.batch = static_cast<std::size_t>(batch) *
            (s.slice_elems * sizeof(math::cf32) + s.image_floats * sizeof(float) +
             2 * s.out_floats * sizeof(float));
  m.view_work = view_work;
  return m;
}

// Room left for what cuFFT plans and the runtime allocate on their own (twiddles, graphs).
constexpr std::size_t kDeviceMargin = std::size_t{64} << 20;
// The shared cuFFT work area is never empty, so no plan is handed a null area.
constexpr std::size_t kMinWork = 256;

std::string dims_text(const Dims3& d) {
  return std::to_string(d[0]) + "x" + std::to_string(d[1]) + "x" + std::to_string(d[2]);
}

}  // namespace

CudaMemoryPlan plan_fourier_cuda_memory(const Dims3& dims, const Vec3& spacing,
                                        const RenderOptions& opt, const FourierCudaTuning& tuning) {
  Sizes s = make_sizes(dims, spacing, opt);
  const int batch = tuning.batch_views > 0 ? tuning.batch_views : default_batch_views(s);
  std::size_t prepare_work = 0, view_work = 0;
  int chunks = 1;
  if (cuda_device_present()) {
    try {
      PreparePlans pp = make_prepare_plans(s, tuning.prepare, false, forward_work_cap(s));
      prepare_work = pp.work;
      chunks = column_chunks(pp);
      for (int b : {1, batch}) {
        CufftPlan p;
        view_work = std::max(view_work, fft_plan(p.get(), view_shape(s, b), false));
      }
    } catch (const Error&) {
      // cuFFT declines to size plans this large: report the buffers alone (the renderer
      // itself checks the exact sizes before allocating).
    }
  }
  return memory_for(s, batch, prepare_work, view_work, chunks, tuning.half_spectrum);
}

MemoryPlan plan_memory_cuda(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt) {
  MemoryPlan m;
  if (opt.method == Method::raycast) {
    Volume shape;
    shape.dims = dims;
    shape.spacing = spacing;
    Detector d = resolve_detector(opt.detector, shape);
    m.volume_bytes = static_cast<std::size_t>(dims[0] * dims[1] * dims[2]) * sizeof(float);
    m.per_view_bytes = static_cast<std::size_t>(d.width) * d.height * sizeof(float);
    m.total_bytes = m.volume_bytes + m.per_view_bytes;
    return m;
  }
  CudaMemoryPlan c = plan_fourier_cuda_memory(dims, spacing, opt);
  FourierPlan plan = make_fourier_plan(dims, spacing, opt);
  m.padded = plan.padded;
  m.fft_width = plan.mu;
  m.fft_height = plan.mv;
  m.volume_bytes = c.volume;
  m.spectrum_bytes = c.spectrum;
  m.per_view_bytes = c.view;
  m.total_bytes = c.peak();
  m.stages = {{"upload: the volume (freed before the FFT)", c.volume},
              {"padded volume / spectrum", c.spectrum},
              {"weight and crop tables", c.tables},
              {"forward FFT work area" + std::string(c.prepare_work ? "" : " (no device to ask)") +
                   (c.column_chunks > 1 ? ", columns in " + std::to_string(c.column_chunks) +
                                              " chunks" : ""),
               c.prepare_work},
              {"one view: slice + FFT image + crop", c.view},
              {"batch chunk of " + std::to_string(c.batch_views) + " views", c.batch},
              {"inverse FFT work area", c.view_work},
              {"peak while preparing", c.prepare_peak()},
              {"peak while rendering", c.render_peak()}};
  return m;
}

// ---- the renderer ------------------------------------------------------------------------

// A captured single-view pipeline: slice -> c2r -> crop, optionally with timing events
// between the stages. Its kernel nodes get new arguments for every view.
struct ViewGraph {
  Graph graph;
  GraphExec exec;
  cudaGraphNode_t slice = nullptr, crop = nullptr;
  float* crop_target = nullptr;
};

struct FourierCuda::Impl {
  Sizes s;
  FourierCudaTuning tuning;
  math::KernelPolynomials weights;  // the filter's tap polynomials (taps 0: none)
  CudaMemoryPlan mem;
  std::string description, prepare_report;
  StageTimes times{};
  double last_view_ms = 0;

  Stream stream, copy_stream;
  DeviceBuffer<float> spectrum;
  DeviceBuffer<std::uint32_t> spectrum_half;  // tuning.half_spectrum: one __half2 an element
  float half_inv_scale = 1.f;
  DeviceBuffer<unsigned char> work;
  DeviceBuffer<int> crop_cols, crop_rows;
  // One view.
  DeviceBuffer<math::cf32> slice1;
  DeviceBuffer<float> image1, out1;
  CufftPlan plan1;
  // One view to host memory: a page-locked staging image, copied out in bands (copy_to_host).
  static constexpr int kMaxHostBands = 8;
  PinnedBuffer<float> host1;
  std::vector<std::unique_ptr<Event>> band_copied;
  // Batches.
  int batch = 0;
  DeviceBuffer<math::cf32> slices;
  DeviceBuffer<float> images;
  std::array<DeviceBuffer<float>, 2> outs;  // chunks on their way to host memory
  DeviceBuffer<math::SliceGeometry> geoms;
  CufftPlan planb;
  std::map<int, std::unique_ptr<CufftPlan>> tail_plans;  // batched plans for short last chunks
  std::map<int, std::unique_ptr<DeviceBuffer<unsigned char>>> tail_work;
  Event computed[2];
  struct ChunkEvents {
    Event e[4];
    bool pending = false;
  };
  std::array<ChunkEvents, 8> chunk_events;
  double acc_slice = 0, acc_fft = 0, acc_crop = 0;
  // Single views: `timed` has events between the stages (render(), StageTimes); `fast` has
  // none, since each event node adds a dependency step (render_device()).
  ViewGraph timed, fast;
  Event view_events[4];
  Event fast_start, fast_end;

  SliceArgs slice_args(math::cf32* out, std::size_t stride) const {
    SliceArgs a;
    a.spec = reinterpret_cast<const math::cf32*>(spectrum.get());
    a.layout = s.layout;
    a.bricked = s.bricked;
    a.filter = s.plan.filter;
    a.hu = s.hu;
    a.mv = s.mv;
    a.out = out;
    a.out_stride = stride;
    a.block_x = tuning.slice_block_x;
    a.per_tap_loads = tuning.per_tap_loads;
    if (!tuning.direct_weights) a.weights = weights;
    if (spectrum_half.size() > 0) {
      a.spec_half = spectrum_half.get();
      a.half_inv_scale = half_inv_scale;
    }
    return a;
  }
  CropArgs crop_args(const float* image, float* out) const {
    CropArgs a;
    a.image = image;
    a.image_stride = s.image_floats;
    a.mu = s.mu;
    a.cols = crop_cols.get();
    a.rows = crop_rows.get();
    a.w = s.w;
    a.h = s.h;
    a.out = out;
    a.out_stride = s.out_floats;
    return a;
  }

  void prepare(const Volume& v, PreparePlans& pp, std::size_t view_work);
  void make_half_copy(const Volume& v);
  void make_view_resources();
  void build_graph(ViewGraph& vg, bool with_events);
  void render_one(ViewGraph& vg, const math::SliceGeometry& g, float* d_out);
  void copy_to_host(const float* d_image, std::span<float> out);
  void render_chunks(std::span<const math::SliceGeometry> g, float* d_out, float* host_out);
  cufftHandle batch_plan(int views);
  void collect(ChunkEvents& ce);
};

FourierCuda::FourierCuda(const Volume& v, const RenderOptions& opt, const FourierCudaTuning& tuning)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.s = make_sizes(v.dims, v.spacing, opt);
  m.tuning = tuning;
  const Sizes& s = m.s;
  m.weights = math::make_kernel_polynomials(s.plan.filter);
  // Plans first (no work areas yet): their sizes go into the memory check.
  PreparePlans pp = make_prepare_plans(s, tuning.prepare, true, forward_work_cap(s));
  std::size_t view_work = fft_plan(m.plan1.get(), view_shape(s, 1), true);
  int batch = tuning.batch_views > 0 ? tuning.batch_views : default_batch_views(s);
  const std::size_t avail = available_device_memory();
  const int chunks = column_chunks(pp);
  // Fewer views per chunk where memory is short; the spectrum itself must fit.
  while (tuning.batch_views == 0 && batch > 1 &&
         memory_for(s, batch, pp.work, view_work, chunks, tuning.half_spectrum).peak() +
                 kDeviceMargin >
             avail)
    batch /= 2;
  {
    CufftPlan probe;
    view_work = std::max(view_work, fft_plan(probe.get(), view_shape(s, batch), false));
  }
  m.mem = memory_for(s, batch, pp.work, view_work, chunks, tuning.half_spectrum);
  m.batch = batch;
  {
    std::ostringstream what;
    what << "the CUDA Fourier renderer of " << dims_text(v.dims) << " voxels at pad " << opt.pad
         << " (spectrum " << dims_text(s.plan.padded) << ", " << format_bytes(m.mem.spectrum)
         << ")";
    require_device_memory(m.mem.peak() + kDeviceMargin, what.str());
  }
  m.prepare(v, pp, view_work);
  pp = PreparePlans{};  // the forward plans are done with
  m.make_view_resources();
  m.build_graph(m.timed, true);
  m.build_graph(m.fast, false);

  std::ostringstream os;
  os << "fourier/cuda " << filter_name(opt.filter) << (s.plan.compensate ? "" : " uncompensated")
     << " pad " << opt.pad << " (" << dims_text(v.dims) << " -> " << dims_text(s.plan.padded)
     << ", image FFT " << s.mu << "x" << s.mv << (s.bricked ? ", bricked spectrum" : "") << ", "
     << cuda_device_info().name << ")";
  m.description = os.str();
}

FourierCuda::~FourierCuda() = default;

// Upload, the fused pad + compensate + flip pass, then (the volume freed) the forward FFT.
void FourierCuda::Impl::prepare(const Volume& v, PreparePlans& pp, std::size_t view_work) {
  spectrum.allocate(s.spectrum_floats, "the padded spectrum");
  const std::size_t plane_floats = static_cast<std::size_t>(s.py) * s.row;
  const std::size_t plane_elems = static_cast<std::size_t>(s.py) * s.rx;
  Event e0, e1;
  {
    DeviceBuffer<float> d_vol(v.data.size(), "the volume");
    std::array<DeviceBuffer<float>, 3> d_w;
    for (int a = 0; a < 3; ++a)
      d_w[a].allocate(s.plan.weights[a].size(), "the compensation weights");
    const auto t0 = Clock::now();
    FVR_CUDA_CHECK(cudaMemcpyAsync(d_vol.get(), v.data.data(), d_vol.bytes(),
                                   cudaMemcpyHostToDevice, stream.get()));
    for (int a = 0; a < 3; ++a) {
      const auto& w = s.plan.weights[a];
      FVR_CUDA_CHECK(cudaMemcpyAsync(d_w[a].get(), w.data(), w.size() * sizeof(float),
                                     cudaMemcpyHostToDevice, stream.get()));
    }
    stream.synchronize();
    times.upload_ms = ms_since(t0);

    e0.record(stream.get());
    PrepareArgs a;
    a.vol = d_vol.get();
    a.nx = s.nx, a.ny = s.ny, a.nz = s.nz;
    a.wx = d_w[0].get(), a.wy = d_w[1].get(), a.wz = d_w[2].get();
    a.ox = s.ox, a.oy = s.oy, a.oz = s.oz;
    a.px = s.px, a.py = s.py, a.pz = s.pz;
    a.row = s.row;
    a.out = spectrum.get();
    if (pp.mode == PrepareMode::plain_3d) {
      launch_prepare(a, true, stream.get());
    } else {
      launch_prepare(a, false, stream.get());
      for (const Run& r : zero_runs(s.nz, s.oz, s.pz))
        if (r.count)
          FVR_CUDA_CHECK(cudaMemsetAsync(spectrum.get() + r.begin * plane_floats, 0,
                                         r.count * plane_floats * sizeof(float), stream.get()));
    }
    e1.record(stream.get());
    stream.synchronize();
  }  // the volume and weights go here, before the FFT's work area comes
  times.prepare_ms = elapsed_ms(e0, e1);
  work.allocate(std::max({pp.work, view_work, kMinWork}), "the cuFFT work area");
  auto use = [&](CufftPlan* p) {
    if (!p) return;
    FVR_CUFFT_CHECK(cufftSetStream(p->get(), stream.get()));
    FVR_CUFFT_CHECK(cufftSetWorkArea(p->get(), work.get()));
  };
  for (auto& [planes, p] : pp.xy) use(p.get());
  use(pp.cols.get());
  use(pp.cols_last.get());
  use(pp.full.get());

  float* re = spectrum.get();
  auto* cx = reinterpret_cast<cufftComplex*>(spectrum.get());
  std::vector<std::pair<const char*, std::unique_ptr<Event>>> marks;
  auto mark = [&](const char* name) {
    marks.emplace_back(name, std::make_unique<Event>());
    marks.back().second->record(stream.get());
  };
  mark("");
  if (pp.mode == PrepareMode::plain_3d) {
    FVR_CUFFT_CHECK(cufftExecR2C(pp.full->get(), re, cx));
    mark("r2c 3D");
  } else {
    // 2D transforms of the planes that hold data; the zero planes stay zero until z.
    for (const Run& r : data_runs(s.nz, s.oz, s.pz))
      for (auto [z, count] : xy_pieces(r, pp.plane_chunk))
        FVR_CUFFT_CHECK(cufftExecR2C(pp.xy.at(count)->get(), re + z * plane_floats,
                                     cx + z * plane_elems));
    mark("xy");
    for (long long c0 = 0; c0 < pp.columns; c0 += pp.chunk) {
      cufftHandle h = c0 + pp.chunk <= pp.columns ? pp.cols->get() : pp.cols_last->get();
      FVR_CUFFT_CHECK(cufftExecC2C(h, cx + c0, cx + c0, CUFFT_FORWARD));
    }
    mark("z");
  }
  if (s.bricked) {
    launch_brick(reinterpret_cast<math::cf32*>(cx),
                 static_cast<std::size_t>(s.py) * s.pz / 4, s.rx, stream.get());
    mark("bricks");
  }
  stream.synchronize();
  times.fft3d_ms = elapsed_ms(*marks.front().second, *marks.back().second);
  std::ostringstream os;
  os.precision(3);
  os << mode_name(pp.mode) << ": ";
  for (std::size_t i = 1; i < marks.size(); ++i)
    os << (i > 1 ? ", " : "") << marks[i].first << " "
       << elapsed_ms(*marks[i - 1].second, *marks[i].second) << " ms";
  if (column_chunks(pp) > 1) os << " (columns in " << column_chunks(pp) << " chunks)";
  prepare_report = os.str();
  if (work.bytes() > std::max(view_work, kMinWork))
    work.allocate(std::max(view_work, kMinWork), "the cuFFT work area");
  if (mem.half > 0) make_half_copy(v);
}

// |F(k)| <= sum |padded volume| for every k: scaled by 2^15 / that bound, no fp16 value can
// overflow (65504), and the scale is a power of two, so scaling back is exact.
void FourierCuda::Impl::make_half_copy(const Volume& v) {
  double bound = 0;
  const auto& w = s.plan.weights;
  for (int k = 0; k < s.nz; ++k)
    for (int j = 0; j < s.ny; ++j) {
      const float* row = v.data.data() + (static_cast<std::size_t>(k) * s.ny + j) * s.nx;
      double sum = 0;
      for (int i = 0; i < s.nx; ++i)
        sum += std::fabs(static_cast<double>(row[i]) * w[0][static_cast<std::size_t>(i)]);
      bound += sum * std::fabs(static_cast<double>(w[1][static_cast<std::size_t>(j)]) *
                               w[2][static_cast<std::size_t>(k)]);
    }
  const int e = bound > 0 ? static_cast<int>(std::floor(std::log2(32768.0 / bound))) : 0;
  const float scale = std::ldexp(1.0f, std::clamp(e, -120, 120));
  half_inv_scale = 1.0f / scale;
  const std::size_t elems = s.spectrum_floats / 2;
  spectrum_half.allocate(elems, "the fp16 spectrum");
  launch_to_half(reinterpret_cast<const math::cf32*>(spectrum.get()), spectrum_half.get(), elems,
                 scale, stream.get());
  stream.synchronize();
}

void FourierCuda::Impl::make_view_resources() {
  std::vector<int> cols(static_cast<std::size_t>(s.w)), rows(static_cast<std::size_t>(s.h));
  for (int a = 0; a < s.w; ++a) cols[static_cast<std::size_t>(a)] = fft_index(a, s.w / 2, s.mu);
  for (int b = 0; b < s.h; ++b) rows[static_cast<std::size_t>(b)] = fft_index(b, s.h / 2, s.mv);
  crop_cols.allocate(cols.size(), "the crop table");
  crop_rows.allocate(rows.size(), "the crop table");
  FVR_CUDA_CHECK(
      cudaMemcpy(crop_cols.get(), cols.data(), cols.size() * sizeof(int), cudaMemcpyHostToDevice));
  FVR_CUDA_CHECK(
      cudaMemcpy(crop_rows.get(), rows.data(), rows.size() * sizeof(int), cudaMemcpyHostToDevice));

  slice1.allocate(s.slice_elems, "the slice");
  image1.allocate(s.image_floats, "the image FFT");
  out1.allocate(s.out_floats, "the image");
  if (tuning.host_bands > 0) {
    host1 = PinnedBuffer<float>(s.out_floats);
    for (int b = 0; b < std::min(tuning.host_bands, kMaxHostBands); ++b)
      band_copied.push_back(std::make_unique<Event>(cudaEventDisableTiming));
  }
  slices.allocate(static_cast<std::size_t>(batch) * s.slice_elems, "the batch slices");
  images.allocate(static_cast<std::size_t>(batch) * s.image_floats, "the batch image FFTs");
  for (auto& o : outs)
    o.allocate(static_cast<std::size_t>(batch) * s.out_floats, "the batch images");
  std::size_t wb = fft_plan(planb.get(), view_shape(s, batch), true);
  if (wb > work.bytes()) work.allocate(wb, "the cuFFT work area");  // before any graph uses it
  for (CufftPlan* p : {&plan1, &planb}) {
    FVR_CUFFT_CHECK(cufftSetStream(p->get(), stream.get()));
    FVR_CUFFT_CHECK(cufftSetWorkArea(p->get(), work.get()));
  }
}

// slice -> c2r (captured from cuFFT) -> crop; with_events: an event record before, between
// and after the stages (view_events[0..3]).
void FourierCuda::Impl::build_graph(ViewGraph& vg, bool with_events) {
  cudaGraph_t fft_graph = nullptr;
  FVR_CUDA_CHECK(cudaStreamBeginCapture(stream.get(), cudaStreamCaptureModeThreadLocal));
  cufftResult r =
      cufftExecC2R(plan1.get(), reinterpret_cast<cufftComplex*>(slice1.get()), image1.get());
  cudaError_t e = cudaStreamEndCapture(stream.get(), &fft_graph);
  Graph fft_owner(fft_graph);
  FVR_CUFFT_CHECK(r);
  FVR_CUDA_CHECK(e);

  cudaGraph_t g = nullptr;
  FVR_CUDA_CHECK(cudaGraphCreate(&g, 0));
  vg.graph.reset(g);
  cudaGraphNode_t last = nullptr;
  auto event = [&](int i) {
    if (!with_events) return;
    cudaGraphNode_t n = nullptr;
    FVR_CUDA_CHECK(cudaGraphAddEventRecordNode(&n, g, last ? &last : nullptr, last ? 1 : 0,
                                               view_events[i].get()));
    last = n;
  };
  event(0);
  const math::SliceGeometry identity_view = make_slice_geometry(s.plan, identity3());
  vg.slice = add_slice_node(g, last, slice_args(slice1.get(), s.slice_elems), identity_view);
  last = vg.slice;
  event(1);
  cudaGraphNode_t fft = nullptr;
  FVR_CUDA_CHECK(cudaGraphAddChildGraphNode(&fft, g, &last, 1, fft_graph));
  last = fft;
  event(2);
  vg.crop = add_crop_node(g, last, crop_args(image1.get(), out1.get()));
  last = vg.crop;
  event(3);
  vg.crop_target = out1.get();
  vg.exec.instantiate(g);
}

void FourierCuda::Impl::render_one(ViewGraph& vg, const math::SliceGeometry& g, float* d_out) {
  update_slice_node(vg.exec.get(), vg.slice, slice_args(slice1.get(), s.slice_elems), g);
  if (d_out != vg.crop_target) {
    update_crop_node(vg.exec.get(), vg.crop, crop_args(image1.get(), d_out));
    vg.crop_target = d_out;
  }
  FVR_CUDA_CHECK(cudaGraphLaunch(vg.exec.get(), stream.get()));
}

// One image from device memory to `out` (host), after the work queued on the stream. By
// default (tuning.host_bands 0) and for page-locked destinations: one direct copy. With
// host_bands > 0 a pageable destination (a NumPy array, a std::vector) is reached through the
// page-locked staging image: the device copies band b + 1 into it while the host copies band b
// out. A direct pageable copy stages through the driver's own buffers at a fraction of the
// link's rate (a 512^2 image: 129 us, against 26 us into page-locked memory and 28 us of host
// memcpy; H200, bench/GPU_NOTES.md run 8).
void FourierCuda::Impl::copy_to_host(const float* d_image, std::span<float> out) {
  // Page-locked (cudaHostAlloc, cudaHostRegister) is what cudaHostGetFlags knows; the memory
  // type of cudaPointerGetAttributes may call pageable memory "host" where the driver gives the
  // GPU access to all of it (HMM).
  auto page_locked = [&] {
    unsigned flags = 0;
    const bool yes = cudaHostGetFlags(&flags, out.data()) == cudaSuccess;
    cudaGetLastError();  // the failure for pageable memory is not sticky; clear it
    return yes;
  };
  if (tuning.host_bands <= 0 || out.size() > host1.size() || page_locked()) {
    FVR_CUDA_CHECK(cudaMemcpyAsync(out.data(), d_image, out.size() * sizeof(float),
                                   cudaMemcpyDeviceToHost, stream.get()));
    stream.synchronize();
    return;
  }
  const int bands = static_cast<int>(band_copied.size());
  const std::size_t band = (out.size() + bands - 1) / bands;
  for (int b = 0; b < bands; ++b) {
    const std::size_t first = std::min(out.size(), b * band);
    const std::size_t count = std::min(out.size() - first, band);
    if (count)
      FVR_CUDA_CHECK(cudaMemcpyAsync(host1.get() + first, d_image + first, count * sizeof(float),
                                     cudaMemcpyDeviceToHost, stream.get()));
    band_copied[static_cast<std::size_t>(b)]->record(stream.get());
  }
  for (int b = 0; b < bands; ++b) {
    const std::size_t first = std::min(out.size(), b * band);
    const std::size_t count = std::min(out.size() - first, band);
    band_copied[static_cast<std::size_t>(b)]->synchronize();
    if (count) std::memcpy(out.data() + first, host1.get() + first, count * sizeof(float));
  }
}

cufftHandle FourierCuda::Impl::batch_plan(int views) {
  if (views == batch) return planb.get();
  auto it = tail_plans.find(views);
  if (it != tail_plans.end()) return it->second->get();
  if (tail_plans.size() >= 4) {  // a few short-chunk sizes are kept; drop them past that
    stream.synchronize();
    tail_plans.clear();
    tail_work.clear();
  }
  auto plan = std::make_unique<CufftPlan>();
  std::size_t wb = fft_plan(plan->get(), view_shape(s, views), true);
  void* area = work.get();
  if (wb > work.bytes()) {  // never move the shared area: the graph's FFT refers to it
    require_device_memory(wb, "the cuFFT work area of a batch of " + std::to_string(views));
    auto own = std::make_unique<DeviceBuffer<unsigned char>>(wb, "the cuFFT work area");
    area = own->get();
    tail_work[views] = std::move(own);
  }
  FVR_CUFFT_CHECK(cufftSetStream(plan->get(), stream.get()));
  FVR_CUFFT_CHECK(cufftSetWorkArea(plan->get(), area));
  cufftHandle h = plan->get();
  tail_plans[views] = std::move(plan);
  return h;
}

void FourierCuda::Impl::collect(ChunkEvents& ce) {
  if (!ce.pending) return;
  ce.e[3].synchronize();
  acc_slice += elapsed_ms(ce.e[0], ce.e[1]);
  acc_fft += elapsed_ms(ce.e[1], ce.e[2]);
  acc_crop += elapsed_ms(ce.e[2], ce.e[3]);
  ce.pending = false;
}

// Chunks of `batch` views: slices of the whole chunk in one launch, one batched c2r, one crop.
// d_out: the images go there (device). Else they go to host_out through two device chunk
// buffers, the copy of one chunk overlapping the work on the next.
void FourierCuda::Impl::render_chunks(std::span<const math::SliceGeometry> g, float* d_out,
                                      float* host_out) {
  const std::size_t n = g.size();
  if (geoms.size() < n) geoms.allocate(n, "the view geometry");
  // From pageable memory: returns once staged, so `g` may go away after.
  FVR_CUDA_CHECK(cudaMemcpyAsync(geoms.get(), g.data(), n * sizeof(math::SliceGeometry),
                                 cudaMemcpyHostToDevice, stream.get()));
  acc_slice = acc_fft = acc_crop = 0;
  const std::size_t chunks = (n + batch - 1) / batch;
  auto copy_out = [&](std::size_t c) {
    const std::size_t first = c * batch, count = std::min<std::size_t>(batch, n - first);
    FVR_CUDA_CHECK(cudaStreamWaitEvent(copy_stream.get(), computed[c % 2].get(), 0));
    // Pageable destination: returns when the copy is done, while the next chunk computes.
    FVR_CUDA_CHECK(cudaMemcpyAsync(host_out + first * s.out_floats, outs[c % 2].get(),
                                   count * s.out_floats * sizeof(float), cudaMemcpyDeviceToHost,
                                   copy_stream.get()));
  };
  for (std::size_t c = 0; c < chunks; ++c) {
    const std::size_t first = c * batch;
    const int count = static_cast<int>(std::min<std::size_t>(batch, n - first));
    ChunkEvents& ce = chunk_events[c % chunk_events.size()];
    collect(ce);
    cufftHandle plan = batch_plan(count);
    ce.e[0].record(stream.get());
    launch_slice(slice_args(slices.get(), s.slice_elems), math::SliceGeometry{},
                 geoms.get() + first, count, stream.get());
    ce.e[1].record(stream.get());
    FVR_CUFFT_CHECK(
        cufftExecC2R(plan, reinterpret_cast<cufftComplex*>(slices.get()), images.get()));
    ce.e[2].record(stream.get());
    float* dst = d_out ? d_out + first * s.out_floats : outs[c % 2].get();
    launch_crop(crop_args(images.get(), dst), count, stream.get());
    ce.e[3].record(stream.get());
    ce.pending = true;
    if (!d_out) {
      computed[c % 2].record(stream.get());
      if (c > 0) copy_out(c - 1);  // outs[(c+1) % 2] is free again once this returns
    }
  }
  if (!d_out && chunks > 0) copy_out(chunks - 1);
  for (auto& ce : chunk_events) collect(ce);
  stream.synchronize();
  copy_stream.synchronize();
}

const Detector& FourierCuda::detector() const { return impl_->s.plan.detector; }
StageTimes FourierCuda::times() const { return impl_->times; }
std::string FourierCuda::description() const { return impl_->description; }
const CudaMemoryPlan& FourierCuda::device_memory() const { return impl_->mem; }
int FourierCuda::batch_views() const { return impl_->batch; }
double FourierCuda::last_view_device_ms() const { return impl_->last_view_ms; }
std::string FourierCuda::prepare_report() const { return impl_->prepare_report; }

MemoryPlan FourierCuda::memory() const {
  const Impl& m = *impl_;
  MemoryPlan p;
  p.padded = m.s.plan.padded;
  p.fft_width = m.s.mu;
  p.fft_height = m.s.mv;
  p.volume_bytes = m.mem.volume;
  p.spectrum_bytes = m.mem.spectrum;
  p.per_view_bytes = m.mem.view;
  p.total_bytes = m.mem.peak();
  return p;
}

void FourierCuda::render(const Mat3& r, std::span<float> out) {
  check_output(1, out);
  Impl& m = *impl_;
  const math::SliceGeometry g = make_slice_geometry(m.s.plan, r);  // validates r
  const auto t0 = Clock::now();
  m.render_one(m.timed, g, m.out1.get());
  m.copy_to_host(m.out1.get(), out);
  m.times.slice_ms = elapsed_ms(m.view_events[0], m.view_events[1]);
  m.times.ifft2d_ms = elapsed_ms(m.view_events[1], m.view_events[2]);
  m.times.crop_ms = elapsed_ms(m.view_events[2], m.view_events[3]);
  m.last_view_ms = elapsed_ms(m.view_events[0], m.view_events[3]);
  m.times.total_ms = ms_since(t0);
}

void FourierCuda::render_batch(std::span<const Mat3> views, std::span<float> out) {
  check_output(views.size(), out);
  if (views.size() <= 1) return Renderer::render_batch(views, out);
  Impl& m = *impl_;
  std::vector<math::SliceGeometry> g;
  g.reserve(views.size());
  for (const Mat3& r : views) g.push_back(make_slice_geometry(m.s.plan, r));  // validates all
  const auto t0 = Clock::now();
  m.render_chunks(g, nullptr, out.data());
  m.times.slice_ms = m.acc_slice;
  m.times.ifft2d_ms = m.acc_fft;
  m.times.crop_ms = m.acc_crop;
  m.times.total_ms = ms_since(t0);
}

void FourierCuda::render_device(std::span<const Mat3> views, float* d_out) {
  Impl& m = *impl_;
  if (views.empty()) return;
  if (!is_device_pointer(d_out)) throw ArgumentError("render_device needs a pointer to device memory");
  std::vector<math::SliceGeometry> g;
  g.reserve(views.size());
  for (const Mat3& r : views) g.push_back(make_slice_geometry(m.s.plan, r));
  const auto t0 = Clock::now();
  if (g.size() == 1) {
    // The graph without events; the stage split stays that of the last render().
    m.fast_start.record(m.stream.get());
    m.render_one(m.fast, g[0], d_out);
    m.fast_end.record(m.stream.get());
    m.stream.synchronize();
    m.last_view_ms = elapsed_ms(m.fast_start, m.fast_end);
  } else {
    m.render_chunks(g, d_out, nullptr);
    m.times.slice_ms = m.acc_slice;
    m.times.ifft2d_ms = m.acc_fft;
    m.times.crop_ms = m.acc_crop;
  }
  m.times.total_ms = ms_since(t0);
}

std::unique_ptr<Renderer> make_fourier_cuda(const Volume& v, const RenderOptions& opt) {
  return std::make_unique<FourierCuda>(v, opt);
}

}  // namespace fvr::detail
