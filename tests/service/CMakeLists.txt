fusion_test(NAME service_test
  SOURCES service_test.cc
  DEPS fusion::service fusion::client fusion_test_support)

fusion_test(NAME planner_test
  SOURCES planner_test.cc
  DEPS fusion::planner)
