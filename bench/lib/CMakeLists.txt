# fvr_benchlib: what the benchmarks share (relative L2, statistics, timers, JSON and text, staged
# output) and the CPU benchmark behind `fvr bench`. Public fvr headers only, no CUDA and no file
# formats, so that fvr_bench_cuda links it on a GPU machine without the I/O libraries. Built
# where something links it: the fvr command, fvr_accuracy, fvr_bench_cuda.
add_library(fvr_benchlib STATIC EXCLUDE_FROM_ALL bench_util.cpp cpu_bench.cpp)
target_include_directories(fvr_benchlib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fvr_benchlib PUBLIC fvr_render fvr_phantom fvr_common)
target_compile_options(fvr_benchlib PRIVATE -Wall -Wextra)
target_compile_definitions(fvr_benchlib PRIVATE FVR_BENCH_VERSION="${PROJECT_VERSION}")
if(FVR_HAVE_JSON)
  # `fvr bench --json`; without nlohmann_json, CpuBench::json() is a one-line error.
  target_link_libraries(fvr_benchlib PRIVATE nlohmann_json::nlohmann_json)
  target_compile_definitions(fvr_benchlib PRIVATE FVR_BENCH_JSON=1)
endif()
