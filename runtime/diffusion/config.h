// Sizes of the denoiser, by name or from a JSON file. A size is a config, never a fork of the code.
//
//   paper   9 layers, width 512, feed-forward 1024, 4 heads (about 19.7M parameters with the
//           timestep MLP and projections; the paper's size)
//   stream  4 layers, width 256, feed-forward 512, 4 heads: the real-time size (fusion-bench)
//   tiny    2 layers, width 64, feed-forward 128, 2 heads: tests
//
// JSON: {"name": "mine", "layers": 6, "width": 384, "feedforward": 768, "heads": 6,
//        "dropout": 0.1, "frames": 120, "feature_dim": 508, "skip": [[0, 15], [339, 342]]};
//        missing keys keep the stream size's.
#pragma once

#include <string>
#include <utility>
#include <vector>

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
  // Feature ranges [begin, end) predicted through a skip path, x0 = sqrt(abar) x_t +
  // sqrt(1 - abar) F, so that a nearly clean input comes back nearly whole (the root's, whose
  // x0 error at t = 0 was most of the keypoint error). Empty: x0 = F for every feature.
  std::vector<std::pair<int, int>> skip;

  std::string to_json() const;
};

// "paper", "stream", "tiny", or a path to a JSON file. Errors name the file and the key.
Result<DenoiserConfig> denoiser_config(const std::string& name_or_file);
Result<DenoiserConfig> denoiser_config_from_json(const std::string& json_text,
                                                 const std::string& what);

// Ranges that lie within [0, feature_dim), each non-empty and after the one before; the error
// names `what`.
Status check_skip(const DenoiserConfig& config, const std::string& what);

}  // namespace fusion::diffusion
