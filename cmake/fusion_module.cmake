# Helpers that give every fusion target the same warnings, include root and precompiled header.

set(FUSION_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast
                    -Wcast-align -Woverloaded-virtual -Wimplicit-fallthrough)
if(FUSION_WERROR)
  list(APPEND FUSION_WARNINGS -Werror)
endif()

# One precompiled header for every target that uses LibTorch: built once, reused by the rest.
# (A translation unit that includes <torch/torch.h> costs ~16 s to parse here; with the PCH it is
# about a second.)
add_library(fusion_torch_pch OBJECT ${PROJECT_SOURCE_DIR}/cmake/torch_pch.cc)
target_link_libraries(fusion_torch_pch PUBLIC torch Eigen3::Eigen)
target_compile_options(fusion_torch_pch PRIVATE ${FUSION_WARNINGS})
target_precompile_headers(fusion_torch_pch PRIVATE ${PROJECT_SOURCE_DIR}/cmake/torch_pch.h)

function(fusion_warnings target)
  target_compile_options(${target} PRIVATE ${FUSION_WARNINGS})
endfunction()

function(fusion_use_torch_pch target)
  target_precompile_headers(${target} REUSE_FROM fusion_torch_pch)
endfunction()

# fusion_module(NAME <name> SOURCES ... DEPS ...): one library per runtime folder, target
# fusion_<name>, headers included as "<name>/<file>.h" from the runtime/ root.
function(fusion_module)
  cmake_parse_arguments(M "TORCH" "NAME" "SOURCES;DEPS" ${ARGN})
  add_library(fusion_${M_NAME} STATIC ${M_SOURCES})
  add_library(fusion::${M_NAME} ALIAS fusion_${M_NAME})
  target_include_directories(fusion_${M_NAME} PUBLIC ${PROJECT_SOURCE_DIR}/runtime)
  target_link_libraries(fusion_${M_NAME} PUBLIC ${M_DEPS})
  fusion_warnings(fusion_${M_NAME})
  if(M_TORCH)
    fusion_use_torch_pch(fusion_${M_NAME})
  endif()
endfunction()

# fusion_test(NAME <name> [NO_TORCH] SOURCES ... DEPS ...): a GoogleTest binary registered with
# CTest; NO_TORCH for suites of targets that do not link LibTorch (no precompiled header).
function(fusion_test)
  cmake_parse_arguments(T "NO_TORCH" "NAME" "SOURCES;DEPS" ${ARGN})
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_DEPS} GTest::gtest GTest::gtest_main)
  target_include_directories(${T_NAME} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${T_NAME} PRIVATE
    FUSION_SOURCE_DIR="${PROJECT_SOURCE_DIR}" FUSION_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  fusion_warnings(${T_NAME})
  if(NOT T_NO_TORCH)
    fusion_use_torch_pch(${T_NAME})
  endif()
  gtest_discover_tests(${T_NAME} DISCOVERY_TIMEOUT 60)
endfunction()
