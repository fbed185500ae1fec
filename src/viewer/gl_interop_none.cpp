// Built without CUDA: no interop; the viewer uploads host images instead.
#include "fvr/error.hpp"
#include "viewer/gl_interop.hpp"

namespace fvr::viewer {

struct InteropBuffer::Impl {};

bool InteropBuffer::compiled() { return false; }
InteropBuffer::InteropBuffer(GLuint, std::size_t) {
  throw DeviceError("CUDA-OpenGL interop: fvr was built without CUDA");
}
InteropBuffer::~InteropBuffer() = default;
void InteropBuffer::render(Renderer&, const Mat3&) {}

}  // namespace fvr::viewer
