# The device machine's build (FUSION_TRAINER_ONLY, tools/device/train.sh): the same sources as
# tools/CMakeLists.txt's fusion-data and fusion-train, without the protocol (fusion-data then
# reads no recordings).
add_executable(fusion-data ../data/fusion_data.cc ../data/stick_figure.cc)
target_link_libraries(fusion-data PRIVATE fusion::data)
target_include_directories(fusion-data PRIVATE ../data)
target_compile_definitions(fusion-data PRIVATE FUSION_NO_RECORDINGS=1)
fusion_warnings(fusion-data)

add_executable(fusion-train ../train/fusion_train.cc ../train/loss_plot.cc)
target_link_libraries(fusion-train PRIVATE fusion::diffusion fusion::data fusion::motion)
target_include_directories(fusion-train PRIVATE ../train)
fusion_warnings(fusion-train)
fusion_use_torch_pch(fusion-train)

# The diffusion suite, from GoogleTest's source where the script gives it (the image has no
# GoogleTest; tools/device/pack.sh carries Debian's): on the GPU it runs
# TrainerTest.ARunOnAGpuIsReproducibleAndSavesForTheCpu, which a CPU LibTorch skips.
set(FUSION_GTEST_SOURCE "" CACHE PATH "GoogleTest's source folder, for device_test")
if(FUSION_GTEST_SOURCE)
  set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  add_subdirectory(${FUSION_GTEST_SOURCE} ${PROJECT_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
  add_executable(device_test ../../tests/runtime/diffusion/diffusion_test.cc)
  target_link_libraries(device_test PRIVATE fusion::diffusion gtest gtest_main)
  target_include_directories(device_test PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(device_test PRIVATE FUSION_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                 FUSION_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  fusion_use_torch_pch(device_test)
endif()
