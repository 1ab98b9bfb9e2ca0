# mend::server — the daemon mendd: sockets, sessions, threads, signals, timers,
# config, metrics, logs. Depends on streaming, proto, ZeroMQ, Boost.Asio, spdlog.
file(GLOB MEND_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(MEND_SERVER_SOURCES)
  add_library(mend_server ${MEND_SERVER_SOURCES})
  add_library(mend::server ALIAS mend_server)
  target_include_directories(mend_server PUBLIC $<BUILD_INTERFACE:${MEND_SOURCE_ROOT}>)
  target_link_libraries(mend_server PUBLIC mend::streaming mend::proto PkgConfig::ZMQ
    Boost::headers spdlog::spdlog Threads::Threads)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/main/mendd_main.cc)
    add_executable(mendd ${CMAKE_CURRENT_SOURCE_DIR}/main/mendd_main.cc)
    target_link_libraries(mendd PRIVATE mend::server)
    install(TARGETS mendd)
  endif()
endif()
