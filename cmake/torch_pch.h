// Precompiled header shared by every target that uses LibTorch (see cmake/fusion_module.cmake).
// Headers of the project never rely on it: each includes what it uses.
#pragma once

#include <torch/torch.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
