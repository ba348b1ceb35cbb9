// Sizes of the denoiser, by name or from a JSON file. A size is a config, never a fork of the code.
//
//   paper   9 layers, width 512, feed-forward 1024, 4 heads (about 19.7M parameters with the
//           timestep MLP and projections; the paper's size)
//   stream  4 layers, width 256, feed-forward 512, 4 heads: the real-time size (fusion-bench)
//   tiny    2 layers, width 64, feed-forward 128, 2 heads: tests
//
// JSON: {"name": "mine", "layers": 6, "width": 384, "feedforward": 768, "heads": 6,
//        "dropout": 0.1, "frames": 120, "feature_dim": 508, "skip_error": 0.1}; missing keys
//        keep the stream size's.
#pragma once

#include <string>

#include "core/status.h"

namespace fusion::diffusion {

struct DenoiserConfig {
  std::string name = "stream";
  int feature_dim = 508;
  int frames = 120;  // longest window the positional encoding is built for
  int layers = 4;
  int width = 256;
  int feedforward = 512;
  int heads = 4;
  double dropout = 0.1;
  // The skip path's blend (Denoiser): the error of F's x0 assumed for weighing it against the
  // noisy input, a standard deviation in normalised units. 0: no skip path, x0 = F.
  double skip_error = 0;

  std::string to_json() const;
};

// "paper", "stream", "tiny", or a path to a JSON file. Errors name the file and the key.
Result<DenoiserConfig> denoiser_config(const std::string& name_or_file);
Result<DenoiserConfig> denoiser_config_from_json(const std::string& json_text,
                                                 const std::string& what);

}  // namespace fusion::diffusion
