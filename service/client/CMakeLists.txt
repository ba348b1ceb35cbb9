# The client library apps link: protocol + ZeroMQ + libwebsockets, no LibTorch.
add_library(fusion_client STATIC session_protocol.cc zmq_client.cc ws_client.cc)
add_library(fusion::client ALIAS fusion_client)
target_include_directories(fusion_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fusion_client PUBLIC fusion::protocol PkgConfig::ZMQ PkgConfig::LWS
                      Threads::Threads)
fusion_warnings(fusion_client)
