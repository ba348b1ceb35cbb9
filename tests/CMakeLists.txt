include(GoogleTest)
add_subdirectory(runtime)
add_subdirectory(protocol)
add_subdirectory(service)

# Command-line tools, end to end.
add_test(NAME fusion_data_cli
  COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/fusion_data_cli.sh $<TARGET_FILE:fusion-data>
          ${PROJECT_SOURCE_DIR}/build/data)
add_test(NAME fusion_train_cli
  COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/fusion_train_cli.sh ${PROJECT_BINARY_DIR}/bin
          ${PROJECT_SOURCE_DIR}/build/data)
add_test(NAME device_pack_cli
  COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/device_pack_cli.sh ${PROJECT_BINARY_DIR}/bin
          ${PROJECT_SOURCE_DIR}/build/data)
add_test(NAME fusion_serve_cli
  COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/fusion_serve_cli.sh ${PROJECT_BINARY_DIR}/bin
          ${PROJECT_SOURCE_DIR}/build/data)
add_test(NAME fusion_make_cli
  COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/fusion_make_cli.sh ${PROJECT_BINARY_DIR}/bin
          ${PROJECT_SOURCE_DIR}/build/data ${PROJECT_SOURCE_DIR}/models/fusion-stream.pt
          ${PROJECT_SOURCE_DIR}/models/contact_plans)

# The viewer in Debian's Chromium against a real service (web_viewer/test/browser_test.mjs).
add_test(NAME web_viewer_browser
  COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/browser_test.sh ${PROJECT_BINARY_DIR}
          ${PROJECT_SOURCE_DIR}/build/data)
# Without the unpacked captures these end with 77 (tests/tools/captures.sh): skipped, not passed.
set_tests_properties(fusion_data_cli fusion_train_cli device_pack_cli web_viewer_browser
  PROPERTIES SKIP_RETURN_CODE 77)

# Scaling out (tools/scale): two instances behind the real HAProxy (spread, failover, drain), the
# real Prometheus reading them back, and the deployment files against what the service serves.
# Alone on the machine: the failover bounds are times.
add_test(NAME scale_cluster COMMAND bash ${PROJECT_SOURCE_DIR}/tools/scale/cluster_test.sh 12 12)
add_test(NAME scale_prometheus COMMAND bash ${PROJECT_SOURCE_DIR}/tools/scale/prometheus_test.sh)
add_test(NAME scale_deploy_files COMMAND bash ${PROJECT_SOURCE_DIR}/tools/scale/deploy_test.sh)
set_tests_properties(scale_cluster scale_prometheus PROPERTIES RUN_SERIAL TRUE TIMEOUT 600)
