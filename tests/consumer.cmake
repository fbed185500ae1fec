# The installed package as a downstream project uses it: `cmake --install` of this build into a
# prefix under the build folder, then tests/consumer (find_package(fvr), fvr::fvr) configured,
# built and run against it (one view of a Gaussian phantom against its exact projection), the
# installed fvr command (--version, a phantom render) and, where built, the installed Python
# package. Label: install. Left out of sanitizer builds, whose static libraries need the
# sanitizer's flags in the consumer too.
if(NOT FVR_BUILD_FUZZERS AND NOT FVR_SANITIZE)
  # The Python module (python/, configured after this folder): its interpreter and install
  # folder, where it is built.
  set(_py "$<TARGET_EXISTS:_fvr>")
  set(_consumer_python "-DPYTHON=$<${_py}:$<TARGET_PROPERTY:_fvr,FVR_PYTHON>>"
                       "-DPYTHON_DIR=$<${_py}:$<TARGET_PROPERTY:_fvr,FVR_PYTHON_INSTALL_DIR>>")
  add_test(NAME consumer
           COMMAND ${CMAKE_COMMAND} -DBUILD=${CMAKE_BINARY_DIR}
                   -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/consumer
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer_tmp
                   "-DGENERATOR=${CMAKE_GENERATOR}" -DCXX=${CMAKE_CXX_COMPILER}
                   -DCLI=${FVR_HAVE_CLI} -DITK=${FVR_HAVE_ITK} ${_consumer_python}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.cmake)
  set_tests_properties(consumer PROPERTIES LABELS install TIMEOUT 300)
endif()
