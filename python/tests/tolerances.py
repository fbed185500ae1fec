"""Every tolerance of the Python tests, in one place, with the reason for its value.

Where a bound is the C++ suite's, the value and its reason are those of tests/tolerances.hpp
(named the same); the Python module runs the same C++ code, so the same bound applies.
"""

# tests/tolerances.hpp kTrilinearPad2: compensated trilinear at pad 2 on every oblique view; a
# float64 pipeline gave 9e-4 .. 7e-3 on such phantoms (README: 8.1e-3 worst).
TRILINEAR_PAD2 = 1e-2

# tests/tolerances.hpp kKaiserBesselPad2: Kaiser-Bessel of width >= 6 at pad 2 (ghost ratio
# ~6e-6 for width 6, plus float32 rounding of the FFTs).
KAISER_BESSEL_PAD2 = 1e-4

# tests/tolerances.hpp kGeometryKaiserBessel: Kaiser-Bessel 8 at pad 2 contributes ~1e-6, so
# anything above 1e-4 is a geometric error (a half-pixel shift of a 2.5-voxel Gaussian gives
# ~1e-1). Used where the test is about the binding's geometry (axis order, spacing, centre).
GEOMETRY_KAISER_BESSEL = 1e-4

# tests/tolerances.hpp kRaycastAnalytic: the ray sum samples the trilinear interpolant of a
# Gaussian of sigma >= 2.5 voxels: ~2% at the peak, about half that in L2.
RAYCAST_ANALYTIC = 2e-2

# The point-sampled Shepp-Logan head (64^3, kb:6) against its exact line integrals, azimuth 40,
# elevation 25: the hard edges' samples alias, measured 9.8e-2 (0.09 for the ray sum of the same
# voxels); the same image mirrored in u or v, transposed, or the view at azimuth -40 is 0.36 to
# 0.47 from it, so the bound still tells the picture from a wrong one.
SHEPP_LOGAN_HARD_EDGES = 0.15

# tests/tolerances.hpp kBatchVsSingle: a batch runs the same arithmetic with a one-thread FFT
# plan; FFTW may choose other codelets, so only rounding differs.
BATCH_VS_SINGLE = 1e-6

# The command line and the module call the same library on the same voxels and views, and the
# CLI's float32 files hold the floats bit for bit. What may differ is only FFTW's plan choice
# between two processes (FFTW_ESTIMATE is deterministic, but thread counts may differ), i.e.
# float32 rounding of the same transforms: the bound of kBatchVsSingle.
CLI_PARITY = 1e-6

# tests/cuda_tolerances.hpp kCudaVsCpu: CPU and GPU run the same fp32 slice math; cuFFT and
# FFTW factor the transforms differently (~1e-7 log2 n each) and nvcc contracts a * b + c into
# fused multiply-adds. The Python path adds nothing to the arithmetic. kCudaRaycastVsCpu (the
# ray sum, 1e-5) has the same value for the same reason.
GPU_VS_CPU = 1e-5
