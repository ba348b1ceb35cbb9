// fusion-data: preparing datasets and converting motion files.
//
//   fusion-data prepare --body PATH... --hands PATH... --out DIR [--limit N] [--seed S]
//                       [--split-all train|val|test] [--window N] [--stride N] [--no-mirror]
//                       [--arm-swaps F] [--no-partial]
//                       [--joint-map FILE] [--exclude NAME...] [--only NAME...]
//   fusion-data convert IN --out OUT [--joint-map FILE] [--fps F] [--session ID] [--up y|z]
//   fusion-data fidelity FILE... [--joint-map FILE] [--up y|z]
//   fusion-data feet DIR|FILE... [--joint-map FILE] [--up y|z]
//   fusion-data render IN --out FILE.svg [--frames A,B,...] [--hands HAND.bvh] [--joint-map FILE]
//
// PATH: a folder or a .tar.xz of .bvh (or AMASS-style .npz) files. IN: .bvh, .npz or a recording
// of a session's poses (.fsnrec, from fusion-serve --record-dir or fusion-replay --record; the
// session named by --session, else the first). OUT: .bvh or .npz.
#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "body/kinematics_torch.h"
#include "core/flags.h"
#include "core/strings.h"
#include "data/amass.h"
#include "data/bvh.h"
#include "data/bvh_export.h"
#include "data/curation.h"
#include "data/joint_map.h"
#include "data/motion_file.h"
#include "data/prepare.h"
#include "data/retarget.h"
#include "motion/metrics.h"
#if !FUSION_NO_RECORDINGS
#include "protocol/record.h"
#endif
#include "stick_figure.h"

namespace fs = std::filesystem;
using namespace fusion;
using namespace fusion::data;

