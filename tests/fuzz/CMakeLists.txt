# libFuzzer targets, one per reader of outside bytes (docs/fuzzing.md). Built
# only with -DMEND_FUZZ=ON and clang (the top-level CMakeLists.txt adds
# -fsanitize=fuzzer-no-link,address,undefined to everything); each target links
# -fsanitize=fuzzer, which supplies main().
#
# The fuzzers compile only the sources they exercise, not the whole modules:
# the readers need client/ formats + streaming/motion, the codec needs proto/
# + streaming/motion. That keeps the instrumented build to a few minutes on a
# small machine and out of reach of modules clang 14 cannot compile.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "MEND_FUZZ=ON needs clang (configure with CXX=clang++-14)")
endif()

add_library(mend_fuzz_streaming STATIC
  ${MEND_SOURCE_ROOT}/streaming/motion.cc
  ${MEND_SOURCE_ROOT}/streaming/status.cc)
target_include_directories(mend_fuzz_streaming PUBLIC ${MEND_SOURCE_ROOT})
target_link_libraries(mend_fuzz_streaming PUBLIC Eigen3::Eigen)

add_library(mend_fuzz_formats STATIC
  ${MEND_SOURCE_ROOT}/client/c3d.cc
  ${MEND_SOURCE_ROOT}/client/trc.cc
  ${MEND_SOURCE_ROOT}/client/csv.cc
  ${MEND_SOURCE_ROOT}/client/qtm_labels.cc
  ${MEND_SOURCE_ROOT}/client/format_util.cc
  ${MEND_SOURCE_ROOT}/client/version.cc)
target_link_libraries(mend_fuzz_formats PUBLIC mend_fuzz_streaming)

add_library(mend_fuzz_codec STATIC
  ${MEND_SOURCE_ROOT}/proto/codec.cc
  $<TARGET_OBJECTS:mend_proto_gen>)
target_include_directories(mend_fuzz_codec PUBLIC
  $<TARGET_PROPERTY:mend_proto_gen,INTERFACE_INCLUDE_DIRECTORIES>)
target_link_libraries(mend_fuzz_codec PUBLIC mend_fuzz_streaming protobuf::libprotobuf)

# mend_fuzzer(<name> <library>): tests/fuzz/<name>_fuzzer.cc -> <name>_fuzzer.
function(mend_fuzzer name library)
  add_executable(${name}_fuzzer ${name}_fuzzer.cc)
  target_link_libraries(${name}_fuzzer PRIVATE ${library})
  target_link_options(${name}_fuzzer PRIVATE -fsanitize=fuzzer)
  list(APPEND MEND_FUZZERS ${name}_fuzzer)
  set(MEND_FUZZERS ${MEND_FUZZERS} PARENT_SCOPE)
endfunction()

set(MEND_FUZZERS)
mend_fuzzer(ingest_decoder mend_fuzz_codec)
mend_fuzzer(c3d_reader mend_fuzz_formats)
mend_fuzzer(trc_reader mend_fuzz_formats)
mend_fuzzer(csv_reader mend_fuzz_formats)
mend_fuzzer(qtm_labels_reader mend_fuzz_formats)

# Seed corpora from the real recordings (c3d, trc, csv, xml, encoded frames):
# written into <build>/tests/fuzz/seeds/<fuzzer>/ by make_fuzz_seeds, a normal
# (uninstrumented-main) program over the same readers and writers.
add_executable(make_fuzz_seeds make_fuzz_seeds.cc)
target_link_libraries(make_fuzz_seeds PRIVATE mend_fuzz_formats mend_fuzz_codec)

add_custom_target(mend_fuzzers DEPENDS ${MEND_FUZZERS} make_fuzz_seeds)
