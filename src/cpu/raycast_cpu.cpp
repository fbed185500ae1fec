// The CPU ray sum: the independent spatial-domain reference for the Fourier renderer, and the
// `--method raycast` users get.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "common/raycast_math.hpp"
#include "core/backends.hpp"
#include "fvr/error.hpp"

namespace fvr::detail {

namespace {

class RaycastCpu final : public Renderer {
 public:
  RaycastCpu(const Volume& v, const RenderOptions& opt)
      : volume_(v), threads_(resolve_threads(opt.threads)) {
    detector_ = resolve_detector(opt.detector, v);  // `opt` has passed validate()
    centre_ = opt.centre ? *opt.centre : default_centre_index(v.dims);
    step_ = opt.ray_step * std::min({v.spacing[0], v.spacing[1], v.spacing[2]});
    std::ostringstream os;
    os << "raycast/cpu step " << opt.ray_step << " (" << v.dims[0] << "x" << v.dims[1] << "x"
       << v.dims[2] << ", " << threads_ << " threads)";
    description_ = os.str();
  }

  const Detector& detector() const override { return detector_; }
  StageTimes times() const override { return times_; }
  MemoryPlan memory() const override {
    MemoryPlan m;
    m.volume_bytes = volume_.data.size() * sizeof(float);
    m.total_bytes = m.volume_bytes;
    return m;
  }
  std::string description() const override { return description_; }

  void render(const Mat3& r, std::span<float> out) override {
    check_output(1, out);
    validate_rotation(r);
    auto t0 = std::chrono::steady_clock::now();
    const math::RayGeometry g =
        math::make_ray_geometry(r, volume_.dims, volume_.spacing, centre_, detector_, step_);
    const float* data = volume_.data.data();
    const std::int64_t nx = volume_.dims[0], nxy = nx * volume_.dims[1];
    auto at = [=](int i, int j, int k) { return data[i + nx * j + nxy * k]; };
    const int w = detector_.width;
#pragma omp parallel for schedule(dynamic, 4) num_threads(threads_)
    for (int b = 0; b < detector_.height; ++b)
      for (int a = 0; a < w; ++a)
        out[static_cast<std::size_t>(b) * w + a] = math::ray_sum(at, g, a, b);
    times_.total_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    times_.slice_ms = times_.total_ms;
  }

 private:
  Volume volume_;  // a copy: the renderer must not depend on the caller's volume living on
  int threads_;
  Detector detector_{};
  Vec3 centre_{};
  double step_ = 0.5;
  StageTimes times_{};
  std::string description_;
};

}  // namespace

std::unique_ptr<Renderer> make_raycast_cpu(const Volume& v, const RenderOptions& opt) {
  return std::make_unique<RaycastCpu>(v, opt);
}

}  // namespace fvr::detail
