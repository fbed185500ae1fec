fvr_component(fvr_phantom)
target_sources(fvr_phantom PRIVATE phantom.cpp band_limit.cpp)
# The band-limited voxelisation uses double-precision FFTW (the renderer uses fftw3f), so its
# planner state is its own.
# (cmake/fvrFFTW.cmake finds them.)
target_link_libraries(fvr_phantom PUBLIC fvr_common PRIVATE fvr::fftw3_threads PkgConfig::FFTW3)
