# mend::client — file formats (C3D, TRC, CSV, QTM labels), the client library
# (producer, subscriber) and the `mend` command-line tool.
# Depends on mend::streaming, mend::proto, ZeroMQ.
file(GLOB MEND_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(mend_client ${MEND_CLIENT_SOURCES})
add_library(mend::client ALIAS mend_client)
target_include_directories(mend_client PUBLIC
  $<BUILD_INTERFACE:${MEND_SOURCE_ROOT}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/mend>)
target_link_libraries(mend_client PUBLIC mend::streaming mend::proto PkgConfig::ZMQ Threads::Threads)
set_target_properties(mend_client PROPERTIES EXPORT_NAME client)
install(TARGETS mend_client EXPORT mendTargets)
file(GLOB MEND_CLIENT_HEADERS ${CMAKE_CURRENT_SOURCE_DIR}/*.h)
install(FILES ${MEND_CLIENT_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mend/client)

# The `mend` tool: each client/tool/cmd_*.cc registers one subcommand
# (see client/tool/command.h), so subcommands never edit a shared table.
file(GLOB MEND_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tool/*.cc)
add_executable(mend ${MEND_TOOL_SOURCES})
target_link_libraries(mend PRIVATE mend::client mend::proto mend::streaming)
install(TARGETS mend)
