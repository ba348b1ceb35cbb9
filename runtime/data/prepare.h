// fusion-data prepare: body and hand captures in, a dataset (data/dataset.h) out.
//
//  1. Hands: every *Hand*.bvh is retargeted onto the body's hand, resampled to the model rate,
//     left hands mirrored into right hands, and each clip also added time-reversed.
//  2. Bodies: every .bvh (any recognised skeleton) or AMASS-style .npz is retargeted onto the
//     SMPL-X tree and resampled; each take is also mirrored (pose and translation).
//  3. Takes are split train / val / test (shuffled with the seed, by take, never by window).
//  4. Every body clip without captured fingers gets a random right-hand clip and the mirror of
//     another; a merge whose fingers penetrate the body is rejected and drawn again.
//  5. Clips are cut into windows (training windows where the person stands also composed, arms
//     from two of them: arm_swaps); clips shorter than a window but longer than min_frames, that
//     start and end at rest, are padded by holding their first and last frames. Those that move
//     at an end (most runs: a runner crosses the capture volume in 2-3 s) become partial
//     training windows (data/dataset.h), held past their last frame, trained on only within
//     their own frames; validation and test drop them.
//  6. Features (with foot contacts from height and speed) are written per split; normalisation
//     statistics come from the training split only.
//
// A file that fails to read or retarget is reported and skipped; nothing else is lost.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "core/status.h"
#include "data/curation.h"

namespace fusion::data {

struct PrepareParams {
  std::vector<std::string> body_paths;  // folders or .tar.xz of .bvh / .npz
  std::vector<std::string> hand_paths;  // folders or .tar.xz of hand-only .bvh
  std::string out_dir;
  std::string joint_map;  // optional JSON joint map for body BVH files (data/joint_map.h)
  int limit = 0;          // at most this many files per source, spread evenly; 0: all
  // Whole categories held out: body files whose name contains one of `exclude` are skipped;
  // when `only` is set, only body files whose name contains one of it are read (the held-out
  // categories as a dataset of their own).
  std::vector<std::string> exclude, only;
  uint64_t seed = 1;
  std::string split_all;  // "train", "val" or "test": every take there; "" splits
  double val_fraction = 0.1;
  double test_fraction = 0.1;
  double fps = 30;
  int window = 120;
  int stride = 120;             // window starts; the tail of a clip always gets a window too
  int min_frames = 45;          // shorter clips are dropped
  double pad_speed_m_s = 0.3;   // a short clip is padded only if its pelvis is slower at both ends
  bool partial_windows = true;  // else short clips that move at an end are dropped
  bool mirror = true;
  // Composite training windows: arm_swaps of them for each training window where the person
  // stands (the pelvis's mean speed along the floor under standing_speed_m_s), each such a window
  // with one arm, drawn at random, from another standing training window (compose_arm in
  // data/curation.h); a draw whose fingers penetrate the body is drawn again, at most
  // merge.max_draws times, then dropped. Validation and test windows are never composed. 0: none.
  double arm_swaps = 0;
  double standing_speed_m_s = 0.25;
  MergeParams merge;
  std::function<void(const std::string&)> progress;  // status lines; null for quiet
};

struct PrepareReport {
  struct SplitCounts {
    int64_t takes = 0, clips = 0, windows = 0, frames = 0, padded_windows = 0;
    int64_t partial_windows = 0;  // after the `windows` full ones
  };
  SplitCounts splits[3];  // train, val, test
  int body_files = 0, hand_files = 0, hand_clips = 0;
  int failed_files = 0;
  std::vector<std::string> failures;  // "file: message", the first few
  int merges_accepted = 0, merges_rejected = 0, merges_forced = 0;
  int standing_windows = 0;                    // training windows that can be composed
  int composites = 0, composites_dropped = 0;  // arm_swaps' windows; draws that all penetrated
  int dropped_short = 0;
  double seconds = 0;
};

Result<PrepareReport> prepare_dataset(const PrepareParams& params,
                                      std::shared_ptr<const body::BodyModel> model);

}  // namespace fusion::data
