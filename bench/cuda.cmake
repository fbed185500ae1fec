# The standalone CUDA benchmark (no ITK, so it runs on a GPU machine without the I/O libraries).
# It uses the public headers only; cuda_measure.cu holds its own floor measurements (copy rate,
# a bare C2R, host copies), which are not part of the library.
add_executable(fvr_bench_cuda ${CMAKE_SOURCE_DIR}/bench/bench_cuda.cpp
                              ${CMAKE_SOURCE_DIR}/bench/cuda_measure.cu)
target_include_directories(fvr_bench_cuda PRIVATE ${CMAKE_SOURCE_DIR}/bench)
target_link_libraries(fvr_bench_cuda PRIVATE fvr_benchlib fvr_render fvr_phantom fvr_common
                      CUDA::cudart CUDA::cufft)
target_compile_options(fvr_bench_cuda PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
set_target_properties(fvr_bench_cuda PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench
  CUDA_ARCHITECTURES "${FVR_CUDA_ARCH_LIST}"
  CUDA_RUNTIME_LIBRARY Shared)
