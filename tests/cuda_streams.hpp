#pragma once
// Stream helpers for the tests of the public device API (render_device_async on the caller's
// stream), without the CUDA headers: tests/cuda_streams.cu.
#include <cstddef>

#include "fvr/renderer.hpp"

namespace fvr::test {

/// A non-blocking stream of the current device, destroyed with the object.
class TestStream {
 public:
  TestStream();
  ~TestStream();
  TestStream(const TestStream&) = delete;
  TestStream& operator=(const TestStream&) = delete;
  DeviceStream get() const { return s_; }
  /// Whether everything queued on the stream is done (cudaStreamQuery), without waiting.
  bool idle() const;

 private:
  DeviceStream s_ = 0;
};

/// Queues a kernel on `s` that spins for about `ms` milliseconds of GPU time.
void spin(DeviceStream s, double ms);
/// Queues a fill of `count` floats at `d` with NaN on `s`.
void fill_nan(DeviceStream s, float* d, std::size_t count);
/// Queues a copy of `count` floats from `src` to `dst` (device) on `s`.
void copy_device(DeviceStream s, const float* src, float* dst, std::size_t count);

}  // namespace fvr::test
