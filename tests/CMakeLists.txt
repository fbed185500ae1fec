# The front ends (src/cli, src/viewer, python/src, bench) include the public headers only, never
# the library's internal ones: one line per offending #include. Needs no build, nor GoogleTest.
add_test(NAME public_headers
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_public_headers.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(public_headers PROPERTIES LABELS unit TIMEOUT 60)

find_package(GTest)
if(NOT GTest_FOUND)
  message(STATUS "fvr: C++ tests left out (GoogleTest not found: libgtest-dev)")
  return()
endif()
include(GoogleTest)

# Real volumes live beside the repository (../shared/data); tests that use them skip with a
# message when the folder is absent. FVR_DATA_DIR in the environment overrides the location.
set(FVR_TEST_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data")

# fvr_test(name LIBS libs... SOURCES files... [LABELS labels...])
function(fvr_test name)
  cmake_parse_arguments(T "" "" "LIBS;SOURCES;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_SOURCE_DIR}/tests
                             ${CMAKE_BINARY_DIR}/generated)
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE FVR_TEST_DATA_DIR="${FVR_TEST_DATA_DIR}"
                             FVR_BINARY_DIR="${CMAKE_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${T_LABELS}")
endfunction()

include(phantom.cmake)  # analytic phantoms
include(threads.cmake)  # renderers made and destroyed from several threads (TSan: scripts/tsan.sh)
# The benchmarks' shared helpers (bench/lib): the median, relative L2, JSON, staged output.
fvr_test(test_bench_util LIBS fvr_benchlib SOURCES test_bench_util.cpp LABELS unit)
# The other suites read and write files of every format; a build that leaves a format or the
# fvr command out (FVR_WITH_<NAME>) runs the phantom, thread and consumer tests only.
if(FVR_HAVE_ALL_FORMATS AND FVR_HAVE_CLI)
  include(core.cmake)   # geometry, filters, Fourier renderer accuracy, ray sum
  include(io.cmake)     # formats: reading real volumes, round trips, errors
  include(cli.cmake)    # the fvr command end to end
  include(viewer.cmake) # fvr view: arcball, mapping shader, display path vs fvr render
  include(fuzz.cmake)   # fuzz regressions, mutation test of the fvr command
else()
  message(STATUS "fvr: tests of the formats and of the fvr command left out (a format or CLI11 missing)")
endif()
include(consumer.cmake) # the installed package, found by a project of its own (tests/consumer)
if(FVR_HAVE_CUDA)
  include(cuda.cmake)    # CUDA backend against the CPU, analytic projections and itself
endif()
