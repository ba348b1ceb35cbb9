#include "data/prepare.h"

#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>
#include <set>
#include <utility>

#include "body/kinematics_torch.h"
#include "core/rotation.h"
#include "core/strings.h"
#include "data/amass.h"
#include "data/bvh.h"
#include "data/dataset.h"
#include "data/joint_map.h"
#include "data/retarget.h"
#include "data/sources.h"
#include "motion/features.h"
#include "motion/normalization.h"

namespace fusion::data {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kMaxFailuresKept = 20;
constexpr int kEncodeBatch = 64;  // windows per feature-encoding pass

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

struct Source {
  std::string path;
  std::string kind;  // "body" or "hands"
  SourceInfo info;
  int files = 0;
};

struct Window {
  int clip;    // index into the split's clips
  int start;   // first frame; negative when padded in front
  int padded;  // frames held at the ends (half before, half after; all after when partial)
  // Cut from a clip that moves at an end: held past its last frame, so only the clip's own
  // frames are motion (Dataset::Split::partial).
  bool partial = false;
};

std::set<std::string> to_set(const std::vector<std::string>& v) { return {v.begin(), v.end()}; }

void note_failure(PrepareReport* report, const std::string& what) {
  ++report->failed_files;
  if (static_cast<int>(report->failures.size()) < kMaxFailuresKept)
    report->failures.push_back(what);
}

// Windows of one clip; empty when it is too short (or too short and not at rest, unless
// `partial`: then one window of the clip from its first frame, held past its last, marked so).
std::vector<Window> cut(const Sequence& s, int clip, const PrepareParams& p, bool partial) {
  std::vector<Window> out;
  const int n = s.num_frames();
  if (n >= p.window) {
    int start = 0;
    for (; start + p.window <= n; start += p.stride) out.push_back({clip, start, 0});
    if (out.back().start + p.window < n) out.push_back({clip, n - p.window, 0});
    return out;
  }
  if (n < p.min_frames || n < 6) return out;
  // Padded on both sides by holding the end frames, so both ends must be at rest.
  auto speed = [&](int a, int b) {
    return (s.frames[static_cast<size_t>(b)].translation -
            s.frames[static_cast<size_t>(a)].translation)
               .norm() /
           (b - a) * s.fps;
  };
  if (speed(0, 5) < p.pad_speed_m_s && speed(n - 6, n - 1) < p.pad_speed_m_s) {
    const int pad = p.window - n;
    out.push_back({clip, -(pad / 2), pad});
  } else if (partial) {
    out.push_back({clip, 0, p.window - n, true});
  }
  return out;
}

// Writes one split's windows as features; adds training windows to `fit`.
class SplitWriter {
 public:
  SplitWriter(const std::string& path, const body::TorchBody& body, int frames)
      : out_(path, std::ios::binary), body_(body), frames_(frames) {}
  bool ok() const { return static_cast<bool>(out_); }
  Status finish(const std::string& name) {
    flush();
    out_.flush();
    if (!out_)
      return Status::error(ErrorCode::kIoError, cat("'", name, "': write failed (disk full?)"));
    return ok_status();
  }

  // One window: exactly `frames` frames.
  void add(const Sequence& s) {
    std::vector<float> rot(static_cast<size_t>(frames_) * body::kNumJoints * 9);
    std::vector<float> trans(static_cast<size_t>(frames_) * 3);
    for (int f = 0; f < frames_; ++f) {
      const body::Pose& pose = s.frames[static_cast<size_t>(f)];
      for (int j = 0; j < body::kNumJoints; ++j) {
        const Eigen::Matrix3f r = axis_angle_to_matrix<float>(pose.axis_angle[j]);
        float* dst = &rot[(static_cast<size_t>(f) * body::kNumJoints + j) * 9];
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b) dst[a * 3 + b] = r(a, b);
      }
      for (int k = 0; k < 3; ++k) trans[static_cast<size_t>(f) * 3 + k] = pose.translation[k];
    }
    rotations_.push_back(torch::from_blob(rot.data(), {frames_, body::kNumJoints, 3, 3}).clone());
    translations_.push_back(torch::from_blob(trans.data(), {frames_, 3}).clone());
    if (static_cast<int>(rotations_.size()) >= kEncodeBatch) flush();
  }

