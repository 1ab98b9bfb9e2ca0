cmake_minimum_required(VERSION 3.25)
project(mend VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 23)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(MEND_WERROR "Treat warnings as errors" OFF)
option(MEND_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MEND_BUILD_TESTS "Build tests" ON)
option(MEND_BUILD_BENCHMARKS "Build Google Benchmark targets" ON)
option(MEND_FUZZ "Build libFuzzer targets (needs clang)" OFF)

add_compile_options(-Wall -Wextra)
# GCC 12 at -O3 (the Release build of the README's demo) reports -Wrestrict
# inside libstdc++'s own std::string code for concatenations such as
# "x" + s: a false positive, and every -Wrestrict this tree produced was one.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12
   AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-restrict)
endif()
if(MEND_WERROR)
  add_compile_options(-Werror)
endif()
if(MEND_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(MEND_FUZZ)
  # Undefined behaviour aborts, so libFuzzer records it as a crash.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Protobuf REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZMQ REQUIRED IMPORTED_TARGET libzmq)
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(spdlog REQUIRED)

# Before the subdirectories: their install() rules use CMAKE_INSTALL_*DIR.
include(GNUInstallDirs)

# The source root is the include root: #include "streaming/frame.h".
set(MEND_SOURCE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})

add_subdirectory(streaming)
add_subdirectory(proto)
add_subdirectory(client)
add_subdirectory(server)

if(MEND_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
# libFuzzer targets (tests/fuzz, docs/fuzzing.md): only in a MEND_FUZZ build,
# independent of MEND_BUILD_TESTS (scripts/fuzz.sh builds them alone).
if(MEND_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(EXPORT mendTargets NAMESPACE mend:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mend)
configure_package_config_file(cmake/mendConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/mendConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mend)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/mendConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/mendConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/mendConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mend)
