# cmake --install: headers, the static libraries with their exported targets (fvr::fvr,
# fvr::cuda where built, and the components fvr::common, fvr::io, fvr::phantom, fvr::render),
# the package config for find_package(fvr), the fvr command and the Python package (installed by
# python/CMakeLists.txt); and cpack -G DEB, a Debian package of the same install.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(FVR_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/fvr CACHE STRING
    "Where cmake --install puts fvrConfig.cmake (relative to the prefix)")

set(_fvr_libs fvr_common fvr_phantom fvr_render fvr)
if(FVR_HAVE_IO)
  list(APPEND _fvr_libs fvr_io)
endif()
if(FVR_HAVE_CUDA)
  list(APPEND _fvr_libs fvr_cuda)
endif()
foreach(_t fvr_common fvr_phantom fvr_render fvr_io)
  if(TARGET ${_t})
    target_include_directories(${_t} INTERFACE $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  endif()
endforeach()
install(TARGETS ${_fvr_libs} EXPORT fvrTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev)
if(TARGET fvr_cli)
  set_target_properties(fvr_cli PROPERTIES EXPORT_NAME cli)  # fvr::cli, the fvr command
  install(TARGETS fvr_cli EXPORT fvrTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
          COMPONENT cli)
endif()
install(DIRECTORY include/fvr DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev
        FILES_MATCHING PATTERN "*.hpp")
# What this build contains (FVR_HAVE_CUDA, FVR_HAVE_ITK, ...): <fvr/fvr_config.hpp>.
install(FILES ${CMAKE_BINARY_DIR}/generated/fvr_config.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/fvr COMPONENT dev)
install(EXPORT fvrTargets NAMESPACE fvr:: DESTINATION ${FVR_INSTALL_CMAKEDIR} COMPONENT dev)
configure_package_config_file(cmake/fvrConfig.cmake.in
                              ${CMAKE_BINARY_DIR}/generated/fvrConfig.cmake
                              INSTALL_DESTINATION ${FVR_INSTALL_CMAKEDIR})
write_basic_package_version_file(${CMAKE_BINARY_DIR}/generated/fvrConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/generated/fvrConfig.cmake
              ${CMAKE_BINARY_DIR}/generated/fvrConfigVersion.cmake cmake/fvrFFTW.cmake
        DESTINATION ${FVR_INSTALL_CMAKEDIR} COMPONENT dev)

# scripts/gpu.sh: the GPU test binaries and the CUDA benchmark, installed (component gpu, not
# part of a plain install) so that a prefix made here runs on a GPU machine without fvr's
# dependencies; OPTIONAL: only those built are installed.
option(FVR_INSTALL_GPU_TESTS "Install the GPU tests and the CUDA benchmark (component gpu)" OFF)
if(FVR_INSTALL_GPU_TESTS)
  foreach(_t test_cuda test_viewer_interop fvr_bench_cuda)
    if(TARGET ${_t})
      # As built (PROGRAMS: no RPATH rewriting; the run sets LD_LIBRARY_PATH).
      install(PROGRAMS $<TARGET_FILE:${_t}> DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/fvr
              COMPONENT gpu EXCLUDE_FROM_ALL OPTIONAL)
    endif()
  endforeach()
endif()

# ---- cpack -G DEB (from the build folder): fvr_<version>_<arch>.deb -------------------------
set(CPACK_PACKAGE_NAME fvr)
set(CPACK_PACKAGE_VENDOR "fvr")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "Fourier volume rendering of parallel X-ray projections of 3D volumes")
set(CPACK_PACKAGE_DESCRIPTION
    "The fvr command, the C++ library (headers, static libraries, CMake package: find_package(fvr)) and the Python package fvr.")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "fvr developers")
set(CPACK_DEBIAN_PACKAGE_SECTION science)
find_program(FVR_DPKG_SHLIBDEPS dpkg-shlibdeps)
if(FVR_DPKG_SHLIBDEPS)
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)  # Depends: from the libraries fvr and _fvr load
endif()
if(TARGET _fvr)
  # The module is built for one Python version (its file name says which).
  get_target_property(_fvr_pyver _fvr FVR_PYTHON_VERSION)
  set(CPACK_DEBIAN_PACKAGE_DEPENDS
      "python3 (>= ${_fvr_pyver}), python3 (<< ${_fvr_pyver}.99), python3-numpy")
endif()
# Building against the library needs the development packages of what it links.
set(CPACK_DEBIAN_PACKAGE_SUGGESTS
    "cmake, pkg-config, libfftw3-dev, libinsighttoolkit5-dev, libpugixml-dev, libpng-dev, zlib1g-dev")
include(CPack)