  // Encodes and writes what is pending; returns the features of the batch for statistics.
  void flush() {
    if (rotations_.empty()) return;
    torch::InferenceMode inference;
    motion::WorldMotion m{torch::stack(translations_), torch::stack(rotations_)};
    const at::Tensor features = motion::encode(body_, m).features.contiguous();
    out_.write(reinterpret_cast<const char*>(features.data_ptr<float>()),
               static_cast<std::streamsize>(features.numel() * sizeof(float)));
    if (fit_ != nullptr) fit_->add(features);
    windows_ += features.size(0);
    rotations_.clear();
    translations_.clear();
  }

  void fit_into(motion::NormalizerFit* fit) { fit_ = fit; }
  int64_t windows() const { return windows_; }

 private:
  std::ofstream out_;
  const body::TorchBody& body_;
  int frames_;
  std::vector<at::Tensor> rotations_, translations_;
  motion::NormalizerFit* fit_ = nullptr;
  int64_t windows_ = 0;
};

// What the stages of prepare_dataset share.
struct Preparing {
  const PrepareParams& params;
  std::shared_ptr<const body::BodyModel> model;
  RetargetParams retarget;
  PrepareReport* report;
  std::vector<Source>* sources;
  std::ofstream* source_files;  // every file that went into the dataset, hands first
  std::function<void(const std::string&)> say;
};

// 1. Hands, all in right-hand form, forwards and backwards.
Result<std::vector<HandClip>> read_hands(Preparing& c) {
  const PrepareParams& params = c.params;
  PrepareReport& report = *c.report;
  std::vector<HandClip> pool;
  for (const std::string& path : params.hand_paths) {
    Source source{path, "hands", {}, 0};
    std::string first_member, licence;
    const std::string_view suffixes[] = {".bvh", "LICENSE", "LICENSE.txt", "LICENSE.md"};
    FUSION_ASSIGN_OR_RETURN(std::vector<std::string> members, list_source_files(path, suffixes));
    std::erase_if(members, [](const std::string& m) {
      Side side;
      return !hand_file_side(fs::path(m).filename().string(), &side);  // object trajectories
    });
    const std::set<std::string> chosen = to_set(spread_evenly(members, params.limit));
    FUSION_RETURN_IF_ERROR(for_each_source_file(path, suffixes, [&](SourceFile&& f) {
      const std::string name = lower(fs::path(f.member).filename().string());
      if (name.starts_with("license")) {
        licence = f.content;
        return ok_status();
      }
      Side side = Side::kRight;
      if (!chosen.count(f.member) || !hand_file_side(name, &side)) return ok_status();
      if (first_member.empty()) first_member = f.member;
      auto bvh = BvhMotion::parse(f.content, f.display);
      if (!bvh.ok()) return note_failure(&report, bvh.status().message()), ok_status();
      auto r = Retargeter::hand(*bvh, side, c.model, c.retarget, f.display);
      if (!r.ok()) return note_failure(&report, r.status().message()), ok_status();
      HandClip clip =
          r->hand_clip(fs::path(f.member).parent_path().string() + "/" + name, f.display);
      if (clip.side == Side::kLeft) clip = mirrored(clip);
      *c.source_files << f.display << "\n";
      pool.push_back(time_reversed(clip));
      pool.push_back(std::move(clip));
      ++source.files;
      ++report.hand_files;
      return ok_status();
    }));
    source.info = identify_source(first_member, licence);
    c.sources->push_back(source);
    c.say(cat("hands: ", path, ": ", source.files, " files"));
  }
  report.hand_clips = static_cast<int>(pool.size());
  if (pool.empty()) {
    return Status::error(ErrorCode::kNotFound,
                         "prepare: no hand clips read (expected *Hand*.bvh files in --hands)");
  }

  return pool;
}

