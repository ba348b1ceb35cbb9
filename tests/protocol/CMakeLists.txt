fusion_test(NAME protocol_test NO_TORCH SOURCES codec_test.cc DEPS fusion::protocol)
# The test builds malformed buffers with the generated API.
target_include_directories(protocol_test PRIVATE ${PROJECT_BINARY_DIR}/protocol)
add_dependencies(protocol_test fusion_wire_header)

add_test(NAME protocol_schema_conforms
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/schema_conforms.sh ${PROJECT_SOURCE_DIR}/protocol)
