# Debian's ITK 5.2 headers accept only the compiler family ITK was built with (GCC): with clang,
# itk_compiler_detection.h stops at "#error Unsupported compiler". For clang builds only (the
# asan and tsan presets), a copy patched in the build folder takes ITK's GCC branch for clang
# too, with GCC 12's feature macros (clang 14 has them all; the ABI is libstdc++'s either way).
# Nothing in the repository or the system is changed; the header defines only ITK_* macros.
set(_itk_dir "")
foreach(d ${ITK_INCLUDE_DIRS})
  if(NOT _itk_dir AND EXISTS ${d}/itk_compiler_detection.h
     AND EXISTS ${d}/compilers/ITK_COMPILER_INFO_GNU_CXX.h)
    set(_itk_dir ${d})
  endif()
endforeach()
# Written only when the text changes: every C++ object pre-includes the copy, so a new time
# stamp at each configure would rebuild the whole build (scripts/asan-test.sh configures
# build-fuzz again after scripts/fuzz.sh built it).
function(_fvr_write_if_different path text)
  file(WRITE ${path}.new "${text}")
  file(COPY_FILE ${path}.new ${path} ONLY_IF_DIFFERENT)
  file(REMOVE ${path}.new)
endfunction()
if(_itk_dir AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  set(_shim ${CMAKE_BINARY_DIR}/itk_clang)
  file(READ ${_itk_dir}/itk_compiler_detection.h _text)
  string(REPLACE "#  if ITK_COMPILER_IS_GNU\n" "#  if ITK_COMPILER_IS_GNU || ITK_COMPILER_IS_Clang\n"
         _text "${_text}")
  _fvr_write_if_different(${_shim}/itk_compiler_detection.h "${_text}")
  file(READ ${_itk_dir}/compilers/ITK_COMPILER_INFO_GNU_CXX.h _text)
  string(REPLACE "(__GNUC__ * 10000 + __GNUC_MINOR__ * 100 + __GNUC_PATCHLEVEL__)" "120200"
         _text "${_text}")
  string(REPLACE "(__GNUC__ * 100 + __GNUC_MINOR__)" "1202" _text "${_text}")
  _fvr_write_if_different(${_shim}/compilers/ITK_COMPILER_INFO_GNU_CXX.h "${_text}")
  # Pre-included: its include guard then hides the system copy (which ITK includes by a quoted
  # name from its own folder, so an include path cannot override it).
  add_compile_options("$<$<COMPILE_LANGUAGE:CXX>:SHELL:-include ${_shim}/itk_compiler_detection.h>")
  message(STATUS "fvr: ITK headers patched for clang in ${_shim}")
endif()
