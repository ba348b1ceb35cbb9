// The FUSION curation (paper, section 3.1): hand articulation merged into body motion, with the
// merges whose fingers penetrate the body rejected.
//
// A body clip keeps its root, body, jaw and eye rotations, its translation and, always, its
// wrists; only the 15 local finger rotations of each hand come from hand clips. Hand clips are
// kept in right-hand form (left clips mirrored); the body's left hand gets the mirror image of a
// right-hand clip. A clip shorter than the body is played forwards and backwards (ping-pong),
// which never jumps.
#pragma once

#include <memory>
#include <random>
#include <vector>

#include "body/body_model.h"
#include "data/sequence.h"

namespace fusion::data {

// Frame `i` of a clip of `n` frames played forwards, backwards, forwards, ...
int ping_pong(int i, int n);

// `body` with the right hand's fingers from `right` (from frame right_start) and the left hand's
// from the mirror of `left` (a right-hand clip, from left_start). Both clips in right-hand form.
Sequence merge_hands(const Sequence& body, const HandClip& right, int right_start,
                     const HandClip& left, int left_start);

// `body` with one arm from `donor`, frame for frame over the frames both have: the local
// rotations of that side's collar, shoulder, elbow, wrist and 15 finger joints. Everything else
// (root, translation, spine, legs, the other arm) stays `body`'s. Arms of different captures make
// upper-body content of a standing person that no single capture holds (both hands up, from two
// one-hand raises), the way the hands of another capture make the fingers (prepare.h, arm_swaps).
Sequence compose_arm(const Sequence& body, const Sequence& donor, Side side);

// Finger keypoints inside body capsules other than their own hand's and forearm's.
//
// The capsules are a coarse body: real captures already bring the hands within a centimetre or
// more of them (an arm swinging past the thigh), so a merge is judged by the penetration its
// fingers add over the same body with its hands at rest, frame by frame.
class PenetrationTest {
 public:
  explicit PenetrationTest(std::shared_ptr<const body::BodyModel> model);

  // Depth of the deepest finger point inside a capsule (0 when none is inside), at frames
  // 0, stride, 2 stride, ...
  std::vector<float> depths(const Sequence& sequence, int stride = 1) const;

  struct Result {
    float max_excess_m = 0;  // deepest penetration beyond the baseline's over all frames
    int frames = 0;          // frames where that excess is over the tolerance
  };
  // `merged` against `baseline` (the same body before merging: depths() of it).
  Result check(const Sequence& merged, const std::vector<float>& baseline, float tolerance_m,
               int stride = 1) const;

 private:
  struct Pair {
    int point;    // keypoint
    int capsule;  // index into model->capsules()
  };
  std::shared_ptr<const body::BodyModel> model_;
  std::vector<Pair> pairs_;
};

struct MergeParams {
  float tolerance_m = 0.01f;  // deeper than this beyond the body's own is a penetration
  int max_draws = 16;         // draws before keeping the least penetrating one
  int check_stride = 2;       // test every second frame
};

struct MergeOutcome {
  Sequence sequence;
  int right_clip = -1, right_start = 0, left_clip = -1, left_start = 0;
  int rejected = 0;     // draws rejected before this one
  bool forced = false;  // every draw penetrated; the least penetrating was kept
  float depth_m = 0;    // its deepest penetration beyond the body's own
};

// Draws hand clips (from `pool`, all right-hand form) and start frames for `body` until a merge
// passes the penetration test.
MergeOutcome merge_random_hands(const Sequence& body, const std::vector<HandClip>& pool,
                                const PenetrationTest& test, const MergeParams& params,
                                std::mt19937_64& rng);

}  // namespace fusion::data
