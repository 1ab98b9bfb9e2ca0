# A tiny program outside the mend tree that uses the installed package:
#   cmake -S tests/install_consumer -B /tmp/consumer -DCMAKE_PREFIX_PATH=<prefix>
# It proves the exported targets (mend::client -> mend::proto -> mend::streaming
# and their dependencies) are complete. Run by the CTest test install_consumer.
cmake_minimum_required(VERSION 3.25)
project(mend_install_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 23)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(mend 0.1 REQUIRED CONFIG)

add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE mend::client)