namespace {

constexpr const char* kSynopsis[] = {
    "prepare --body PATH... --hands PATH... --out DIR [flags]",
    "convert IN --out OUT [--joint-map FILE] [--fps F] [--up y|z] [--session ID]",
    "fidelity FILE... [--joint-map FILE] [--up y|z]",
    "feet DIR|FILE... [--joint-map FILE] [--up y|z]",
    "render IN --out FILE.svg [--frames A,B,...] [--hands HAND.bvh] [--joint-map FILE]",
    "(PATH: a folder or .tar.xz of .bvh / AMASS-style .npz files; IN, OUT: .bvh, .npz or, to",
    " convert, a .fsnrec recording)"};
constexpr Flag kFlags[] = {
    {"--body", "PATH", "prepare: body captures", false, true},
    {"--hands", "PATH", "prepare: hand captures; render: a hand BVH to draw", false, true},
    {"--out", "DIR|FILE", "where the result goes"},
    {"--limit", "N", "prepare: at most this many body takes"},
    {"--seed", "S", "prepare: of the split and the hand draws"},
    {"--split-all", "train|val|test", "prepare: every window to this split"},
    {"--window", "N", "prepare: frames a window (default 120)"},
    {"--stride", "N", "prepare: frames between windows"},
    {"--no-mirror", nullptr, "prepare: no mirrored copies"},
    {"--no-partial", nullptr,
     "prepare: drop short clips that move at an end (else partial training windows)"},
    {"--arm-swaps", "F",
     "prepare: F composite training windows for each standing one, an arm from another"},
    {"--joint-map", "FILE", "a JSON joint map for a skeleton not recognised"},
    {"--exclude", "NAME", "prepare: leave out body files whose name contains one", false, true},
    {"--only", "NAME", "prepare: read only body files whose name contains one", false, true},
    {"--fps", "F", "convert: the frame rate written"},
    {"--up", "y|z", "the files' up axis (default: detected)"},
    {"--frames", "A,B,...", "render: the frames drawn"},
    {"--session", "ID", "convert: the session of a recording"},
};

Result<long> to_long(const std::string& flag, const std::string& text) {
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0')
    return Status::error(ErrorCode::kInvalidArgument,
                         cat(flag, ": '", text, "' is not an integer"));
  return v;
}

std::string lower_ext(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

// The tool's flags as the motion file's options.
Result<MotionFileOptions> motion_options(const Flags& a, double fps) {
  MotionFileOptions o;
  o.joint_map = a.get("--joint-map");
  o.fps = fps;
  FUSION_ASSIGN_OR_RETURN(o.up, parse_up_axis(a.get("--up", "detect"), "--up"));
  return o;
}

Status run_prepare(const Flags& a) {
  if (!a.positional().empty())
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("prepare: unexpected argument '", a.positional().front(), "'"));
  PrepareParams p;
  if (a.has("--body")) p.body_paths = a.all("--body");
  if (a.has("--hands")) p.hand_paths = a.all("--hands");
  if (a.has("--exclude")) p.exclude = a.all("--exclude");
  if (a.has("--only")) p.only = a.all("--only");
  p.out_dir = a.get("--out");
  if (p.out_dir.empty())
    return Status::error(ErrorCode::kInvalidArgument, "prepare: --out DIR is required");
  p.joint_map = a.get("--joint-map");
  p.split_all = a.get("--split-all");
  p.mirror = !a.has("--no-mirror");
  p.partial_windows = !a.has("--no-partial");
  FUSION_ASSIGN_OR_RETURN(p.arm_swaps, a.number("--arm-swaps", p.arm_swaps));
  auto integer = [&](const char* flag, long fallback) -> Result<long> {
    return a.has(flag) ? to_long(flag, a.get(flag)) : Result<long>(fallback);
  };
  FUSION_ASSIGN_OR_RETURN(const long limit, integer("--limit", p.limit));
  FUSION_ASSIGN_OR_RETURN(const long seed, integer("--seed", static_cast<long>(p.seed)));
  FUSION_ASSIGN_OR_RETURN(const long window, integer("--window", p.window));
  FUSION_ASSIGN_OR_RETURN(const long stride, integer("--stride", p.stride));
  p.limit = static_cast<int>(limit);
  p.seed = static_cast<uint64_t>(seed);
  p.window = static_cast<int>(window);
  p.stride = static_cast<int>(stride);
  p.progress = [](const std::string& line) { std::fprintf(stderr, "prepare: %s\n", line.c_str()); };
  FUSION_ASSIGN_OR_RETURN(const PrepareReport r,
                          prepare_dataset(p, body::BodyModel::default_body()));
  std::printf("prepared %s in %.1f s\n", p.out_dir.c_str(), r.seconds);
  std::printf("  body files %d, hand files %d (%d clips with time reversal), failed %d\n",
              r.body_files, r.hand_files, r.hand_clips, r.failed_files);
  for (const auto& f : r.failures) std::printf("    %s\n", f.c_str());
  static constexpr const char* kNames[] = {"train", "val", "test"};
  for (int s = 0; s < 3; ++s) {
    const auto& c = r.splits[s];
    std::printf(
        "  %-5s takes %5lld clips %5lld windows %6lld (padded %lld) partial %lld clip frames "
        "%lld\n",
        kNames[s], static_cast<long long>(c.takes), static_cast<long long>(c.clips),
        static_cast<long long>(c.windows), static_cast<long long>(c.padded_windows),
        static_cast<long long>(c.partial_windows), static_cast<long long>(c.frames));
  }
  std::printf("  merges accepted %d, draws rejected %d, forced %d; short clips dropped %d\n",
              r.merges_accepted, r.merges_rejected, r.merges_forced, r.dropped_short);
  if (p.arm_swaps > 0)
    std::printf(
        "  composites %d for %d standing training windows, %d dropped (every draw penetrated)\n",
        r.composites, r.standing_windows, r.composites_dropped);
  return ok_status();
}

// The pose frames of one session in a recording, sampled at `fps` (each output frame takes the
// newest pose at or before its time).
Result<Sequence> sequence_from_recording(const std::string& path, std::string session, double fps) {
#if FUSION_NO_RECORDINGS
  // The device machine's build has no protocol module (tools/device).
  (void)session;
  (void)fps;
  return Status::error(ErrorCode::kUnsupported,
                       cat("'", path, "': this build (FUSION_TRAINER_ONLY) reads no recordings"));
#else
  FUSION_ASSIGN_OR_RETURN(const auto records, protocol::read_recording(path));
  std::vector<const protocol::PoseFrame*> poses;
  std::set<std::string> others;
  for (const auto& r : records) {
    const auto* p = std::get_if<protocol::PoseFrame>(&r.message);
    if (p == nullptr) continue;
    if (session.empty()) session = p->session;
    if (p->session == session)
      poses.push_back(p);
    else
      others.insert(p->session);
  }
  if (poses.empty())
    return Status::error(ErrorCode::kNotFound,
                         cat("'", path, "': no poses", session.empty() ? "" : " of session '",
                             session, session.empty() ? "" : "'"));
  if (!others.empty())
    std::fprintf(stderr, "fusion-data: '%s' also holds %zu other sessions (--session picks one)\n",
                 path.c_str(), others.size());
  Sequence seq;
  seq.name = fs::path(path).stem().string();
  seq.source = path;
  seq.fps = fps;
  seq.has_hands = true;
  const uint64_t t0 = poses.front()->timestamp_us, t1 = poses.back()->timestamp_us;
  size_t i = 0;
  for (int f = 0; t0 + static_cast<uint64_t>(std::llround(f * 1e6 / fps)) <= t1; ++f) {
    const uint64_t t = t0 + static_cast<uint64_t>(std::llround(f * 1e6 / fps));
    while (i + 1 < poses.size() && poses[i + 1]->timestamp_us <= t) ++i;
    const protocol::PoseFrame& p = *poses[i];
    body::Pose pose;
    pose.translation = p.translation;
    pose.axis_angle = protocol::joint_axis_angles(p);
    seq.frames.push_back(pose);
  }
  return seq;
#endif
}

Status run_convert(const Flags& a) {
  if (a.positional().size() != 1 || a.get("--out").empty())
    return Status::error(ErrorCode::kInvalidArgument, "convert: expected IN --out OUT");
  const std::string in = a.positional()[0], out = a.get("--out");
  double fps = 30;
  FUSION_ASSIGN_OR_RETURN(fps, a.positive_number("--fps", fps));
  FUSION_ASSIGN_OR_RETURN(const MotionFileOptions options, motion_options(a, fps));
  auto model = body::BodyModel::default_body();
  FUSION_ASSIGN_OR_RETURN(const Sequence seq,
                          lower_ext(in) == ".fsnrec"
                              ? sequence_from_recording(in, a.get("--session"), fps)
                              : load_motion(in, model, options));
  if (lower_ext(out) == ".npz") {
    FUSION_RETURN_IF_ERROR(write_amass(seq, out));
  } else if (lower_ext(out) == ".bvh") {
    FUSION_RETURN_IF_ERROR(write_smplx_bvh(seq, *model, out));
  } else {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("'", out, "': expected a .bvh or .npz output"));
  }
  std::printf("%s -> %s: %d frames at %g fps\n", in.c_str(), out.c_str(), seq.num_frames(),
              seq.fps);
  return ok_status();
}

