fvr_component(fvr_phantom)
target_sources(fvr_phantom PRIVATE phantom.cpp band_limit.cpp)
# The band-limited voxelisation uses double-precision FFTW (the renderer uses fftw3f), so its
# planner state is its own.
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
find_library(FFTW3_OMP_LIB fftw3_omp REQUIRED)
target_link_libraries(fvr_phantom PUBLIC fvr_common PRIVATE PkgConfig::FFTW3 ${FFTW3_OMP_LIB})
