# A project of its own that uses the installed fvr package, as a downstream user would:
#   cmake -S tests/consumer -B B -DCMAKE_PREFIX_PATH=<fvr's install prefix> && cmake --build B
# The CTest test `consumer` (tests/consumer.cmake) installs the build into a prefix under the
# build folder and runs this.
cmake_minimum_required(VERSION 3.24)
project(fvr_consumer LANGUAGES C CXX)  # C: ITK's package config (HDF5) needs it
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(fvr 0.1 REQUIRED)
add_executable(fvr_consumer main.cpp)
target_link_libraries(fvr_consumer PRIVATE fvr::fvr)
message(STATUS "fvr ${fvr_VERSION} found in ${fvr_DIR}; fvr::cuda: ${fvr_HAVE_CUDA}")
