# mend::streaming — the completion library. Eigen only: no sockets, protobuf,
# logging, threads or clocks.
file(GLOB MEND_STREAMING_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/*.cc)
add_library(mend_streaming ${MEND_STREAMING_SOURCES})
add_library(mend::streaming ALIAS mend_streaming)
target_include_directories(mend_streaming PUBLIC
  $<BUILD_INTERFACE:${MEND_SOURCE_ROOT}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/mend>)
target_link_libraries(mend_streaming PUBLIC Eigen3::Eigen)
set_target_properties(mend_streaming PROPERTIES EXPORT_NAME streaming OUTPUT_NAME mend_streaming)
install(TARGETS mend_streaming EXPORT mendTargets)
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mend/streaming
  FILES_MATCHING PATTERN "*.h")
