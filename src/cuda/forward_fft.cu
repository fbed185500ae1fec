// The forward 3D FFT's cuFFT plans (host code): the 2D r2c passes over the planes that hold
// data and the z pass over every column, each in chunks where one plan's work area would be too
// large (skip_zeros, the default), or one 3D plan (plain_3d); and the view's inverse-FFT shape.
#include <algorithm>
#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "cuda/cuda_check.cuh"
#include "cuda/fourier_internal.cuh"

namespace fvr::detail {

namespace {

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

}  // namespace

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

const char* mode_name(cuda::PrepareMode m) {
  switch (m) {
    case cuda::PrepareMode::skip_zeros:
      return "skip_zeros";
    case cuda::PrepareMode::plain_3d:
      return "plain_3d";
  }
  return "?";
}

std::vector<std::pair<int, int>> xy_pieces(const Run& r, int chunk) {
  std::vector<std::pair<int, int>> out;
  for (int z = r.begin; z < r.begin + r.count; z += chunk)
    out.emplace_back(z, std::min(chunk, r.begin + r.count - z));
  return out;
}

PreparePlans make_prepare_plans(const Sizes& s, cuda::PrepareMode mode, bool make,
                                std::size_t work_cap) {
  PreparePlans pp;
  pp.mode = mode;
  if (pp.mode == cuda::PrepareMode::plain_3d) {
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

std::size_t forward_work_cap(const Sizes& s) {
  return std::max<std::size_t>(static_cast<std::size_t>(s.nx) * s.ny * s.nz * sizeof(float),
                               std::size_t{64} << 20);
}

}  // namespace fvr::detail
