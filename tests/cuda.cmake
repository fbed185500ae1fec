# CUDA backend: CPU vs GPU agreement for every filter and option, analytic accuracy, batches,
# memory errors, the public device API (devices, the caller's streams). Built wherever nvcc is
# found; every test skips with a message without a GPU. Links no fvr_io, so the binary runs on
# a GPU machine without ITK. Labels cuda and gpu (scripts/gpu.sh runs ctest -L gpu).
find_package(CUDAToolkit REQUIRED)  # CUDA::cudart for cuda_streams.cu
fvr_test(test_cuda LIBS fvr_render fvr_phantom fvr_common CUDA::cudart
         SOURCES test_cuda.cpp cuda_streams.cu LABELS "cuda;gpu")
set_target_properties(test_cuda PROPERTIES CUDA_ARCHITECTURES "${FVR_CUDA_ARCH_LIST}"
                                           CUDA_RUNTIME_LIBRARY Shared)
