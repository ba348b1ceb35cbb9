# Coverage-guided fuzz targets (libFuzzer, clang) for the readers of untrusted bytes: the wire
# codec, the BVH reader and the .npz reader, each with AddressSanitizer and UBSan. A project of
# its own (no LibTorch: it compiles just the sources it fuzzes); tests/fuzz/run.sh builds and runs
# it.
cmake_minimum_required(VERSION 3.25)
project(fusion_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()
set(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../..)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(FlatBuffers REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
find_program(FLATC flatc REQUIRED)

set(WIRE ${CMAKE_CURRENT_BINARY_DIR}/fusion_generated.h)
add_custom_command(OUTPUT ${WIRE}
  COMMAND ${FLATC} --cpp --scoped-enums -o ${CMAKE_CURRENT_BINARY_DIR} ${ROOT}/protocol/fusion.fbs
  DEPENDS ${ROOT}/protocol/fusion.fbs)

set(SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined -g -O1)
# The code under test, instrumented for coverage; the fuzzer's main comes with the targets.
add_library(fuzzed STATIC ${ROOT}/runtime/core/status.cc ${ROOT}/runtime/core/log.cc
            ${ROOT}/runtime/core/npz.cc ${ROOT}/runtime/data/bvh.cc ${ROOT}/protocol/codec.cc
            ${WIRE})
target_include_directories(fuzzed PUBLIC ${ROOT}/runtime ${ROOT} ${CMAKE_CURRENT_BINARY_DIR})
target_compile_options(fuzzed PUBLIC ${SANITIZE} -fsanitize=fuzzer-no-link)
target_link_options(fuzzed PUBLIC -fsanitize=address,undefined)
target_link_libraries(fuzzed PUBLIC Eigen3::Eigen flatbuffers::flatbuffers PkgConfig::LIBZIP)

foreach(target codec bvh npz)
  add_executable(fuzz_${target} fuzz_${target}.cc)
  target_link_libraries(fuzz_${target} PRIVATE fuzzed)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()

# Writes the seed corpus (committed under corpus/); run by hand when the formats change.
add_executable(fuzz_seeds fuzz_seeds.cc)
target_link_libraries(fuzz_seeds PRIVATE fuzzed)
target_include_directories(fuzz_seeds PRIVATE ${ROOT}/tests)
target_link_options(fuzz_seeds PRIVATE -fsanitize=fuzzer-no-link)
