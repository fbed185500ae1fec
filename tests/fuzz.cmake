# Fuzzing in the normal suite: every input under tests/fuzz/<target>/ (each crash a fuzz target
# ever found, and the hostile files that apply) replayed through the target's entry function
# with the normal compiler; and a seeded mutation test of the fvr command (no clang needed).
include(${CMAKE_SOURCE_DIR}/fuzz/entries.cmake)
set(_fuzz_sources "")
foreach(t ${FVR_FUZZ_TARGETS})
  list(APPEND _fuzz_sources ${FVR_FUZZ_SOURCES_${t}})
endforeach()
list(REMOVE_DUPLICATES _fuzz_sources)
fvr_test(test_fuzz_regressions LIBS fvr CLI11::CLI11 SOURCES test_fuzz_regressions.cpp
         ${_fuzz_sources} LABELS fuzz)
target_include_directories(test_fuzz_regressions PRIVATE ${CMAKE_SOURCE_DIR}/fuzz)
target_compile_definitions(test_fuzz_regressions PRIVATE ${FVR_FUZZ_DEFINITIONS}
                           FVR_FUZZ_REGRESSION_DIR="${CMAKE_CURRENT_SOURCE_DIR}/fuzz")

find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME mutate_cli
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/mutate_cli.py
                   $<TARGET_FILE:fvr_cli> ${CMAKE_CURRENT_BINARY_DIR}/mutate_tmp
                   --data ${FVR_TEST_DATA_DIR} --jobs 2)
  set_tests_properties(mutate_cli PROPERTIES LABELS fuzz TIMEOUT 300)
endif()
