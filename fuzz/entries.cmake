# The fuzz targets and their entry functions, shared by fuzz/CMakeLists.txt (libFuzzer
# drivers, clang) and tests/fuzz.cmake (the regression test, normal compiler). Sets
#   FVR_FUZZ_TARGETS           the targets that can be built now
#   FVR_FUZZ_SOURCES_<target>  the sources of its entry function (fuzz_common.cpp included)
#   FVR_FUZZ_DEFINITIONS       FVR_FUZZ_HAVE_<NAME>=1 for each target built (fuzz_read: READ)
set(_fz ${CMAKE_SOURCE_DIR}/fuzz)
set(FVR_FUZZ_TARGETS fuzz_vti fuzz_raw fuzz_rotations fuzz_options)

# fuzz_header_check and fuzz_read need the header pre-checks (src/io/header_check.cpp) and the
# guarded read_volume(path, info, ReadOptions): until those exist and are built into fvr_io,
# the two targets are left out. CMake re-runs when the files that decide it change.
file(GLOB _io_sources CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/io/*.cpp)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${CMAKE_SOURCE_DIR}/src/io/CMakeLists.txt ${_io_sources})
file(READ ${CMAKE_SOURCE_DIR}/src/io/CMakeLists.txt _io_cmake)
set(_check_text "")
if(EXISTS ${CMAKE_SOURCE_DIR}/src/io/header_check.cpp)
  file(READ ${CMAKE_SOURCE_DIR}/src/io/header_check.cpp _check_text)
endif()
if(_io_cmake MATCHES "header_check\\.cpp" AND _check_text MATCHES "HeaderFacts check_header\\(")
  list(APPEND FVR_FUZZ_TARGETS fuzz_header_check)
else()
  message(STATUS "fvr: fuzz_header_check left out (src/io/header_check.cpp not built yet)")
endif()
set(_have_read FALSE)
foreach(f ${_io_sources})
  file(READ ${f} _text)
  if(_text MATCHES "Volume read_volume\\([^)]*ReadOptions")
    set(_have_read TRUE)
  endif()
endforeach()
if(_have_read)
  list(APPEND FVR_FUZZ_TARGETS fuzz_read)
else()
  message(STATUS "fvr: fuzz_read left out (read_volume with ReadOptions not defined yet)")
endif()

set(FVR_FUZZ_DEFINITIONS "")
foreach(t ${FVR_FUZZ_TARGETS})
  string(REGEX REPLACE "^fuzz_" "" _short ${t})
  set(FVR_FUZZ_SOURCES_${t} ${_fz}/entry_${_short}.cpp ${_fz}/fuzz_common.cpp)
  string(TOUPPER ${_short} _upper)
  list(APPEND FVR_FUZZ_DEFINITIONS FVR_FUZZ_HAVE_${_upper}=1)
endforeach()
# The CLI's list parsers are not in a library: their one file is compiled in.
list(APPEND FVR_FUZZ_SOURCES_fuzz_options ${CMAKE_SOURCE_DIR}/src/cli/cli_common.cpp)
