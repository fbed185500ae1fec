# The Python package `fvr`: the compiled module fvr._fvr (pybind11) beside the pure-Python
# files of python/fvr, assembled in ${CMAKE_BINARY_DIR}/python/fvr, so that
# PYTHONPATH=${CMAKE_BINARY_DIR}/python imports it; and its pytest suite as the CTest test
# `python`.
#
# The interpreter: Python3_EXECUTABLE when given, else the first python3 on PATH that imports
# NumPy (the tests need it; a python3 without it, such as a version manager's shim, is passed
# over), else the first python3. The module is built for that interpreter's headers.

if(NOT DEFINED Python3_EXECUTABLE)
  string(REPLACE ":" ";" _fvr_path "$ENV{PATH}")
  foreach(_dir IN LISTS _fvr_path)
    if(EXISTS "${_dir}/python3" AND NOT IS_DIRECTORY "${_dir}/python3")
      execute_process(COMMAND "${_dir}/python3" -c "import numpy"
                      RESULT_VARIABLE _fvr_rc OUTPUT_QUIET ERROR_QUIET)
      if(_fvr_rc EQUAL 0)
        set(Python3_EXECUTABLE "${_dir}/python3" CACHE FILEPATH "Python for the fvr module")
        break()
      endif()
    endif()
  endforeach()
endif()

find_package(Python3 3.8 COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
if(Python3_FOUND)
  find_package(pybind11 2.10 CONFIG QUIET)
endif()
find_path(FVR_DLPACK_INCLUDE_DIR dlpack/dlpack.h)
if(NOT Python3_FOUND OR NOT pybind11_FOUND OR NOT FVR_DLPACK_INCLUDE_DIR)
  set(_why "needs Python 3 headers (python3-dev), pybind11 (pybind11-dev) and dlpack.h (libdlpack-dev)")
  if(FVR_BUILD_PYTHON STREQUAL "ON")
    message(FATAL_ERROR "FVR_BUILD_PYTHON=ON: the Python module ${_why}")
  endif()
  message(STATUS "fvr: Python module not built (${_why})")
  return()
endif()
message(STATUS "fvr: Python module for ${Python3_EXECUTABLE} (${Python3_VERSION}), pybind11 ${pybind11_VERSION}")

set(FVR_PYTHON_DIR ${CMAKE_BINARY_DIR}/python/fvr)
# Every file of python/src (bind.hpp lists the parts; scripts/gpu.sh compiles the same files).
file(GLOB _fvr_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# NO_EXTRAS: no link-time optimisation, which costs minutes on a 2-core CI machine; the
# module's calls spend their time in the library, not in the bindings.
pybind11_add_module(_fvr MODULE NO_EXTRAS ${_fvr_sources})
target_include_directories(_fvr PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_BINARY_DIR}/generated)
target_include_directories(_fvr SYSTEM PRIVATE ${FVR_DLPACK_INCLUDE_DIR})
target_link_libraries(_fvr PRIVATE fvr)
if(NOT FVR_HAVE_IO)
  target_compile_definitions(_fvr PRIVATE FVR_PYTHON_IO=0)  # no file formats in this build
endif()
target_compile_options(_fvr PRIVATE -Wall -Wextra)
set_target_properties(_fvr PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${FVR_PYTHON_DIR})

# The pure-Python files, copied beside the module whenever they change.
set(_fvr_py_files __init__.py _fvr.pyi py.typed)
set(_fvr_py_outputs)
foreach(f IN LISTS _fvr_py_files)
  add_custom_command(OUTPUT ${FVR_PYTHON_DIR}/${f}
                     COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/fvr/${f}
                             ${FVR_PYTHON_DIR}/${f}
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fvr/${f} VERBATIM)
  list(APPEND _fvr_py_outputs ${FVR_PYTHON_DIR}/${f})
endforeach()
add_custom_target(fvr_python_files ALL DEPENDS ${_fvr_py_outputs})
add_dependencies(_fvr fvr_python_files)

# cmake --install: the package fvr into Python's dist-packages/site-packages folder, relative to
# the prefix (Debian: lib/python3.X/dist-packages, on the path for both /usr and /usr/local;
# elsewhere lib/python3.X/site-packages). FVR_PYTHON_INSTALL_DIR overrides it.
if(NOT FVR_PYTHON_INSTALL_DIR)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c
    "import sys, sysconfig; v = sysconfig.get_python_version(); d = 'dist-packages' if any(p.endswith('/dist-packages') for p in sys.path) else 'site-packages'; print('lib/python' + v + '/' + d)"
    OUTPUT_VARIABLE _fvr_pydir OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _fvr_rc)
  if(NOT _fvr_rc EQUAL 0 OR NOT _fvr_pydir)
    set(_fvr_pydir lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages)
  endif()
  set(FVR_PYTHON_INSTALL_DIR ${_fvr_pydir} CACHE STRING
      "Where cmake --install puts the Python package fvr (relative to the prefix)")
endif()
install(TARGETS _fvr LIBRARY DESTINATION ${FVR_PYTHON_INSTALL_DIR}/fvr COMPONENT python)
# For tests/consumer.cmake and the Debian package's Depends (cmake/install.cmake).
set_target_properties(_fvr PROPERTIES FVR_PYTHON ${Python3_EXECUTABLE}
                      FVR_PYTHON_INSTALL_DIR ${FVR_PYTHON_INSTALL_DIR}
                      FVR_PYTHON_VERSION ${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR})
install(FILES fvr/__init__.py fvr/_fvr.pyi fvr/py.typed
        DESTINATION ${FVR_PYTHON_INSTALL_DIR}/fvr COMPONENT python)

if(FVR_BUILD_TESTS AND FVR_HAVE_ALL_FORMATS AND FVR_HAVE_CLI)
  # The command-line tool is the tests' independent route to the same renders; the real volumes
  # live beside the repository (FVR_DATA_DIR in the environment overrides, as for the C++ tests).
  add_test(NAME python
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python PROPERTIES LABELS cpu TIMEOUT 600 ENVIRONMENT
    "PYTHONPATH=${CMAKE_BINARY_DIR}/python;FVR_CLI=$<TARGET_FILE:fvr_cli>;FVR_TEST_DATA_DIR=${CMAKE_SOURCE_DIR}/../shared/data;FVR_SOURCE_DIR=${CMAKE_SOURCE_DIR};MPLBACKEND=Agg;PYTHONDONTWRITEBYTECODE=1")
endif()
