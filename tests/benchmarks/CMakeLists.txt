# Google Benchmark programs (not run by ctest: they measure, they do not
# check). Run e.g. build/tests/benchmarks/session_benchmark; the file comment
# of each says what it reports.
find_package(benchmark REQUIRED)
find_package(Threads REQUIRED)
file(GLOB MEND_BENCHMARK_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_benchmark.cc)
foreach(src ${MEND_BENCHMARK_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE mend::streaming mend::client benchmark::benchmark Threads::Threads)
  target_compile_definitions(${name} PRIVATE MEND_SOURCE_DIR="${MEND_SOURCE_ROOT}")
endforeach()

# Per-frame instruction counts under callgrind (scripts/frame-instructions.sh);
# built where valgrind's client-request header is installed.
include(CheckIncludeFileCXX)
check_include_file_cxx(valgrind/callgrind.h MEND_HAVE_CALLGRIND_H)
if(MEND_HAVE_CALLGRIND_H)
  add_executable(frame_instructions frame_instructions.cc)
  target_link_libraries(frame_instructions PRIVATE mend::streaming mend::client)
endif()
