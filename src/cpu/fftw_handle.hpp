#pragma once
// RAII owners for FFTW single-precision plans and buffers. FFTW's planner is not thread-safe,
// so every plan is made under one lock.
#include <fftw3.h>

#include <cstddef>
#include <memory>
#include <mutex>

#include "fvr/error.hpp"

namespace fvr::detail {

struct FftwFree {
  void operator()(void* p) const { fftwf_free(p); }
};
template <class T>
using FftwBuffer = std::unique_ptr<T[], FftwFree>;

template <class T>
FftwBuffer<T> fftw_alloc(std::size_t count, const char* what) {
  T* p = static_cast<T*>(fftwf_malloc(count * sizeof(T)));
  if (!p) throw Error(std::string("cannot allocate ") + what);
  return FftwBuffer<T>(p);
}

struct FftwPlanFree {
  void operator()(fftwf_plan p) const {
    if (p) fftwf_destroy_plan(p);
  }
};
using FftwPlan = std::unique_ptr<std::remove_pointer_t<fftwf_plan>, FftwPlanFree>;

/// Lock held while planning (and destroying plans).
std::mutex& fftw_planner_mutex();
/// Initialises FFTW's threads once; returns the thread count that plans will use.
void fftw_set_threads(int n);

}  // namespace fvr::detail
