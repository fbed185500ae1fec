target_sources(fvr_render PRIVATE fourier_cpu.cpp raycast_cpu.cpp)
target_link_libraries(fvr_render PRIVATE PkgConfig::FFTW3F ${FFTW3F_OMP_LIB} OpenMP::OpenMP_CXX)
