// Writes the seed corpus: one encoded message of each type, small BVH files (a two-joint body,
// the CMU-release, MotionBuilder and Z-up layouts, an object root) and small .npz files (an
// AMASS-style sequence, every dtype the reader takes). Usage: fuzz_seeds CORPUS_DIR
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/npz.h"
#include "protocol/codec.h"
#include "support/bvh_text.h"

namespace fs = std::filesystem;
using namespace fusion;

namespace {

void write(const fs::path& p, const std::vector<uint8_t>& bytes) {
  std::ofstream(p, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_seeds CORPUS_DIR\n");
    return 2;
  }
  const fs::path dir = argv[1];
  for (const char* sub : {"codec", "bvh", "npz"}) fs::create_directories(dir / sub);

  using namespace fusion::protocol;
  TrackerFrame full;
  full.timestamp_us = 1000;
  full.valid = kAllParts;
  full.head.position = {0, 1.6f, 0};
  for (auto& f : full.fingertips) f = {0.1f, 1.2f, 0.3f};
  TrackerFrame head_only;
  head_only.valid = kHead;
  PoseFrame pose;
  pose.session = "s-1";
  pose.joints.assign(kNumKeypoints, Eigen::Vector3f(0, 1, 0));
  pose.targets.assign(3, Eigen::Vector3f(0, 1.5f, 0.2f));
  const std::vector<std::pair<std::string, Message>> messages = {
      {"open", SessionOpen{"app", "token", 1.7f, kAllParts, "s-1"}},
      {"tracker_full", full},
      {"tracker_head", head_only},
      {"pose", pose},
      {"error", ErrorMessage{WireError::kBadMessage, "bad"}},
      {"close", Close{"bye"}},
      {"subscribe", Subscribe{{"s-1", "s-2"}}},
      {"sessions", SessionList{{SessionInfo{"s-1", "app", kAllParts, 30}}}},
      {"action", Action{"clap_twice", 0.5f}},
  };
  for (const auto& [name, m] : messages) write(dir / "codec" / (name + ".bin"), encode(m));

  // BVH seeds are synthetic (never the shared captures), and not named .bvh: the repository
  // tracks no motion files.
  std::ofstream(dir / "bvh" / "two_joints.txt")
      << testing::bvh_text({{"Hips", -1, {0, 0, 0}}, {"Knee", 0, {0, -40, 0}}},
                           {{1, 90, 2, 0, 0, 0, 0, 0, 0}, {1, 90, 2, 90, 0, 0, 0, 90, 0}});
  // The layouts users bring (tests/runtime/data/retarget_test.cc has them whole): CMU's
  // release with zero-length bones at 120 Hz, a MotionBuilder take with one row more than
  // Frames: says, and a Z-up file.
  auto rows = [](size_t joints, int count) {
    std::vector<std::vector<double>> r;
    for (int f = 0; f < count; ++f) {
      std::vector<double> row(3 + 3 * joints, 0.0);
      row[1] = 18;
      row[4] = 5.0 * f;
      r.push_back(row);
    }
    return r;
  };
  const std::vector<testing::TestJoint> cmu = {
      {"Hips", -1, {0, 0, 0}},      {"LHipJoint", 0, {0, 0, 0}}, {"LeftUpLeg", 1, {1.6, -1, 0.8}},
      {"LeftLeg", 2, {0, -7.5, 0}}, {"LowerBack", 0, {0, 0, 0}}, {"Spine", 4, {0, 2, 0}},
      {"Neck1", 5, {0, 3, 0}},      {"LThumb", 6, {0, 0, 0}}};
  std::ofstream(dir / "bvh" / "cmu_release.txt")
      << testing::bvh_text(cmu, rows(cmu.size(), 3), 1.0 / 120);
  const std::vector<testing::TestJoint> motionbuilder = {{"Hips", -1, {0, 0, 0}},
                                                         {"Ab", 0, {0, 10, 0}},
                                                         {"Chest", 1, {0, 15, 0}},
                                                         {"LeftCollar", 2, {3, 20, 0}},
                                                         {"LeftShoulder", 3, {15, 0, 0}}};
  std::string take = testing::bvh_text(motionbuilder, rows(motionbuilder.size(), 2), 0.01);
  take += "0 95 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0\n";
  std::ofstream(dir / "bvh" / "motionbuilder_extra_row.txt") << take;
  std::ofstream(dir / "bvh" / "z_up.txt") << testing::bvh_text(
      {{"Hips", -1, {0, 0, 0}}, {"Spine", 0, {0, 0, 20}}, {"Head", 1, {0, 0, 40}}}, rows(3, 2));
  std::ofstream(dir / "bvh" / "object.txt") << R"(HIERARCHY
ROOT cup
{
	OFFSET 0.0 0.0 0.0
	CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
	End Site
	{
		OFFSET 0.0 0.0 0.0
	}
}
MOTION
Frames: 2
Frame Time: 0.008333334
1.0 3.5 2.8 -24.5 -0.8 1.1
1.0 3.5 2.9 -24.0 -0.9 1.0
)";
  // The reproducer of a bug the fuzzer found (a second CHANNELS line for one joint), kept so a
  // regression is found on the first execution.
  std::ofstream(dir / "bvh" / "second_channels.txt") << R"(HIERARCHY
ROOT a
{
  OFFSET 0 0 0
  CHANNELS 1 Xrotation
  CHANNELS 2 Yrotation Zrotation
}
MOTION
Frames: 1
Frame Time: 0.1
1 2 3
)";

  NpzArchive amass;
  const std::vector<float> poses(2 * 165, 0.1f), trans(2 * 3, 0.5f);
  amass.set("poses", NpyArray::from_float({2, 165}, poses));
  amass.set("trans", NpyArray::from_float({2, 3}, trans));
  amass.set("mocap_frame_rate", NpyArray::from_double({}, std::vector<double>{30.0}));
  amass.set("gender", NpyArray::from_string("neutral"));
  for (bool compress : {true, false})
    if (!amass
             .write((dir / "npz" / (compress ? "amass.npz" : "amass_stored.npz")).string(),
                    compress)
             .ok())
      return 1;
  NpzArchive ints;
  ints.set("i64", NpyArray::from_int64({3}, std::vector<int64_t>{1, 2, 3}));
  ints.set("i32", NpyArray::from_int32({2, 1}, std::vector<int32_t>{4, 5}));
  if (!ints.write((dir / "npz" / "ints.npz").string(), false).ok()) return 1;
  std::printf("seeds written under %s\n", dir.c_str());
  return 0;
}
