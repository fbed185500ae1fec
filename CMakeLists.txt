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
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3F REQUIRED IMPORTED_TARGET fftw3f)
find_library(FFTW3F_OMP_LIB fftw3f_omp REQUIRED)
find_package(ITK REQUIRED COMPONENTS ITKCommon ITKIOImageBase ITKIONRRD ITKIOMeta ITKIONIFTI
             ITKIOGDCM ITKIOTIFF ITKIOVTK ITKIOPNG)
find_package(pugixml REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PNG REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)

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
  include(fuzz/itk_clang.cmake)
endif()

configure_file(src/common/config.hpp.in ${CMAKE_BINARY_DIR}/generated/fvr_config.hpp @ONLY)

# ---- the library: one component per pipeline stage, `fvr` links them all ------------------------
# fvr_common: volume, geometry, filters, shared math; fvr_io: formats; fvr_phantom: analytic
# phantoms; fvr_render: the renderer interface, the CPU backend and (optionally) CUDA.
function(fvr_component name)
  add_library(${name} STATIC)
  target_include_directories(${name} PUBLIC ${CMAKE_SOURCE_DIR}/include
                             PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_BINARY_DIR}/generated)
  target_compile_options(${name} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
endfunction()

add_subdirectory(src/common)   # shared math, geometry, filters, memory checks
add_subdirectory(src/io)       # volume input, image output, intensity mapping
add_subdirectory(src/phantom)  # analytic phantoms
add_subdirectory(src/core)     # renderer interface, factory, build info
add_subdirectory(src/cpu)      # CPU backend: FFTW Fourier renderer, ray sum
if(FVR_HAVE_CUDA)
  add_subdirectory(src/cuda)   # CUDA backend
endif()

set(FVR_HAVE_VIEWER 0)
if(NOT FVR_WITH_VIEWER STREQUAL "OFF")
  add_subdirectory(src/viewer) # fvr view: GL display path, window, headless mode
endif()

add_library(fvr INTERFACE)
target_link_libraries(fvr INTERFACE fvr_render fvr_io fvr_phantom fvr_common)
add_subdirectory(src/cli)      # the fvr command

if(FVR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FVR_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(NOT FVR_BUILD_PYTHON STREQUAL "OFF")
  add_subdirectory(python)     # the Python package fvr (pybind11)
endif()
if(FVR_BUILD_FUZZERS)
  add_subdirectory(fuzz)       # libFuzzer targets
endif()
