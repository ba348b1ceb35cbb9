cmake_minimum_required(VERSION 3.25)
project(fusion LANGUAGES CXX VERSION 0.1.0)

# Build settings shared by every target ---------------------------------------------------------
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

option(FUSION_WERROR "Treat compiler warnings as errors" OFF)
option(FUSION_BUILD_TESTS "Build the GoogleTest suites" ON)
option(FUSION_BUILD_BENCH "Build fusion-bench (Google Benchmark)" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# Dependencies (all from Debian; tools/setup.sh installs them) ----------------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Torch REQUIRED)
find_package(PkgConfig REQUIRED)
# Debian's libzip CMake config names the zipcmp tools of another package: use pkg-config.
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
pkg_check_modules(LIBARCHIVE REQUIRED IMPORTED_TARGET libarchive)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)
if(FUSION_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(FUSION_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

include(cmake/fusion_module.cmake)

add_subdirectory(runtime)
add_subdirectory(tools)
if(FUSION_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
