fusion_module(NAME stream TORCH
  SOURCES xr.cc observation.cc correction.cc solver.cc
  DEPS fusion::dno fusion::motion fusion::body fusion::core)
