fusion_module(NAME dno TORCH
  SOURCES contact_plan.cc ik.cc object_task.cc objectives.cc optimizer.cc tasks.cc
  DEPS fusion::diffusion fusion::motion fusion::body fusion::core nlohmann_json::nlohmann_json)
