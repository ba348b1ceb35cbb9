fusion_test(NAME core_test
  SOURCES core/status_test.cc core/fixed_vector_test.cc core/rotation_test.cc core/rotation_torch_test.cc core/npz_test.cc core/threads_test.cc
  DEPS fusion::core)

add_library(fusion_test_support STATIC ../support/test_smplx.cc)
target_include_directories(fusion_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(fusion_test_support PUBLIC fusion::body)
fusion_warnings(fusion_test_support)
add_executable(fusion-test-smplx ../support/write_test_smplx.cc)
target_link_libraries(fusion-test-smplx PRIVATE fusion_test_support)
fusion_warnings(fusion-test-smplx)

# A tiny prior centred on a standing body, for solver and optimiser tests.
add_library(fusion_test_prior STATIC ../support/test_prior.cc)
target_include_directories(fusion_test_prior PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(fusion_test_prior PUBLIC fusion::diffusion fusion::motion)
fusion_warnings(fusion_test_prior)
fusion_use_torch_pch(fusion_test_prior)

fusion_test(NAME body_test
  SOURCES body/skeleton_test.cc body/body_model_test.cc body/kinematics_test.cc
          body/smplx_model_test.cc
  DEPS fusion::body fusion_test_support)

fusion_test(NAME motion_test
  SOURCES motion/features_test.cc motion/normalization_test.cc
  DEPS fusion::motion)

fusion_test(NAME data_test
  SOURCES data/amass_test.cc data/bvh_test.cc data/curation_test.cc
          data/default_body_derivation_test.cc data/joint_map_test.cc data/prepare_test.cc
          data/object_capture_test.cc data/retarget_test.cc data/sequence_test.cc
  DEPS fusion::data)

fusion_test(NAME diffusion_test
  SOURCES diffusion/diffusion_test.cc
  DEPS fusion::diffusion)

fusion_test(NAME dno_test
  SOURCES dno/dno_test.cc dno/contact_plan_test.cc dno/object_task_test.cc
  DEPS fusion::dno fusion_test_prior)

fusion_test(NAME stream_test
  SOURCES stream/stream_test.cc
  DEPS fusion::stream fusion_test_prior)