Status run_fidelity(const Flags& a) {
  if (a.positional().empty())
    return Status::error(ErrorCode::kInvalidArgument, "fidelity: expected FILE...");
  auto model = body::BodyModel::default_body();
  std::map<std::string, std::pair<double, double>> sums;  // group -> (sum of means, max)
  std::map<std::string, int> counts;
  RetargetParams params;
  params.fps = 0;
  FUSION_ASSIGN_OR_RETURN(params.up, parse_up_axis(a.get("--up", "detect"), "--up"));
  std::printf("  %-28s %-14s %9s %7s %7s %9s\n", "file", "naming", "units (m)", "fps", "frames",
              "mean (cm)");
  for (const std::string& path : a.positional()) {
    FUSION_ASSIGN_OR_RETURN(const BvhMotion bvh, BvhMotion::read(path));
    Result<Retargeter> r = Status::error(ErrorCode::kInternal, "");
    Side side = Side::kRight;
    std::string naming = "manipnet-hand";
    if (hand_file_side(fs::path(path).filename().string(), &side)) {
      r = Retargeter::hand(bvh, side, model, params, path);
    } else {
      FUSION_ASSIGN_OR_RETURN(const JointMap map,
                              a.get("--joint-map").empty()
                                  ? guess_joint_map(bvh, path)
                                  : load_joint_map(a.get("--joint-map"), bvh, path));
      naming = map.naming;
      r = Retargeter::body(bvh, map, model, params, path);
    }
    FUSION_RETURN_IF_ERROR(r.status());
    const RetargetFidelity f = r->fidelity();
    // One line per file: the layout it was read as and how well the body follows it.
    std::printf("  %-28s %-14s %9.4f %7.1f %7d %9.3f\n",
                fs::path(path).filename().string().substr(0, 28).c_str(), naming.c_str(),
                r->units_m(), 1 / bvh.frame_time_s(), bvh.num_frames(), 100 * f.mean_m);
    for (const auto& g : f.groups) {
      auto& s = sums[g.name];
      s.first += g.mean_m;
      s.second = std::max(s.second, g.max_m);
      ++counts[g.name];
    }
  }
  std::printf("retargeting fidelity over %zu files (joint position error, cm)\n",
              a.positional().size());
  std::printf("  %-16s %10s %10s\n", "group", "mean", "max");
  for (const auto& [name, s] : sums)
    std::printf("  %-16s %10.3f %10.3f\n", name.c_str(), 100 * s.first / counts[name],
                100 * s.second);
  return ok_status();
}

