// Prepared datasets on disk, readable by the trainer without parsing:
//
//   DIR/dataset.json          header: format, window shape, per-split files and counts, merges,
//                             sources with their licences, seed, parameters, timings
//   DIR/<split>.f32           float32, little-endian, C order, (windows, frames, 508) raw
//                             features (motion/features.h), one file per split: train, val, test
//   DIR/<split>_windows.csv   one row per window: take, mirrored, first frame, padded frames,
//                             hand clips merged into it; a composite's arm and the window it
//                             came from (prepare.h, arm_swaps); the partial windows' rows last
//   DIR/source_files.txt      every file read (path, or archive:member), one per line
//   DIR/splits/<split>.txt    the takes of each split, one per line (split by take, never by
//                             window)
//   DIR/normalization.npz     mean and std of the training split's features (motion/
//                             normalization.h)
//
// Dataset maps the split files read-only; windows are pointers into the mapping. Immutable after
// open; safe to share between threads.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace fusion::data {

// 2: the heading block states each frame's heading and the normalisation floors changed (issue
// 17, second stop); version 1 datasets hold heading changes and are refused.
inline constexpr int kDatasetFormatVersion = 2;
inline constexpr std::string_view kSplitNames[] = {"train", "val", "test"};

class Dataset {
 public:
  struct Split {
    std::string name;
    int64_t windows = 0;          // full windows: every frame is motion
    const float* data = nullptr;  // (windows + partial.size()) * frames * feature_dim floats
    // Partial windows, after the full ones in the file (window(split, windows + i)): cut from
    // a clip shorter than a window that moves at an end (most runs), held past its last frame,
    // so only frames [first, first + count) are motion; they train as sub-windows within those
    // frames only. dataset.json's optional "partial" per split, [[first, count], ...]; absent
    // in datasets prepared before it (stop 47), which read as having none.
    struct Partial {
      int first = 0;
      int count = 0;
    };
    std::vector<Partial> partial;
  };

  // Reads DIR/dataset.json and maps the split files; errors name the file and the field.
  static Result<Dataset> open(const std::string& dir);

  int frames() const { return frames_; }
  int feature_dim() const { return feature_dim_; }
  double fps() const { return fps_; }
  const std::string& dir() const { return dir_; }
  std::string normalization_path() const { return dir_ + "/normalization.npz"; }
  // The split called `name` (empty when the dataset has no windows there), or kNotFound.
  Result<const Split*> split(std::string_view name) const;
  // One window (a partial one from split.windows on): frames() * feature_dim() floats.
  const float* window(const Split& split, int64_t i) const {
    return split.data + i * static_cast<int64_t>(frames_) * feature_dim_;
  }

 private:
  struct Mapping;
  std::string dir_;
  int frames_ = 0;
  int feature_dim_ = 0;
  double fps_ = 0;
  std::vector<Split> splits_;
  std::vector<std::shared_ptr<Mapping>> mappings_;
};

}  // namespace fusion::data
