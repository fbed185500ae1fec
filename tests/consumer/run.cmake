# cmake -DBUILD=<fvr build> -DSOURCE=<tests/consumer> -DWORK=<scratch> -DGENERATOR=<gen>
#       -DCXX=<compiler> -DCLI=0|1 -DITK=0|1 [-DPYTHON=<python3> -DPYTHON_DIR=<rel. dir>]
#       -P run.cmake
# Installs the fvr build into WORK/prefix, builds tests/consumer against it and runs it; runs the
# installed fvr command and imports the installed Python package. Fails on any step.
function(step what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "consumer: ${what} failed (${rc}):\n${out}")
  endif()
  message(STATUS "consumer: ${what}: ok")
  set(step_output "${out}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE ${WORK})
set(prefix ${WORK}/prefix)
step("cmake --install" ${CMAKE_COMMAND} --install ${BUILD} --prefix ${prefix})
foreach(f include/fvr/fvr.hpp include/fvr/renderer.hpp include/fvr/system.hpp)
  if(NOT EXISTS ${prefix}/${f})
    message(FATAL_ERROR "consumer: the install has no ${f}")
  endif()
endforeach()
file(GLOB_RECURSE config ${prefix}/*/fvrConfig.cmake)
if(NOT config)
  message(FATAL_ERROR "consumer: the install has no fvrConfig.cmake")
endif()

step("configure" ${CMAKE_COMMAND} -S ${SOURCE} -B ${WORK}/build -G ${GENERATOR}
     -DCMAKE_CXX_COMPILER=${CXX} -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${prefix})
step("build" ${CMAKE_COMMAND} --build ${WORK}/build)
step("run" ${WORK}/build/fvr_consumer)
message(STATUS "${step_output}")

if(CLI)
  step("fvr --version" ${prefix}/bin/fvr --version)
  if(ITK)  # float32 output needs ITK
    step("fvr render" ${prefix}/bin/fvr render phantom:gaussians:32 --view 30,20
         -o ${WORK}/view.nrrd)
    if(NOT EXISTS ${WORK}/view.nrrd)
      message(FATAL_ERROR "consumer: the installed fvr wrote no image")
    endif()
  endif()
endif()
if(PYTHON)
  step("python import" ${CMAKE_COMMAND} -E env PYTHONPATH=${prefix}/${PYTHON_DIR}
       PYTHONDONTWRITEBYTECODE=1 ${PYTHON} ${SOURCE}/check.py ${prefix})
  message(STATUS "${step_output}")
endif()
