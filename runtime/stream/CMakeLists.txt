fusion_module(NAME stream TORCH
  SOURCES xr.cc observation.cc calibration.cc correction.cc smoothing.cc solver.cc
  DEPS fusion::dno fusion::motion fusion::body fusion::core)
