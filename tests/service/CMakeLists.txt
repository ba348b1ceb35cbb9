fusion_test(NAME service_test
  SOURCES service_test.cc
  DEPS fusion::service fusion::client)
