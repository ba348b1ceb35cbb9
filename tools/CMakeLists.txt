add_executable(fusion-derive-body derive_default_body.cc)
target_link_libraries(fusion-derive-body PRIVATE fusion::data)
fusion_warnings(fusion-derive-body)
