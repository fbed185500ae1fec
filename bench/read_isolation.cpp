// What reading in a child process costs: `fvr_read_isolation FILE [REPEATS]` reads FILE with
// fvr::read_volume in-process (ReadOptions::isolate = false) and isolated (the default), and
// prints min and median wall time of each. Public API only.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "fvr/error.hpp"
#include "fvr/io.hpp"

namespace {

double read_ms(const std::string& path, bool isolate) {
  fvr::ReadOptions o;
  o.isolate = isolate;
  const auto t0 = std::chrono::steady_clock::now();
  fvr::Volume v = fvr::read_volume(path, nullptr, o);
  const auto t1 = std::chrono::steady_clock::now();
  if (v.data.empty()) std::exit(1);
  return std::chrono::duration<double, std::milli>(t1 - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s FILE [REPEATS]\n", argv[0]);
    return 2;
  }
  const std::string path = argv[1];
  const int repeats = argc > 2 ? std::max(1, std::atoi(argv[2])) : 5;
  try {
    fvr::VolumeFileInfo info;
    const fvr::Volume v = fvr::read_volume(path, &info);
    std::printf("%s: %s %s, %lld x %lld x %lld (%.1f MiB as float32)\n", path.c_str(),
                info.format.c_str(), info.component_type.c_str(), static_cast<long long>(v.dims[0]),
                static_cast<long long>(v.dims[1]), static_cast<long long>(v.dims[2]),
                v.data.size() * 4.0 / (1 << 20));
    for (bool isolate : {false, true}) {
      std::vector<double> t;
      for (int i = 0; i < repeats; ++i) t.push_back(read_ms(path, isolate));
      std::sort(t.begin(), t.end());
      std::printf("  %-12s min %8.2f ms   median %8.2f ms\n", isolate ? "isolated" : "in-process",
                  t.front(), t[t.size() / 2]);
    }
  } catch (const fvr::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