// 2. Bodies.
Result<std::vector<Sequence>> read_bodies(Preparing& c) {
  const PrepareParams& params = c.params;
  PrepareReport& report = *c.report;
  const std::shared_ptr<const body::BodyModel>& model = c.model;
  std::error_code ec;
  std::vector<Sequence> bodies;
  for (const std::string& path : params.body_paths) {
    Source source{path, "body", {}, 0};
    std::string first_member, licence;
    const std::string_view suffixes[] = {".bvh", ".npz", "LICENSE", "LICENSE.txt", "LICENSE.md"};
    FUSION_ASSIGN_OR_RETURN(std::vector<std::string> members, list_source_files(path, suffixes));
    std::erase_if(members, [&](const std::string& m) {
      const std::string name = fs::path(m).filename().string();
      auto named = [&](const std::vector<std::string>& patterns) {
        return std::any_of(patterns.begin(), patterns.end(),
                           [&](const std::string& p) { return name.find(p) != std::string::npos; });
      };
      return lower(name).starts_with("license") || named(params.exclude) ||
             (!params.only.empty() && !named(params.only));
    });
    // --limit takes an even spread, so a quick run still sees every kind of take.
    const std::set<std::string> chosen = to_set(spread_evenly(members, params.limit));
    FUSION_RETURN_IF_ERROR(for_each_source_file(path, suffixes, [&](SourceFile&& f) {
      const std::string name = fs::path(f.member).filename().string();
      if (lower(name).starts_with("license")) {
        licence = f.content;
        return ok_status();
      }
      if (!chosen.count(f.member)) return ok_status();
      if (first_member.empty()) first_member = f.member;
      Result<Sequence> seq = Status::error(ErrorCode::kInternal, "unread");
      if (lower(name).ends_with(".npz")) {
        // The npz reader takes a path: archive members go through a temporary file.
        std::string file = f.display;
        const bool temporary = !fs::exists(file);
        if (temporary) {
          file = (fs::path(params.out_dir) / "member.tmp.npz").string();
          std::ofstream(file, std::ios::binary) << f.content;
        }
        AmassOptions amass;
        amass.fps = params.fps;
        amass.pelvis_rest_m = model->rest_positions()[body::kPelvis];
        seq = read_amass(file, amass);
        if (temporary) fs::remove(file, ec);
        if (seq.ok()) seq->source = f.display;
      } else {
        auto bvh = BvhMotion::parse(f.content, f.display);
        if (!bvh.ok()) return note_failure(&report, bvh.status().message()), ok_status();
        auto map = params.joint_map.empty() ? guess_joint_map(*bvh, f.display)
                                            : load_joint_map(params.joint_map, *bvh, f.display);
        if (!map.ok()) return note_failure(&report, map.status().message()), ok_status();
        auto r = Retargeter::body(*bvh, *map, model, c.retarget, f.display);
        if (!r.ok()) return note_failure(&report, r.status().message()), ok_status();
        seq = r->sequence(fs::path(name).stem().string(), f.display);
      }
      if (!seq.ok()) return note_failure(&report, seq.status().message()), ok_status();
      *c.source_files << f.display << "\n";
      bodies.push_back(std::move(*seq));
      ++source.files;
      ++report.body_files;
      if (report.body_files % 250 == 0) c.say(cat("bodies: ", report.body_files, " read"));
      return ok_status();
    }));
    source.info = identify_source(first_member, licence);
    c.sources->push_back(source);
    c.say(cat("bodies: ", path, ": ", source.files, " files"));
  }
  if (bodies.empty()) return Status::error(ErrorCode::kNotFound, "prepare: no body clips read");

  return bodies;
}

// 3. Split by take: each take's split (0 train, 1 val, 2 test), the lists written.
std::map<std::string, int> split_takes(Preparing& c, const std::vector<Sequence>& bodies,
                                       int split_all, std::mt19937_64& rng) {
  const PrepareParams& params = c.params;
  PrepareReport& report = *c.report;
  std::vector<std::string> takes;
  for (const auto& b : bodies) takes.push_back(b.name);
  std::sort(takes.begin(), takes.end());
  takes.erase(std::unique(takes.begin(), takes.end()), takes.end());
  std::vector<std::string> shuffled = takes;
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  std::map<std::string, int> split_of;
  const auto count_of = [&](double fraction) {
    if (fraction <= 0) return size_t{0};
    return std::max<size_t>(shuffled.size() >= 3 ? 1 : 0,
                            static_cast<size_t>(std::llround(fraction * shuffled.size())));
  };
  const size_t n_val = count_of(params.val_fraction), n_test = count_of(params.test_fraction);
  for (size_t i = 0; i < shuffled.size(); ++i) {
    int s = i < n_val ? 1 : i < n_val + n_test ? 2 : 0;
    if (split_all >= 0) s = split_all;
    split_of[shuffled[i]] = s;
  }
  for (int s = 0; s < 3; ++s) {
    std::ofstream list(fs::path(params.out_dir) / "splits" / cat(kSplitNames[s], ".txt"));
    for (const auto& t : takes)
      if (split_of[t] == s) {
        list << t << "\n";
        ++report.splits[s].takes;
      }
  }

  return split_of;
}

