// fvr/cuda.hpp in a build without the CUDA backend: no devices, and every function that would
// need one says so (the same line as make_renderer() with Backend::cuda).
#include "fvr/cuda.hpp"
#include "fvr/error.hpp"

namespace fvr::cuda {

namespace {
[[noreturn]] void no_cuda() {
  throw DeviceError("this build of fvr has no CUDA backend (rebuild with the CUDA toolkit)");
}
}  // namespace

int device_count() { return 0; }
std::string unusable_reason(int) {
  return "this build of fvr has no CUDA backend (rebuild with the CUDA toolkit)";
}
DeviceInfo device_info(int) { no_cuda(); }
std::size_t available_memory(int) { no_cuda(); }
int pointer_device(const void*) { return -1; }
void synchronize(DeviceStream) { no_cuda(); }

DeviceBuffer::DeviceBuffer(std::size_t count, int device) : count_(count), device_(device) {
  no_cuda();
}
DeviceBuffer::~DeviceBuffer() = default;
void DeviceBuffer::copy_to_host(std::span<float>) const { no_cuda(); }
void DeviceBuffer::poison() { no_cuda(); }

DeviceMemoryPlan plan_fourier_memory(const Dims3&, const Vec3&, const RenderOptions&,
                                     const Tuning&) {
  no_cuda();
}
std::unique_ptr<FourierRenderer> make_fourier_renderer(const Volume&, const RenderOptions&,
                                                       const Tuning&) {
  no_cuda();
}

}  // namespace fvr::cuda
