#pragma once
// The factories of each backend and method; make_renderer() picks among them at run time.
#include <memory>
#include <string>

#include "fvr/renderer.hpp"
#include "fvr_config.hpp"

namespace fvr::detail {

std::unique_ptr<Renderer> make_fourier_cpu(const Volume& v, const RenderOptions& opt);
std::unique_ptr<Renderer> make_raycast_cpu(const Volume& v, const RenderOptions& opt);
MemoryPlan plan_memory_cpu(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt);
std::string cpu_info();  // FFTW version and threads

#if FVR_HAVE_CUDA
std::unique_ptr<Renderer> make_fourier_cuda(const Volume& v, const RenderOptions& opt);
std::unique_ptr<Renderer> make_raycast_cuda(const Volume& v, const RenderOptions& opt);
MemoryPlan plan_memory_cuda(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt);
bool cuda_device_present();  // device 0 is a GPU the build can run on
// "" or why the CUDA backend cannot run on `device`, one line (fvr::cuda::unusable_reason).
const std::string& cuda_unusable_reason(int device = 0);
const char* cuda_architectures();  // what the build has code for
std::string cuda_info();           // each device's name, memory, driver and runtime versions
#endif

/// Number of CPU threads to use for opt.threads (0: all cores): public in fvr/renderer.hpp.
using fvr::resolve_threads;

}  // namespace fvr::detail
