# FFTW for fvr, shared by the build and by the installed package (fvrConfig.cmake): single
# precision for the renderer, double for the band-limited phantoms, each with its threaded
# library. Defines PkgConfig::FFTW3F, PkgConfig::FFTW3 (pkg-config), fvr::fftw3f_threads and
# fvr::fftw3_threads. FVR_FFTW_THREADS picks FFTW's threaded library: omp (libfftw3f_omp, the
# default) or pthreads (libfftw3f_threads, for ThreadSanitizer builds: libgomp's
# synchronisation is invisible to TSan, FFTW's pthreads is not). Sets fvr_FFTW_FOUND.
if(NOT DEFINED FVR_FFTW_THREADS)
  set(FVR_FFTW_THREADS omp)
endif()
set(fvr_FFTW_FOUND FALSE)
find_package(PkgConfig QUIET)
if(PKG_CONFIG_FOUND)
  pkg_check_modules(FFTW3F QUIET IMPORTED_TARGET fftw3f)
  pkg_check_modules(FFTW3 QUIET IMPORTED_TARGET fftw3)
endif()
if(FFTW3F_FOUND AND FFTW3_FOUND)
  if(FVR_FFTW_THREADS STREQUAL "pthreads")
    set(_fvr_suffix threads)
  else()
    set(_fvr_suffix omp)
  endif()
  find_library(FVR_FFTW3F_${_fvr_suffix}_LIB fftw3f_${_fvr_suffix} HINTS ${FFTW3F_LIBRARY_DIRS})
  find_library(FVR_FFTW3_${_fvr_suffix}_LIB fftw3_${_fvr_suffix} HINTS ${FFTW3_LIBRARY_DIRS})
  if(FVR_FFTW3F_${_fvr_suffix}_LIB AND FVR_FFTW3_${_fvr_suffix}_LIB)
    set(fvr_FFTW_FOUND TRUE)
    foreach(_fvr_p fftw3f fftw3)
      string(TOUPPER ${_fvr_p} _fvr_up)
      if(NOT TARGET fvr::${_fvr_p}_threads)
        add_library(fvr::${_fvr_p}_threads UNKNOWN IMPORTED)
        set_target_properties(fvr::${_fvr_p}_threads PROPERTIES
          IMPORTED_LOCATION "${FVR_${_fvr_up}_${_fvr_suffix}_LIB}"
          INTERFACE_LINK_LIBRARIES PkgConfig::${_fvr_up})
      endif()
    endforeach()
  endif()
endif()
if(NOT fvr_FFTW_FOUND AND NOT fvr_FFTW_QUIET)
  message(FATAL_ERROR "fvr needs FFTW 3 (single and double precision, threaded: libfftw3-dev) "
                      "and pkg-config")
endif()
