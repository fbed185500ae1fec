#pragma once
// FVR_HD marks functions that both the CPU backend and CUDA kernels call, so that the math is
// written once and the backends cannot drift apart.
#if defined(__CUDACC__)
#define FVR_HD __host__ __device__ __forceinline__
#else
#define FVR_HD inline
#endif

// Fully unroll a loop with a compile-time trip count (nvcc and g++ spell it differently).
#if defined(__CUDACC__)
#define FVR_UNROLL _Pragma("unroll")
#else
#define FVR_UNROLL _Pragma("GCC unroll 16")
#endif
