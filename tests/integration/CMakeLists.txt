# Integration tests: a real mendd binary started as a child process on
# tcp://127.0.0.1 (free ports), real sockets, the real `mend` tool and the
# Python subscriber. One GoogleTest executable; tests over ~20 s carry the
# label "slow" (skipped under sanitizers).
if(NOT TARGET mendd OR NOT TARGET mend)
  return()
endif()
file(GLOB MEND_INTEGRATION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(integration_tests ${MEND_INTEGRATION_SOURCES})
target_link_libraries(integration_tests PRIVATE mend::client mend::proto mend::streaming
  GTest::gtest GTest::gtest_main Threads::Threads)
add_dependencies(integration_tests mendd mend)
target_compile_definitions(integration_tests PRIVATE
  MEND_SOURCE_DIR="${MEND_SOURCE_ROOT}"
  MEND_BINARY_DIR="${CMAKE_BINARY_DIR}"
  MENDD_PATH="$<TARGET_FILE:mendd>"
  MEND_TOOL_PATH="$<TARGET_FILE:mend>")
include(GoogleTest)
# Tests whose name contains "Slow" get the label "slow" too.
gtest_discover_tests(integration_tests
  TEST_FILTER "-*Slow*"
  WORKING_DIRECTORY ${MEND_SOURCE_ROOT}
  DISCOVERY_TIMEOUT 60
  PROPERTIES LABELS integration TIMEOUT 300)
gtest_discover_tests(integration_tests
  TEST_FILTER "*Slow*"
  WORKING_DIRECTORY ${MEND_SOURCE_ROOT}
  DISCOVERY_TIMEOUT 60
  PROPERTIES LABELS slow TIMEOUT 600)
