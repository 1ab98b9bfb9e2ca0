# CTest driver: install the mend build tree into a fresh prefix, then
# configure, build and run tests/install_consumer against that prefix.
#   cmake -DMEND_BUILD_DIR=<build> -DMEND_CONSUMER_SOURCE=<this dir>
#         -DMEND_WORK_DIR=<scratch> [-DMEND_CXX_COMPILER=...] [-DMEND_CXX_FLAGS=...] -P run.cmake
# Needs a complete build of MEND_BUILD_DIR first (cmake --install installs every target).
foreach(var MEND_BUILD_DIR MEND_CONSUMER_SOURCE MEND_WORK_DIR)
  if(NOT ${var})
    message(FATAL_ERROR "install_consumer: ${var} is not set")
  endif()
endforeach()

file(REMOVE_RECURSE ${MEND_WORK_DIR})
set(prefix ${MEND_WORK_DIR}/prefix)
set(build ${MEND_WORK_DIR}/build)

function(run step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "install_consumer: ${step} failed (${rc}):\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

execute_process(COMMAND ${CMAKE_COMMAND} --install ${MEND_BUILD_DIR} --prefix ${prefix}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "install_consumer: cmake --install failed (${rc}); build every target "
                      "of ${MEND_BUILD_DIR} first (cmake --build ${MEND_BUILD_DIR}):\n${err}")
endif()
file(GLOB_RECURSE config ${prefix}/*/mendConfig.cmake)
if(NOT config)
  message(FATAL_ERROR "install_consumer: no mendConfig.cmake under ${prefix}")
endif()
foreach(f include/mend/client/producer.h include/mend/proto/codec.h
          include/mend/mend/v1/mend.pb.h include/mend/streaming/motion.h
          share/mend/proto/mend/v1/mend.proto share/mend/python/mend_subscriber.py)
  if(NOT EXISTS ${prefix}/${f})
    message(FATAL_ERROR "install_consumer: ${f} was not installed")
  endif()
endforeach()

set(configure_args -S ${MEND_CONSUMER_SOURCE} -B ${build} -DCMAKE_PREFIX_PATH=${prefix}
    -DCMAKE_BUILD_TYPE=RelWithDebInfo)
if(MEND_CXX_COMPILER)
  list(APPEND configure_args -DCMAKE_CXX_COMPILER=${MEND_CXX_COMPILER})
endif()
if(MEND_CXX_FLAGS)
  list(APPEND configure_args "-DCMAKE_CXX_FLAGS=${MEND_CXX_FLAGS}"
       "-DCMAKE_EXE_LINKER_FLAGS=${MEND_CXX_FLAGS}")
endif()
run("configure" ${CMAKE_COMMAND} ${configure_args})
run("build" ${CMAKE_COMMAND} --build ${build})
run("run" ${build}/consumer)
message(STATUS "${last_output}")
