fusion_test(NAME core_test
  SOURCES core/status_test.cc core/rotation_test.cc core/rotation_torch_test.cc core/npz_test.cc
  DEPS fusion::core)
