# fusion_base: errors and logging only (no LibTorch), for the protocol and the client library
# that apps link; fusion_core adds the tensor helpers the runtime needs.
fusion_module(NAME base SOURCES status.cc log.cc flags.cc DEPS Threads::Threads)
fusion_module(NAME core TORCH
  SOURCES npz.cc rotation_torch.cc threads.cc
  DEPS fusion::base Eigen3::Eigen torch ${FUSION_LIBZIP_TARGET})
