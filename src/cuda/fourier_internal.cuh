#pragma once
// What the three files of the CUDA Fourier renderer share: every size from the plan alone and the
// memory plan (memory_plan.cu), the forward FFT's cuFFT plans (forward_fft.cu, host code), and
// the renderer itself (fourier_cuda.cu).
#include <cufft.h>

#include <cstddef>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "common/fourier_plan.hpp"
#include "cuda/cuda_raii.cuh"
#include "fvr/cuda.hpp"

namespace fvr::detail {

// The padded indices that hold the n source indices (a wrapped range from (-origin) mod p), and
// the ones that don't, each as at most two runs: common/pad_math.hpp, as the CPU's pruned FFT.
using Run = math::PadRun;
using math::data_runs;
using math::zero_runs;

// Every size the renderer needs, from the plan alone.
struct Sizes {
  FourierPlan plan;
  math::SpectrumLayout layout{};
  int nx = 0, ny = 0, nz = 0;
  int px = 0, py = 0, pz = 0, hx = 0;
  int rx = 0, row = 0;         // complex elements / floats per stored row (rx > hx: padding)
  bool bricked = false;        // the spectrum is re-laid out in bricks after the FFT
  int ox = 0, oy = 0, oz = 0;  // origin mod P
  int mu = 0, mv = 0, hu = 0, w = 0, h = 0;
  std::size_t spectrum_floats = 0, slice_elems = 0, image_floats = 0, out_floats = 0;
};

// The spectrum order: opt.spectrum_order; bricks need py % 4 == 0 and a group of 4 rows that
// fits the re-layout's shared memory, else the rows stay linear.
Sizes make_sizes(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt);

// One cuFFT plan's shape in the advanced layout (64-bit).
struct FftShape {
  int rank = 1;
  long long n[3] = {0, 0, 0}, inembed[3] = {0, 0, 0}, onembed[3] = {0, 0, 0};
  long long istride = 1, idist = 0, ostride = 1, odist = 0, batch = 1;
  cufftType type = CUFFT_C2C;
};

// make: build the plan (work area not allocated); else only ask for its work size.
std::size_t fft_plan(cufftHandle h, FftShape f, bool make);
// Inverse 2D FFT of `views` half-plane slices.
FftShape view_shape(const Sizes& s, int views);

const char* mode_name(cuda::PrepareMode m);

// The forward-FFT plans of one preparation mode. Both passes of skip_zeros run in chunks (of
// planes, of columns) when one plan over all of them would want a work area larger than
// `work_cap` (cuFFT's strided plans can ask for as much as the whole spectrum).
struct PreparePlans {
  cuda::PrepareMode mode = cuda::PrepareMode::skip_zeros;
  std::map<int, std::unique_ptr<CufftPlan>> xy;  // 2D r2c of the data planes, by plane count
  int plane_chunk = 0;                           // data planes per xy call
  std::unique_ptr<CufftPlan> cols, cols_last;    // the z pass: a chunk, the last chunk
  std::unique_ptr<CufftPlan> full;               // plain_3d
  long long columns = 0, chunk = 0;
  std::size_t work = 0;
};

// The xy calls of one run of data planes: (first plane, plane count).
std::vector<std::pair<int, int>> xy_pieces(const Run& r, int chunk);
PreparePlans make_prepare_plans(const Sizes& s, cuda::PrepareMode mode, bool make,
                                std::size_t work_cap);
int column_chunks(const PreparePlans& pp);
// A work area up to the volume's size costs nothing: the volume is freed before the FFT.
std::size_t forward_work_cap(const Sizes& s);

// Views per batch chunk: about 512 MiB of slices and FFT images, 8 to 1024 views.
int default_batch_views(const Sizes& s);
cuda::DeviceMemoryPlan memory_for(const Sizes& s, int batch, std::size_t prepare_work,
                                  std::size_t view_work, int chunks, bool half);

// Room left for what cuFFT plans and the runtime allocate on their own (twiddles, graphs).
constexpr std::size_t kDeviceMargin = std::size_t{64} << 20;
// The shared cuFFT work area is never empty, so no plan is handed a null area.
constexpr std::size_t kMinWork = 256;

std::string dims_text(const Dims3& d);

}  // namespace fvr::detail
