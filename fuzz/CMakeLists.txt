# libFuzzer targets (FVR_BUILD_FUZZERS=ON, clang): every fvr object is already instrumented
# by the top-level flags; each target adds the libFuzzer driver. Run them with
# scripts/fuzz.sh; README.md lists them.
include(entries.cmake)

add_custom_target(fuzzers)
foreach(t ${FVR_FUZZ_TARGETS})
  add_executable(${t} ${t}.cpp ${FVR_FUZZ_SOURCES_${t}})
  target_include_directories(${t} PRIVATE ${CMAKE_SOURCE_DIR}/fuzz ${CMAKE_SOURCE_DIR}/src
                             ${CMAKE_BINARY_DIR}/generated)
  target_link_libraries(${t} PRIVATE fvr CLI11::CLI11 -fsanitize=fuzzer)
  set_target_properties(${t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  add_dependencies(fuzzers ${t})
endforeach()
