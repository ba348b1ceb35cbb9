fusion_module(NAME diffusion TORCH
  SOURCES config.cc ddim.cc denoiser.cc schedule.cc trainer.cc
  DEPS fusion::core torch nlohmann_json::nlohmann_json)
