# The service: transports, sessions, scheduler, metrics (fusion_service), and fusion-serve.
add_library(fusion_service STATIC
  exports.cc metrics.cc params.cc sessions.cc scheduler.cc zmq_transport.cc ws_transport.cc
  health.cc
  server.cc body_mesh.cc dispatcher.cc)
add_library(fusion::service ALIAS fusion_service)
target_include_directories(fusion_service PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fusion_service PUBLIC fusion::stream fusion::protocol PkgConfig::ZMQ
                      PkgConfig::LWS nlohmann_json::nlohmann_json)
fusion_warnings(fusion_service)
fusion_use_torch_pch(fusion_service)

add_executable(fusion-serve main.cc)
target_link_libraries(fusion-serve PRIVATE fusion::service)
target_compile_definitions(fusion-serve PRIVATE
  FUSION_DEFAULT_MODEL="${PROJECT_SOURCE_DIR}/models/fusion-stream.pt"
  FUSION_WEB_ROOT="${PROJECT_BINARY_DIR}/web_viewer/dist"
  FUSION_CONTACT_PLANS="${PROJECT_SOURCE_DIR}/models/contact_plans")
fusion_warnings(fusion-serve)
fusion_use_torch_pch(fusion-serve)

add_subdirectory(client)
add_subdirectory(planner)
