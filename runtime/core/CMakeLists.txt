fusion_module(NAME core TORCH
  SOURCES status.cc log.cc npz.cc rotation_torch.cc
  DEPS Eigen3::Eigen torch PkgConfig::LIBZIP Threads::Threads)