// How the feet of motion files move, per folder (its .bvh files; the tools write an .npz of the
// same motion beside each) or file: the skating ratio (motion::skating_ratio), the share of foot
// steps low enough for it to look at, and the feet's and the pelvis's speed along the floor. A low
// skating ratio is feet that stay put only when the feet are low: feet that float above the
// metric's 5 cm slide unseen.
Status run_feet(const Flags& a) {
  if (a.positional().empty())
    return Status::error(ErrorCode::kInvalidArgument, "feet: expected DIR|FILE...");
  auto model = body::BodyModel::default_body();
  MotionFileOptions options;
  options.joint_map = a.get("--joint-map");
  options.fps = 0;  // the file's own rate: speeds are per second
  FUSION_ASSIGN_OR_RETURN(options.up, parse_up_axis(a.get("--up", "detect"), "--up"));
  constexpr int kFeet[] = {body::kLeftFoot, body::kRightFoot};
  for (const std::string& where : a.positional()) {
    std::vector<std::string> files;
    if (fs::is_directory(where)) {
      for (const auto& e : fs::directory_iterator(where))
        if (e.path().extension() == ".bvh") files.push_back(e.path().string());
      std::sort(files.begin(), files.end());
    } else {
      files.push_back(where);
    }
    double skating_steps = 0, seconds = 0, pelvis_m = 0, feet_m = 0;
    int64_t steps = 0, low = 0;
    for (const std::string& path : files) {
      FUSION_ASSIGN_OR_RETURN(const Sequence seq, load_motion(path, model, options));
      const int n = seq.num_frames();
      if (n < 2) continue;
      const at::Tensor positions = body::keypoint_tensor(*model, seq.frames);
      auto p = positions.accessor<float, 3>();
      const auto along_floor = [&](int t, int k) {
        return std::hypot(p[t][k][0] - p[t - 1][k][0], p[t][k][2] - p[t - 1][k][2]);
      };
      for (int t = 1; t < n; ++t) {
        pelvis_m += along_floor(t, body::kPelvis);
        for (int foot : kFeet) {
          feet_m += along_floor(t, foot) / 2;
          low += p[t - 1][foot][1] < motion::kFootLowM && p[t][foot][1] < motion::kFootLowM;
        }
      }
      skating_steps += motion::skating_ratio(positions, seq.fps) * (n - 1);
      steps += n - 1;
      seconds += (n - 1) / seq.fps;
    }
    if (steps == 0) {
      std::printf("%s: no motion files of two frames or more\n", where.c_str());
      continue;
    }
    std::printf(
        "%s: %zu files, %lld steps; skating %.1f%%, feet below 5 cm on %.0f%% of foot steps; "
        "along the floor the pelvis %.1f cm/s, the feet %.1f cm/s\n",
        where.c_str(), files.size(), static_cast<long long>(steps), 100 * skating_steps / steps,
        100.0 * static_cast<double>(low) / static_cast<double>(2 * steps), 100 * pelvis_m / seconds,
        100 * feet_m / seconds);
  }
  return ok_status();
}

