cmake_minimum_required(VERSION 3.24)
project(fvr VERSION 0.1.0 DESCRIPTION "Fourier volume rendering" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(FVR_BUILD_TESTS "Build the tests" ON)
option(FVR_BUILD_BENCH "Build the benchmarks" ON)
set(FVR_BUILD_PYTHON "AUTO" CACHE STRING
    "Build the Python module: AUTO (if pybind11 and the Python headers are found), ON, OFF")
set_property(CACHE FVR_BUILD_PYTHON PROPERTY STRINGS AUTO ON OFF)
set(FVR_WITH_CUDA "AUTO" CACHE STRING "Build the CUDA backend: AUTO (if nvcc is found), ON, OFF")
set_property(CACHE FVR_WITH_CUDA PROPERTY STRINGS AUTO ON OFF)
set(FVR_WITH_VIEWER "AUTO" CACHE STRING
    "Build the viewer, fvr view: AUTO (if GLFW, EGL, OpenGL, Dear ImGui, giflib are found), ON, OFF")
set_property(CACHE FVR_WITH_VIEWER PROPERTY STRINGS AUTO ON OFF)
option(FVR_BUILD_FUZZERS "libFuzzer targets (clang)" OFF)

# ---- dependencies ----------------------------------------------------------------------------
# The rendering core (fvr_common, fvr_phantom, fvr_render) needs FFTW and OpenMP alone (and the
# CUDA toolkit for its CUDA backend). The file formats and the fvr command have optional
# dependencies, each FVR_WITH_<NAME>=AUTO (use it where found), ON (required) or OFF; what a
# missing one leaves out is said below, and its code paths give a one-line error.
find_package(OpenMP REQUIRED COMPONENTS CXX)
set(FVR_FFTW_THREADS "omp" CACHE STRING
    "FFTW's threaded library: omp (libfftw3f_omp) or pthreads (libfftw3f_threads, for TSan)")
set_property(CACHE FVR_FFTW_THREADS PROPERTY STRINGS omp pthreads)
include(cmake/fvrFFTW.cmake)   # PkgConfig::FFTW3F / FFTW3, fvr::fftw3f_threads / fftw3_threads

# fvr_optional_option(NAME doc): the cache entry FVR_WITH_<NAME>; fvr_optional_result(NAME found
# package what): FVR_HAVE_<NAME> 0 or 1, with a status line saying what is left out.
macro(fvr_optional_option name doc)
  set(FVR_WITH_${name} "AUTO" CACHE STRING "${doc}: AUTO (if found), ON, OFF")
  set_property(CACHE FVR_WITH_${name} PROPERTY STRINGS AUTO ON OFF)
endmacro()
function(fvr_optional_result name found package what)
  if(found)
    set(FVR_HAVE_${name} 1 PARENT_SCOPE)
    message(STATUS "fvr: ${name} 1 (${what})")
  elseif(FVR_WITH_${name} STREQUAL "ON")
    message(FATAL_ERROR "FVR_WITH_${name}=ON but ${package} was not found (${what})")
  else()
    set(FVR_HAVE_${name} 0 PARENT_SCOPE)
    if(FVR_WITH_${name} STREQUAL "OFF")
      message(STATUS "fvr: ${name} 0 (FVR_WITH_${name}=OFF; left out: ${what})")
    else()
      message(STATUS "fvr: ${name} 0 (${package} not found; left out: ${what})")
    endif()
  endif()
endfunction()
fvr_optional_option(ITK "ITK, the NRRD, MetaImage, NIfTI, DICOM, TIFF and VTK readers/writers")
fvr_optional_option(PUGIXML "pugixml, the VTK XML image data (.vti) reader")
fvr_optional_option(PNG "libpng, PNG output")
fvr_optional_option(CLI11 "CLI11, the fvr command")
fvr_optional_option(JSON "nlohmann_json, fvr bench --json")
set(FVR_ITK_COMPONENTS ITKCommon ITKIOImageBase ITKIONRRD ITKIOMeta ITKIONIFTI ITKIOGDCM
    ITKIOTIFF ITKIOVTK ITKIOPNG)
foreach(_pkg ITK pugixml PNG CLI11 nlohmann_json)
  set(${_pkg}_FOUND FALSE)
endforeach()
# zlib: fvr's own header checks and the .vti reader; the file-format library needs it.
find_package(ZLIB)
# find_package(PKG QUIET ...) unless FVR_WITH_<NAME> is OFF (a macro: its results stay here).
macro(fvr_optional_find name pkg)
  if(NOT FVR_WITH_${name} STREQUAL "OFF")
    find_package(${pkg} QUIET ${ARGN})
  endif()
endmacro()
fvr_optional_find(ITK ITK COMPONENTS ${FVR_ITK_COMPONENTS})
fvr_optional_find(PUGIXML pugixml)
fvr_optional_find(PNG PNG)
fvr_optional_find(CLI11 CLI11)
fvr_optional_find(JSON nlohmann_json)
set(FVR_HAVE_IO 0)
if(ZLIB_FOUND)
  set(FVR_HAVE_IO 1)
else()
  message(STATUS "fvr: file formats 0 (zlib not found; left out: fvr_io, the fvr command)")
endif()
fvr_optional_result(ITK "${ITK_FOUND}" "ITK (libinsighttoolkit5-dev)"
                    "NRRD, MetaImage, NIfTI, DICOM, TIFF, VTK legacy volumes and float32 images")
fvr_optional_result(PUGIXML "${pugixml_FOUND}" "pugixml (libpugixml-dev)" "VTK XML .vti volumes")
fvr_optional_result(PNG "${PNG_FOUND}" "libpng (libpng-dev)" "PNG output")
fvr_optional_result(CLI11 "${CLI11_FOUND}" "CLI11 (libcli11-dev)" "the fvr command")
fvr_optional_result(JSON "${nlohmann_json_FOUND}" "nlohmann_json (nlohmann-json3-dev)"
                    "fvr bench --json")
if(NOT FVR_HAVE_IO)
  set(FVR_HAVE_ITK 0)
  set(FVR_HAVE_PUGIXML 0)
  set(FVR_HAVE_PNG 0)
endif()
# Every file format, PNG included: what the tests of formats and of the command expect.
set(FVR_HAVE_ALL_FORMATS 0)
if(FVR_HAVE_ITK AND FVR_HAVE_PUGIXML AND FVR_HAVE_PNG)
  set(FVR_HAVE_ALL_FORMATS 1)
endif()
set(FVR_HAVE_CLI 0)
if(FVR_HAVE_IO AND FVR_HAVE_CLI11)
  set(FVR_HAVE_CLI 1)
endif()

set(FVR_HAVE_CUDA 0)
if(NOT FVR_WITH_CUDA STREQUAL "OFF")
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    set(FVR_HAVE_CUDA 1)
  elseif(FVR_WITH_CUDA STREQUAL "ON")
    message(FATAL_ERROR "FVR_WITH_CUDA=ON but no CUDA compiler was found")
  endif()
endif()
if(FVR_HAVE_CUDA AND EXISTS ${CMAKE_SOURCE_DIR}/src/cuda/CMakeLists.txt)
  enable_language(CUDA)
else()
  set(FVR_HAVE_CUDA 0)
endif()
message(STATUS "fvr: CUDA backend ${FVR_HAVE_CUDA}")

if(FVR_BUILD_FUZZERS)
  # All fvr code, not just the drivers, so that libFuzzer sees its coverage and ASan/UBSan its
  # bugs; UBSan findings abort instead of printing and going on. ITK's headers need a patch
  # to compile with clang. See scripts/fuzz.sh.
  add_compile_options($<$<COMPILE_LANGUAGE:C,CXX>:-fsanitize=address,undefined,fuzzer-no-link>
                      $<$<COMPILE_LANGUAGE:C,CXX>:-fno-sanitize-recover=all>
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()
# ThreadSanitizer (the tsan preset): every fvr object and program. libgomp's synchronisation is
# invisible to TSan (every OpenMP region would report races), so a TSan build takes clang's
# libomp with its Archer tool linked into every program (OpenMP's barriers, locks and tasks
# become TSan happenings; run with TSAN_OPTIONS=ignore_noninstrumented_modules=1, as the tsan
# test preset does), and FFTW's pthreads library instead of its OpenMP one (FVR_FFTW_THREADS).
set(FVR_SANITIZE "" CACHE STRING "thread: a ThreadSanitizer build (see the tsan preset)")
if(FVR_SANITIZE STREQUAL "thread")
  add_compile_options($<$<COMPILE_LANGUAGE:C,CXX>:-fsanitize=thread> -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=thread)
  if(NOT FVR_FFTW_THREADS STREQUAL "pthreads")
    message(WARNING "FVR_SANITIZE=thread with FVR_FFTW_THREADS=${FVR_FFTW_THREADS}: FFTW's "
                    "OpenMP threads will report false races; use pthreads")
  endif()
  set(_omp_dirs "")
  foreach(_lib ${OpenMP_CXX_LIB_NAMES})
    get_filename_component(_dir "${OpenMP_${_lib}_LIBRARY}" DIRECTORY)
    list(APPEND _omp_dirs ${_dir})
  endforeach()
  find_library(FVR_OMP_ARCHER_LIBRARY archer HINTS ${_omp_dirs})
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang" AND FVR_OMP_ARCHER_LIBRARY)
    add_link_options("LINKER:--no-as-needed" "${FVR_OMP_ARCHER_LIBRARY}" "LINKER:--as-needed")
    message(STATUS "fvr: ThreadSanitizer, OpenMP through ${FVR_OMP_ARCHER_LIBRARY}")
  else()
    message(WARNING "FVR_SANITIZE=thread without clang's libomp and Archer (libomp-dev): "
                    "OpenMP regions will report false races")
  endif()
elseif(FVR_SANITIZE)
  message(FATAL_ERROR "FVR_SANITIZE='${FVR_SANITIZE}': only 'thread' (ASan + UBSan: the asan "
                      "preset, FVR_BUILD_FUZZERS=ON)")
endif()
if(FVR_HAVE_ITK AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  include(fuzz/itk_clang.cmake)  # Debian's ITK headers need a patch to compile with clang
endif()

configure_file(src/common/config.hpp.in ${CMAKE_BINARY_DIR}/generated/fvr_config.hpp @ONLY)

# ---- the library: one component per pipeline stage, `fvr` links them all ------------------------
# fvr_common: volume, geometry, filters, shared math; fvr_io: formats; fvr_phantom: analytic
# phantoms; fvr_render: the renderer interface, the CPU backend and (optionally) CUDA.
# Installed and exported as fvr::common, fvr::io, fvr::phantom, fvr::render (see cmake/install.cmake).
function(fvr_component name)
  add_library(${name} STATIC)
  target_include_directories(${name} PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/include>
                             PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_BINARY_DIR}/generated)
  target_compile_options(${name} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
  string(REGEX REPLACE "^fvr_" "" _export ${name})
  set_target_properties(${name} PROPERTIES EXPORT_NAME ${_export})
endfunction()

add_subdirectory(src/common)   # shared math, geometry, filters, memory checks
if(FVR_HAVE_IO)
  add_subdirectory(src/io)     # volume input, image output, intensity mapping
endif()
add_subdirectory(src/phantom)  # analytic phantoms
add_subdirectory(src/core)     # renderer interface, factory, build info
add_subdirectory(src/cpu)      # CPU backend: FFTW Fourier renderer, ray sum
if(FVR_HAVE_CUDA)
  add_subdirectory(src/cuda)   # CUDA backend
endif()

set(FVR_HAVE_VIEWER 0)
if(NOT FVR_WITH_VIEWER STREQUAL "OFF")
  if(FVR_HAVE_PNG)
    add_subdirectory(src/viewer) # fvr view: GL display path, window, headless mode
  elseif(FVR_WITH_VIEWER STREQUAL "ON")
    message(FATAL_ERROR "FVR_WITH_VIEWER=ON but the viewer needs the file formats with PNG")
  else()
    message(STATUS "fvr: viewer 0 (needs the file formats with PNG)")
  endif()
endif()

# fvr::fvr, what a program links: the renderers, the phantoms and (where built) the formats.
add_library(fvr INTERFACE)
target_link_libraries(fvr INTERFACE fvr_render fvr_phantom fvr_common)
if(FVR_HAVE_IO)
  target_link_libraries(fvr INTERFACE fvr_io)
endif()
if(FVR_HAVE_CUDA)
  # fvr::cuda: fvr with its CUDA backend (the backend is compiled into fvr_render; this target
  # says it is there and brings the CUDA runtime and cuFFT).
  add_library(fvr_cuda INTERFACE)
  target_link_libraries(fvr_cuda INTERFACE fvr)
  set_target_properties(fvr_cuda PROPERTIES EXPORT_NAME cuda)
endif()
add_subdirectory(bench/lib)    # the benchmarks' shared helpers, the CPU benchmark (fvr bench)
if(FVR_HAVE_CLI)
  add_subdirectory(src/cli)    # the fvr command
else()
  message(STATUS "fvr: the fvr command left out (needs CLI11 and the file formats)")
endif()

if(FVR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FVR_BUILD_BENCH AND FVR_HAVE_IO)
  add_subdirectory(bench)
endif()
if(NOT FVR_BUILD_PYTHON STREQUAL "OFF")
  add_subdirectory(python)     # the Python package fvr (pybind11)
endif()
if(FVR_BUILD_FUZZERS)
  if(NOT FVR_HAVE_ALL_FORMATS OR NOT FVR_HAVE_CLI)
    message(FATAL_ERROR "FVR_BUILD_FUZZERS=ON needs every file format and CLI11")
  endif()
  add_subdirectory(fuzz)       # libFuzzer targets
endif()

include(cmake/install.cmake)   # cmake --install, find_package(fvr), cpack -G DEB
