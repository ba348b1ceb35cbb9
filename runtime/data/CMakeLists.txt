fusion_module(NAME data TORCH
  SOURCES bvh.cc default_body_derivation.cc joint_map.cc retarget.cc sequence.cc
  DEPS fusion::motion fusion::body fusion::core nlohmann_json::nlohmann_json)
