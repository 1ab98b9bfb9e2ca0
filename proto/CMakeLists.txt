# mend::proto — the wire schema (mend.v1) and the codec between its messages
# and the streaming types. Depends on protobuf and mend::streaming.
set(MEND_PROTO_FILE ${CMAKE_CURRENT_SOURCE_DIR}/mend/v1/mend.proto)
set(MEND_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${MEND_PROTO_OUT})
add_custom_command(
  OUTPUT ${MEND_PROTO_OUT}/mend/v1/mend.pb.cc ${MEND_PROTO_OUT}/mend/v1/mend.pb.h
  COMMAND protobuf::protoc --cpp_out=${MEND_PROTO_OUT} -I ${CMAKE_CURRENT_SOURCE_DIR} ${MEND_PROTO_FILE}
  DEPENDS ${MEND_PROTO_FILE}
  COMMENT "protoc mend/v1/mend.proto")
add_library(mend_proto_gen OBJECT ${MEND_PROTO_OUT}/mend/v1/mend.pb.cc)
target_include_directories(mend_proto_gen PUBLIC $<BUILD_INTERFACE:${MEND_PROTO_OUT}>)
target_link_libraries(mend_proto_gen PUBLIC protobuf::libprotobuf)
# Generated code is not ours to warn about.
target_compile_options(mend_proto_gen PRIVATE -Wno-error -w)

file(GLOB MEND_PROTO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(mend_proto ${MEND_PROTO_SOURCES} $<TARGET_OBJECTS:mend_proto_gen>)
add_library(mend::proto ALIAS mend_proto)
target_include_directories(mend_proto PUBLIC
  $<BUILD_INTERFACE:${MEND_SOURCE_ROOT}>
  $<BUILD_INTERFACE:${MEND_PROTO_OUT}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/mend>)
target_link_libraries(mend_proto PUBLIC mend::streaming protobuf::libprotobuf)
set_target_properties(mend_proto PROPERTIES EXPORT_NAME proto)
install(TARGETS mend_proto EXPORT mendTargets)
install(FILES ${MEND_PROTO_FILE} DESTINATION ${CMAKE_INSTALL_DATADIR}/mend/proto/mend/v1)
install(FILES ${MEND_PROTO_OUT}/mend/v1/mend.pb.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mend/mend/v1)
file(GLOB MEND_PROTO_HEADERS ${CMAKE_CURRENT_SOURCE_DIR}/*.h)
install(FILES ${MEND_PROTO_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mend/proto)
# The cross-language subscriber: reads the installed schema (../proto/mend/v1/mend.proto).
install(PROGRAMS ${MEND_SOURCE_ROOT}/tools/python/mend_subscriber.py
        DESTINATION ${CMAKE_INSTALL_DATADIR}/mend/python)
