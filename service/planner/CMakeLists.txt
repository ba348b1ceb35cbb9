# The contact planner's language-model client (libcurl): instruction -> validated plan.
find_package(CURL REQUIRED)
add_library(fusion_planner STATIC planner.cc)
add_library(fusion::planner ALIAS fusion_planner)
target_include_directories(fusion_planner PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fusion_planner PUBLIC fusion::dno CURL::libcurl nlohmann_json::nlohmann_json)
fusion_warnings(fusion_planner)
fusion_use_torch_pch(fusion_planner)
