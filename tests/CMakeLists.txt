find_package(GTest REQUIRED)

# One GoogleTest executable per module: tests/<module>/*_test.cc.
function(mend_module_tests module)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cc)
  if(NOT sources)
    return()
  endif()
  add_executable(${module}_tests ${sources})
  target_link_libraries(${module}_tests PRIVATE ${ARGN} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(${module}_tests PRIVATE
    MEND_SOURCE_DIR="${MEND_SOURCE_ROOT}"
    MEND_BINARY_DIR="${CMAKE_BINARY_DIR}")
  include(GoogleTest)
  # Tests whose name contains "Slow" get the label "slow" instead (skipped under
  # sanitizers), as in tests/integration. (A list value such as "m;slow" would
  # be split into separate property arguments here, so one label only.)
  gtest_discover_tests(${module}_tests
    TEST_FILTER "-*Slow*"
    WORKING_DIRECTORY ${MEND_SOURCE_ROOT}
    DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS ${module})
  gtest_discover_tests(${module}_tests
    TEST_FILTER "*Slow*"
    WORKING_DIRECTORY ${MEND_SOURCE_ROOT}
    DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS slow TIMEOUT 900)
endfunction()

mend_module_tests(streaming mend::streaming)
if(TARGET mend::proto)
  mend_module_tests(proto mend::proto mend::streaming)
endif()
if(TARGET mend::client)
  mend_module_tests(client mend::client mend::proto mend::streaming)
endif()
if(TARGET mend::server)
  mend_module_tests(server mend::server mend::client mend::proto mend::streaming)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/integration/CMakeLists.txt)
  add_subdirectory(integration)
endif()
if(MEND_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/benchmarks/CMakeLists.txt)
  add_subdirectory(benchmarks)
endif()

# Install + consume: `cmake --install` this build into a scratch prefix, then
# configure, build and run tests/install_consumer (links mend::client) against
# it. Needs every target built first; about 16 s here, labelled slow.
if(MEND_SANITIZE)
  set(MEND_CONSUMER_FLAGS "-fsanitize=address,undefined")
endif()
add_test(NAME install_consumer
  COMMAND ${CMAKE_COMMAND}
    -DMEND_BUILD_DIR=${CMAKE_BINARY_DIR}
    -DMEND_CONSUMER_SOURCE=${CMAKE_CURRENT_SOURCE_DIR}/install_consumer
    -DMEND_WORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
    -DMEND_CXX_COMPILER=${CMAKE_CXX_COMPILER}
    "-DMEND_CXX_FLAGS=${MEND_CONSUMER_FLAGS}"
    -P ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer/run.cmake)
set_tests_properties(install_consumer PROPERTIES LABELS "slow;install" TIMEOUT 300)
