target_sources(fvr_render PRIVATE fourier_cpu.cpp raycast_cpu.cpp)
target_link_libraries(fvr_render PRIVATE fvr::fftw3f_threads PkgConfig::FFTW3F OpenMP::OpenMP_CXX)
