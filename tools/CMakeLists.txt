add_executable(fusion-derive-body derive_default_body.cc)
target_link_libraries(fusion-derive-body PRIVATE fusion::data)
fusion_warnings(fusion-derive-body)

if(FUSION_BUILD_BENCH)
  add_executable(fusion-bench bench/fusion_bench.cc)
  target_link_libraries(fusion-bench PRIVATE fusion::stream fusion::dno fusion::diffusion fusion::motion fusion::body benchmark::benchmark)
  fusion_warnings(fusion-bench)
  fusion_use_torch_pch(fusion-bench)
endif()

add_executable(fusion-data data/fusion_data.cc data/stick_figure.cc)
target_link_libraries(fusion-data PRIVATE fusion::data fusion::protocol)
target_include_directories(fusion-data PRIVATE data)
fusion_warnings(fusion-data)

add_executable(fusion-train train/fusion_train.cc train/loss_plot.cc)
target_link_libraries(fusion-train PRIVATE fusion::diffusion fusion::data fusion::motion)
target_include_directories(fusion-train PRIVATE train)
fusion_warnings(fusion-train)
fusion_use_torch_pch(fusion-train)

add_executable(fusion-sample sample/fusion_sample.cc)
target_link_libraries(fusion-sample PRIVATE fusion::diffusion fusion::data fusion::motion)
fusion_warnings(fusion-sample)
fusion_use_torch_pch(fusion-sample)

add_executable(fusion-eval eval/fusion_eval.cc)
target_link_libraries(fusion-eval PRIVATE fusion::dno fusion::data)
fusion_warnings(fusion-eval)
fusion_use_torch_pch(fusion-eval)

add_executable(fusion-replay replay/fusion_replay.cc)
target_link_libraries(fusion-replay PRIVATE fusion::client fusion::service fusion::data)
target_compile_definitions(fusion-replay PRIVATE
  FUSION_CONTACT_PLANS="${PROJECT_SOURCE_DIR}/models/contact_plans"
  FUSION_DEFAULT_MODEL="${PROJECT_SOURCE_DIR}/models/fusion-stream.pt")
fusion_warnings(fusion-replay)
fusion_use_torch_pch(fusion-replay)

add_executable(fusion-make make/fusion_make.cc make/objects.cc)
target_link_libraries(fusion-make PRIVATE fusion::planner fusion::dno fusion::data fusion::protocol)
target_compile_definitions(fusion-make PRIVATE
  FUSION_CONTACT_PLANS="${PROJECT_SOURCE_DIR}/models/contact_plans")
fusion_warnings(fusion-make)
fusion_use_torch_pch(fusion-make)
