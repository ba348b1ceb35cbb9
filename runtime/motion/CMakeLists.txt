fusion_module(NAME motion TORCH
  SOURCES features.cc losses.cc metrics.cc normalization.cc
  DEPS fusion::body fusion::core)
