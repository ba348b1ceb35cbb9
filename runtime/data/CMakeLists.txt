fusion_module(NAME data
  SOURCES bvh.cc default_body_derivation.cc
  DEPS fusion::body fusion::core)