Status run_render(const Flags& a) {
  if (a.positional().size() != 1 || a.get("--out").empty())
    return Status::error(ErrorCode::kInvalidArgument, "render: expected IN --out FILE.svg");
  auto model = body::BodyModel::default_body();
  MotionFileOptions options;
  options.joint_map = a.get("--joint-map");
  FUSION_ASSIGN_OR_RETURN(Sequence seq, load_motion(a.positional()[0], model, options));
  std::string title = a.positional()[0];
  if (a.has("--hands")) {
    // Fingers from a hand capture, merged as the curation merges them: the right hand from the
    // clip, the left from its mirror image, half a clip later.
    const std::string hand_path = a.get("--hands");
    Side side = Side::kRight;
    if (!hand_file_side(fs::path(hand_path).filename().string(), &side))
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("'", hand_path, "': not a *Hand*.bvh file"));
    FUSION_ASSIGN_OR_RETURN(const BvhMotion hand_bvh, BvhMotion::read(hand_path));
    FUSION_ASSIGN_OR_RETURN(const Retargeter r,
                            Retargeter::hand(hand_bvh, side, model, {}, hand_path));
    HandClip clip = r.hand_clip(hand_path, hand_path);
    if (clip.side == Side::kLeft) clip = mirrored(clip);
    seq = merge_hands(seq, clip, 0, clip, clip.num_frames() / 2);
    title += " + fingers from " + hand_path;
  }
  std::vector<int> frames;
  std::string list = a.get("--frames");
  if (list.empty()) {
    for (int k = 0; k < 4; ++k) frames.push_back(k * (seq.num_frames() - 1) / 3);
  } else {
    size_t pos = 0;
    while (pos < list.size()) {
      const size_t comma = list.find(',', pos);
      const std::string item =
          list.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
      FUSION_ASSIGN_OR_RETURN(const long f, to_long("--frames", item));
      if (f < 0 || f >= seq.num_frames())
        return Status::error(ErrorCode::kOutOfRange,
                             cat("--frames: ", f, " not in 0..", seq.num_frames() - 1));
      frames.push_back(static_cast<int>(f));
      if (comma == std::string::npos) break;
      pos = comma + 1;
    }
  }
  const std::string svg = tools::stick_figure_svg(*model, seq, frames, title);
  FILE* f = std::fopen(a.get("--out").c_str(), "w");
  if (f == nullptr)
    return Status::error(ErrorCode::kIoError, cat("'", a.get("--out"), "': cannot write"));
  std::fwrite(svg.data(), 1, svg.size(), f);
  std::fclose(f);
  std::printf("%s: %zu frames drawn\n", a.get("--out").c_str(), frames.size());
  return ok_status();
}

}  // namespace

int main(int argc, char** argv) {
  const std::string usage_text = usage("fusion-data", kSynopsis, kFlags);
  if (argc < 2 || std::string_view(argv[1]) == "--help") {
    std::fputs(usage_text.c_str(), argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string command = argv[1];
  auto args = Flags::parse(argc, argv, kFlags, 2, true);
  if (!args.ok()) {
    std::fprintf(stderr, "fusion-data: %s\n%s", args.status().message().c_str(),
                 usage_text.c_str());
    return 2;
  }
  Status status = ok_status();
  if (command == "prepare") {
    status = run_prepare(*args);
  } else if (command == "convert") {
    status = run_convert(*args);
  } else if (command == "fidelity") {
    status = run_fidelity(*args);
  } else if (command == "feet") {
    status = run_feet(*args);
  } else if (command == "render") {
    status = run_render(*args);
  } else {
    std::fprintf(stderr, "fusion-data: unknown command '%s'\n%s", command.c_str(),
                 usage_text.c_str());
    return 2;
  }
  if (!status.ok()) {
    std::fprintf(stderr, "fusion-data %s: %s\n", command.c_str(), status.message().c_str());
    return 1;
  }
  return 0;
}
