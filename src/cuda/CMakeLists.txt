# The CUDA backend, compiled into fvr_render. Builds wherever nvcc is found (CI included); the
# renderers report at run time whether a GPU is present.
find_package(CUDAToolkit REQUIRED)
set(FVR_CUDA_ARCHITECTURES "90" CACHE STRING "CUDA architectures of the backend (e.g. 90, 80;90)")

target_sources(fvr_render PRIVATE device.cu prepare.cu slice.cu fourier_cuda.cu raycast_cuda.cu)
set_target_properties(fvr_render PROPERTIES
  CUDA_ARCHITECTURES "${FVR_CUDA_ARCHITECTURES}"
  CUDA_RUNTIME_LIBRARY Shared)  # one runtime: the same libcudart that CUDA::cudart names
# CMake before 3.26 knows no C++20 flag for nvcc, and the CUDA sources inherit CXX_STANDARD 20;
# a cache entry is seen from every directory (newer CMake's own definition shadows it).
if(NOT DEFINED CMAKE_CUDA20_STANDARD_COMPILE_OPTION)
  set(CMAKE_CUDA20_STANDARD_COMPILE_OPTION "-std=c++20" CACHE INTERNAL "")
  set(CMAKE_CUDA20_EXTENSION_COMPILE_OPTION "-std=c++20" CACHE INTERNAL "")
endif()
target_compile_options(fvr_render PRIVATE
  $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -Xcompiler=-Wall,-Wno-unknown-pragmas>)
option(FVR_CUDA_PTXAS_VERBOSE "Print the register and spill report of every kernel" OFF)
if(FVR_CUDA_PTXAS_VERBOSE)
  target_compile_options(fvr_render PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-Xptxas=-v>)
endif()
target_link_libraries(fvr_render PRIVATE CUDA::cudart CUDA::cufft)

if(FVR_BUILD_BENCH)
  include(${CMAKE_SOURCE_DIR}/bench/cuda.cmake)  # fvr_bench_cuda
endif()
