// Renderers made, used and destroyed from several threads at once: what a Python program does
// when one thread drops a fvr.Renderer while another builds one. FFTW's planner is not
// thread-safe: making a plan, destroying one and fftwf_plan_with_nthreads must never run
// concurrently (only the execute functions may), so fvr takes one lock around each of them
// (src/cpu/fftw_handle.hpp). scripts/tsan.sh runs this test under ThreadSanitizer.
//
// FFTW is not built with ThreadSanitizer, so TSan cannot see the planner's own memory. This
// file therefore defines the planner entry points fvr calls: the executable's definitions take
// the place of libfftw3f's for every caller linked into it, and each forwards to the real one
// (dlsym RTLD_NEXT) after writing one shared word, as the real call writes the planner's global
// state. Two planner calls that no lock orders are then a data race that TSan reports (and
// fails the test with its exit code); in any build, a count of planner calls in flight at the
// same moment catches two that overlap in time.
#include <dlfcn.h>
#include <fftw3.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <latch>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "fvr/error.hpp"
#include "fvr/geometry.hpp"
#include "fvr/renderer.hpp"
#include "test_util.hpp"

#if defined(__SANITIZE_THREAD__)
#define FVR_TEST_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define FVR_TEST_TSAN 1
#endif
#endif

namespace {

std::atomic<long> g_planner_calls{0};  // every wrapped call, to prove the wrappers are in use
std::atomic<int> g_in_flight{0};       // outermost planner calls running right now
std::atomic<int> g_overlaps{0};        // times a call began while another was running
thread_local int t_depth = 0;          // FFTW may call its own API from inside a call
#ifdef FVR_TEST_TSAN
long g_planner_word = 0;  // plain memory on purpose: TSan reports unordered writes to it
#endif

// Marks one planner call for as long as it lives.
struct PlannerCall {
  PlannerCall() {
    g_planner_calls.fetch_add(1, std::memory_order_relaxed);
    if (t_depth++ > 0) return;
#ifdef FVR_TEST_TSAN
    ++g_planner_word;
#endif
    if (g_in_flight.fetch_add(1) != 0) g_overlaps.fetch_add(1);
  }
  ~PlannerCall() {
    if (--t_depth == 0) g_in_flight.fetch_sub(1);
  }
  PlannerCall(const PlannerCall&) = delete;
  PlannerCall& operator=(const PlannerCall&) = delete;
};

template <class F>
F real(const char* name) {
  void* f = dlsym(RTLD_NEXT, name);
  if (!f) {
    std::fprintf(stderr, "test_threads: FFTW's %s not found\n", name);
    std::abort();
  }
  return reinterpret_cast<F>(f);
}

}  // namespace

// The planner calls of src/cpu/fourier_cpu.cpp, with FFTW's own prototypes (fftw3.h).
extern "C" {

fftwf_plan fftwf_plan_guru_dft_r2c(int rank, const fftwf_iodim* dims, int howmany_rank,
                                   const fftwf_iodim* howmany_dims, float* in, fftwf_complex* out,
                                   unsigned flags) {
  static const auto f = real<decltype(&fftwf_plan_guru_dft_r2c)>("fftwf_plan_guru_dft_r2c");
  PlannerCall call;
  return f(rank, dims, howmany_rank, howmany_dims, in, out, flags);
}

fftwf_plan fftwf_plan_guru_dft(int rank, const fftwf_iodim* dims, int howmany_rank,
                               const fftwf_iodim* howmany_dims, fftwf_complex* in,
                               fftwf_complex* out, int sign, unsigned flags) {
  static const auto f = real<decltype(&fftwf_plan_guru_dft)>("fftwf_plan_guru_dft");
  PlannerCall call;
  return f(rank, dims, howmany_rank, howmany_dims, in, out, sign, flags);
}

fftwf_plan fftwf_plan_dft_c2r_2d(int n0, int n1, fftwf_complex* in, float* out, unsigned flags) {
  static const auto f = real<decltype(&fftwf_plan_dft_c2r_2d)>("fftwf_plan_dft_c2r_2d");
  PlannerCall call;
  return f(n0, n1, in, out, flags);
}

void fftwf_destroy_plan(fftwf_plan p) {
  static const auto f = real<decltype(&fftwf_destroy_plan)>("fftwf_destroy_plan");
  PlannerCall call;
  f(p);
}

void fftwf_plan_with_nthreads(int nthreads) {
  static const auto f = real<decltype(&fftwf_plan_with_nthreads)>("fftwf_plan_with_nthreads");
  PlannerCall call;
  f(nthreads);
}

}  // extern "C"

namespace fvr {
namespace {

// Renderer configurations the threads cycle through: different padded sizes and detector
// sizes give different FFTW plans (new planning work, not only wisdom lookups).
std::vector<RenderOptions> configurations() {
  std::vector<RenderOptions> out;
  for (int i = 0; i < 4; ++i) {
    RenderOptions o;
    o.threads = 1;  // fvr's own loops stay on the calling thread (libgomp is not TSan-aware)
    o.filter = parse_filter(i % 2 ? "trilinear" : "kb:4");
    o.pad = i < 2 ? 2.0 : 1.5;
    o.detector.width = 20 + 4 * i;
    o.detector.height = 18 + 2 * i;
    out.push_back(o);
  }
  return out;
}

TEST(Threads, RenderersMadeUsedAndDestroyedAtOnce) {
  const Volume vol = test::random_volume({18, 16, 14}, {1.0, 1.2, 0.9}, 11);
  const Mat3 view = rotation_from_azimuth_elevation(30, 20);
  const std::vector<RenderOptions> configs = configurations();
  std::vector<std::vector<float>> expected;
  for (const RenderOptions& o : configs)
    expected.push_back(make_renderer(vol, o)->render(view).pixels);
  const long calls_before = g_planner_calls.load();
  ASSERT_GT(calls_before, 0) << "the FFTW wrappers of this test were not called: the test "
                                "cannot see the planner calls it is meant to check";

  constexpr int kThreads = 4, kRounds = 8;
  std::latch start(kThreads);
  std::atomic<int> wrong{0};
  std::vector<std::string> errors(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      try {
        start.arrive_and_wait();
        // Each round makes a renderer while the previous one is still alive and destroys the
        // previous one after, so that creation and destruction interleave across threads.
        std::unique_ptr<Renderer> previous;
        for (int round = 0; round < kRounds; ++round) {
          const std::size_t c = static_cast<std::size_t>(t + round) % configs.size();
          auto r = make_renderer(vol, configs[c]);
          if (test::rel_l2(r->render(view).pixels, expected[c]) > 1e-5) wrong.fetch_add(1);
          previous = std::move(r);
          if (round % 3 == 2) previous.reset();
        }
      } catch (const std::exception& e) {
        errors[static_cast<std::size_t>(t)] = e.what();
      }
    });
  }
  for (std::thread& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(errors[static_cast<std::size_t>(t)], "") << t;
  EXPECT_EQ(wrong.load(), 0) << "renders made concurrently differ from those made alone";
  EXPECT_EQ(g_overlaps.load(), 0) << "two FFTW planner calls ran at the same time";
  EXPECT_GT(g_planner_calls.load() - calls_before, kThreads * kRounds * 2);
}

}  // namespace
}  // namespace fvr