// The pelvis's mean speed along the floor over a clip, m/s.
double floor_speed_m_s(const Sequence& s) {
  double path = 0;
  for (size_t f = 1; f < s.frames.size(); ++f) {
    const Eigen::Vector3f d = s.frames[f].translation - s.frames[f - 1].translation;
    path += std::hypot(static_cast<double>(d.x()), static_cast<double>(d.z()));
  }
  return s.frames.size() < 2 ? 0 : path * s.fps / static_cast<double>(s.frames.size() - 1);
}

// A training window where the person stands, and its windows.csv row (from the take on).
struct StandingWindow {
  Sequence window;
  std::string row;
};

// arm_swaps' composites of `standing` (prepare.h), each given to `add` with its windows.csv row:
// the target's row with the arm and the donor's row in the last column. Draws come from their
// own generator, so that the splits' hand merges are the same with and without composites.
void compose_arms(const PrepareParams& params, const std::vector<StandingWindow>& standing,
                  const PenetrationTest& penetration, PrepareReport* report,
                  const std::function<void(const Sequence&, const std::string&)>& add) {
  report->standing_windows += static_cast<int>(standing.size());
  if (params.arm_swaps <= 0 || standing.size() < 2) return;
  std::mt19937_64 rng(params.seed ^ 0x6172'6d73'7761'7073ull);  // "armswaps"
  std::uniform_int_distribution<size_t> pick(0, standing.size() - 1);
  const auto count =
      static_cast<int64_t>(std::llround(params.arm_swaps * static_cast<double>(standing.size())));
  for (int64_t i = 0; i < count; ++i) {
    const StandingWindow& target = standing[pick(rng)];
    const Side side = rng() % 2 == 0 ? Side::kLeft : Side::kRight;
    const std::vector<float> baseline =
        penetration.depths(target.window, params.merge.check_stride);
    bool added = false;
    for (int draw = 0; draw < std::max(params.merge.max_draws, 1) && !added; ++draw) {
      const StandingWindow& donor = standing[pick(rng)];
      if (&donor == &target) continue;
      const Sequence composite = compose_arm(target.window, donor.window, side);
      const PenetrationTest::Result check = penetration.check(
          composite, baseline, params.merge.tolerance_m, params.merge.check_stride);
      if (check.frames > 0) continue;
      // The donor's row, its commas as semicolons, in the one column.
      std::string from = donor.row;
      std::replace(from.begin(), from.end(), ',', ';');
      add(composite, cat(target.row, ",", side == Side::kLeft ? "left" : "right", " arm: ", from));
      added = true;
    }
    (added ? report->composites : report->composites_dropped) += 1;
  }
}

// 4-6. One split: mirror, merge hands, cut windows, encode; training windows feed `fit`.
Status write_split(Preparing& c, int s, const std::vector<Sequence>& bodies,
                   const std::vector<HandClip>& pool, std::map<std::string, int>& split_of,
                   const body::TorchBody& torch_body, const PenetrationTest& penetration,
                   std::mt19937_64& rng, motion::NormalizerFit* fit, json* split_json) {
  const PrepareParams& params = c.params;
  PrepareReport& report = *c.report;
  const std::string name(kSplitNames[s]);
  SplitWriter writer((fs::path(params.out_dir) / (name + ".f32")).string(), torch_body,
                     params.window);
  if (!writer.ok())
    return Status::error(ErrorCode::kIoError,
                         cat("'", params.out_dir, "': cannot write ", name, ".f32"));
  if (s == 0) writer.fit_into(fit);
  std::ofstream csv(fs::path(params.out_dir) / (name + "_windows.csv"));
  csv << "window,take,mirrored,start,padded,right_hand,right_start,left_hand,left_start,arm_from\n";
  auto& counts = report.splits[s];
  int64_t window_index = 0;
  int64_t next_report = 1000;
  std::vector<StandingWindow> standing;  // training windows arm_swaps composes
  // Partial windows (training split only), written after every full one: their frames and rows.
  std::vector<std::pair<Sequence, std::string>> partial;
  std::vector<std::array<int, 2>> partial_frames;
  const bool keep_partial = s == 0 && params.partial_windows;
  std::mt19937_64 partial_rng(params.seed ^ 0x7061'7274'6961'6c73ull);  // "partials"
  for (const Sequence& body : bodies) {
    if (split_of[body.name] != s) continue;
    for (const bool mirror : {false, true}) {
      if (mirror && !params.mirror) continue;
      const Sequence clip = mirror ? mirrored(body) : body;
      const std::vector<Window> windows = cut(clip, 0, params, keep_partial);
      if (windows.empty()) {
        ++report.dropped_short;
        continue;
      }
      ++counts.clips;
      counts.frames += clip.num_frames();
      // Hands are merged per window, as the reference curation does: each window draws its
      // own clips, and a rejection costs one window's draw, not a whole take's.
      for (const Window& w : windows) {
        Sequence window = window_of(clip, w.start, params.window);
        MergeOutcome merge;
        if (!clip.has_hands) {
          // The partial windows draw from their own generator: the full ones' hands are those
          // of a dataset prepared without them.
          merge = merge_random_hands(window, pool, penetration, params.merge,
                                     w.partial ? partial_rng : rng);
          window = std::move(merge.sequence);
          report.merges_rejected += merge.rejected;
          (merge.forced ? report.merges_forced : report.merges_accepted) += 1;
        }
        const auto hand = [&](int i) {
          return i >= 0 ? pool[static_cast<size_t>(i)].name : std::string("captured");
        };
        std::string row = cat(body.name, ",", mirror ? 1 : 0, ",", w.start, ",", w.padded, ",",
                              hand(merge.right_clip), ",", merge.right_start, ",",
                              hand(merge.left_clip), ",", merge.left_start);
        if (w.partial) {
          // The last frame is left out too: its contacts see the held frame after it as still.
          partial_frames.push_back({0, params.window - w.padded - 1});
          partial.emplace_back(std::move(window), std::move(row));
          continue;
        }
        writer.add(window);
        counts.padded_windows += w.padded > 0 ? 1 : 0;
        csv << window_index++ << "," << row << ",\n";
        if (s == 0 && params.arm_swaps > 0 && floor_speed_m_s(window) < params.standing_speed_m_s)
          standing.push_back({std::move(window), std::move(row)});
      }
    }
    if (counts.clips >= next_report) {
      c.say(cat(name, ": ", counts.clips, " clips"));
      next_report += 1000;
    }
  }
  compose_arms(params, standing, penetration, &report,
               [&](const Sequence& w, const std::string& row) {
                 writer.add(w);
                 csv << window_index++ << "," << row << "\n";
               });
  // Partial windows stay out of the normalisation: a model trained before them keeps its own.
  writer.flush();
  writer.fit_into(nullptr);
  const int64_t full_windows = writer.windows();
  for (auto& [window, row] : partial) {
    writer.add(window);
    csv << window_index++ << "," << row << ",\n";
  }
  FUSION_RETURN_IF_ERROR(writer.finish((fs::path(params.out_dir) / (name + ".f32")).string()));
  counts.windows = full_windows;
  counts.partial_windows = static_cast<int64_t>(partial.size());
  c.say(cat(name, ": ", counts.takes, " takes, ", counts.clips, " clips, ", counts.windows,
            " windows"));
  (*split_json)[name] = {{"file", name + ".f32"},
                         {"windows_csv", name + "_windows.csv"},
                         {"takes_file", "splits/" + name + ".txt"},
                         {"takes", counts.takes},
                         {"clips", counts.clips},
                         {"windows", counts.windows},
                         {"clip_frames", counts.frames},
                         {"window_frames", counts.windows * params.window},
                         {"padded_windows", counts.padded_windows}};
  if (!partial.empty()) (*split_json)[name]["partial"] = partial_frames;
  return ok_status();
}

}  // namespace

Result<PrepareReport> prepare_dataset(const PrepareParams& params,
                                      std::shared_ptr<const body::BodyModel> model) {
  const auto t0 = std::chrono::steady_clock::now();
  auto say = [&](const std::string& line) {
    if (params.progress) params.progress(line);
  };
  if (params.body_paths.empty())
    return Status::error(ErrorCode::kInvalidArgument, "prepare: no --body source given");
  if (params.hand_paths.empty())
    return Status::error(ErrorCode::kInvalidArgument, "prepare: no --hands source given");
  if (params.window < 2 || params.stride < 1)
    return Status::error(ErrorCode::kInvalidArgument, "prepare: window must be >= 2, stride >= 1");
  int split_all = -1;
  if (!params.split_all.empty()) {
    for (int s = 0; s < 3; ++s)
      if (params.split_all == kSplitNames[s]) split_all = s;
    if (split_all < 0)
      return Status::error(
          ErrorCode::kInvalidArgument,
          cat("prepare: --split-all '", params.split_all, "': expected train, val or test"));
  }
  std::error_code ec;
  fs::create_directories(fs::path(params.out_dir) / "splits", ec);
  if (ec) return Status::error(ErrorCode::kIoError, cat("'", params.out_dir, "': ", ec.message()));

  PrepareReport report;
  std::vector<Source> sources;
  // Every file that went into the dataset, hands first.
  std::ofstream source_files(fs::path(params.out_dir) / "source_files.txt");
  RetargetParams retarget;
  retarget.fps = params.fps;

  Preparing c{params, model, retarget, &report, &sources, &source_files, say};
  FUSION_ASSIGN_OR_RETURN(const std::vector<HandClip> pool, read_hands(c));
  FUSION_ASSIGN_OR_RETURN(const std::vector<Sequence> bodies, read_bodies(c));
  std::mt19937_64 rng(params.seed);
  std::map<std::string, int> split_of = split_takes(c, bodies, split_all, rng);

  // 4-6. Per split: mirror, merge hands, cut windows, encode.
  const body::TorchBody torch_body(*model);
  const PenetrationTest penetration(model);
  motion::NormalizerFit fit(motion::kFeatureDim);
  json split_json = json::object();
  for (int s = 0; s < 3; ++s)
    FUSION_RETURN_IF_ERROR(
        write_split(c, s, bodies, pool, split_of, torch_body, penetration, rng, &fit, &split_json));
  if (fit.count() > 0) {
    FUSION_ASSIGN_OR_RETURN(const motion::Normalizer normalizer, fit.finish());
    FUSION_RETURN_IF_ERROR(
        normalizer.save((fs::path(params.out_dir) / "normalization.npz").string()));
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  json source_json = json::array();
  for (const Source& src : sources) {
    source_json.push_back({{"path", src.path},
                           {"kind", src.kind},
                           {"files", src.files},
                           {"dataset", src.info.dataset},
                           {"licence", src.info.licence}});
  }
  const motion::FeatureParams features;
  json header = {
      {"format", "fusion-dataset"},
      {"version", kDatasetFormatVersion},
      {"created_by", "fusion-data prepare"},
      {"window",
       {{"frames", params.window},
        {"fps", params.fps},
        {"feature_dim", motion::kFeatureDim},
        {"dtype", "float32"},
        {"layout", "C order (windows, frames, feature_dim), little-endian, raw (not normalised)"},
        {"stride", params.stride},
        {"min_frames", params.min_frames},
        {"pad_speed_m_s", params.pad_speed_m_s}}},
      {"splits", split_json},
      {"normalization", fit.count() > 0 ? json("normalization.npz") : json(nullptr)},
      {"split",
       {{"by", "take"},
        {"val_fraction", params.val_fraction},
        {"test_fraction", params.test_fraction},
        {"all_in", params.split_all.empty() ? json(nullptr) : json(params.split_all)}}},
      {"curation",
       {{"mirror", params.mirror},
        {"hand_clips", report.hand_clips},
        {"hand_files", report.hand_files},
        {"merges_accepted", report.merges_accepted},
        {"merges_rejected_draws", report.merges_rejected},
        {"merges_forced", report.merges_forced},
        {"penetration_tolerance_m", params.merge.tolerance_m},
        {"max_draws", params.merge.max_draws},
        {"arm_swaps", params.arm_swaps},
        {"standing_speed_m_s", params.standing_speed_m_s},
        {"standing_training_windows", report.standing_windows},
        {"composites", report.composites},
        {"composites_dropped", report.composites_dropped},
        {"dropped_short_clips", report.dropped_short}}},
      {"contacts",
       {{"floor_height_m", features.floor_height_m},
        {"speed_m_per_frame", features.contact_speed_m},
        {"ankle_height_m", features.ankle_contact_height_m},
        {"foot_height_m", features.foot_contact_height_m}}},
      {"sources", source_json},
      {"source_files", "source_files.txt"},
      {"body_files", report.body_files},
      {"failed_files", report.failed_files},
      {"failures", report.failures},
      {"seed", params.seed},
      {"limit", params.limit},
      {"exclude", params.exclude},
      {"only", params.only},
      {"joint_map", params.joint_map.empty() ? json(nullptr) : json(params.joint_map)},
      {"seconds", report.seconds},
  };
  std::ofstream(fs::path(params.out_dir) / "dataset.json") << header.dump(2) << "\n";
  return report;
}

}  // namespace fusion::data
