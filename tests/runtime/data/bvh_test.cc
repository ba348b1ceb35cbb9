#include "data/bvh.h"

#include <gtest/gtest.h>

#include <sstream>

namespace fusion::data {
namespace {

constexpr const char* kTwoJoints = R"(HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Knee
  {
    OFFSET 0 -40 0
    CHANNELS 3 Yrotation Xrotation Zrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 90 2 0 0 0 0 0 0
1 90 2 90 0 0 0 90 0
)";

TEST(BvhTest, ParsesHierarchyChannelsAndFrames) {
  const auto bvh = BvhMotion::parse(kTwoJoints, "inline.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  ASSERT_EQ(bvh->joints().size(), 3u);
  EXPECT_EQ(bvh->joints()[2].name, "Knee_end");
  EXPECT_TRUE(bvh->joints()[2].end_site);
  EXPECT_EQ(bvh->num_channels(), 9);
  EXPECT_EQ(bvh->num_frames(), 2);
  EXPECT_NEAR(bvh->frame_time_s(), 1.0 / 30, 1e-6);
  EXPECT_EQ(bvh->joints()[1].first_channel, 6);
}

TEST(BvhTest, WorldTransformsComposeChannelsInFileOrder) {
  const auto bvh = BvhMotion::parse(kTwoJoints, "inline.bvh").value();
  std::vector<Eigen::Isometry3d> world;
  bvh.world_transforms(1, &world);
  // Hips rotated 90 degrees about Z: the knee's -Y offset points to +X.
  EXPECT_LT((world[0].translation() - Eigen::Vector3d(1, 90, 2)).norm(), 1e-9);
  EXPECT_LT((world[1].translation() - Eigen::Vector3d(41, 90, 2)).norm(), 1e-9);
  // The knee's 90 degrees about its X (second channel) then carries the end site.
  const Eigen::Vector3d end = world[2].translation();
  EXPECT_NEAR((end - world[1].translation()).norm(), 40, 1e-9);
}

Status parse_error(std::string text) { return BvhMotion::parse(text, "bad.bvh").status(); }

TEST(BvhTest, TruncatedFileNamesFrameAndLine) {
  std::string text = kTwoJoints;
  text.resize(text.rfind("0 90 0"));
  const Status s = parse_error(text);
  EXPECT_EQ(s.code(), ErrorCode::kParseError);
  EXPECT_NE(s.message().find("bad.bvh:"), std::string::npos);
  EXPECT_NE(s.message().find("bad.bvh:20: frame 1 has 6 values, expected 9"), std::string::npos)
      << s.message();
}

// Found by tests/fuzz (fuzz_bvh): a frame count the file cannot hold looped (or allocated) first.
// Now the rows are what counts: the claim is read as a warning, nothing is sized by it.
TEST(BvhTest, AFrameCountTheFileCannotHoldReadsTheRowsWithAWarning) {
  std::string text = kTwoJoints;
  text.replace(text.find("Frames: 2"), 9, "Frames: 366666666666666");
  const auto bvh = BvhMotion::parse(text, "big.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  EXPECT_EQ(bvh->num_frames(), 2);
  ASSERT_EQ(bvh->warnings().size(), 1u);
  EXPECT_EQ(bvh->warnings()[0],
            "big.bvh: Frames: says 366666666666666 but the motion section has 2 rows; read 2");
  const Status s =
      parse_error("HIERARCHY\nROOT p\n{\n}\nMOTION\nFrames: 3666666\nFrame Time: 1.\n");
  EXPECT_NE(s.message().find("Frames: 3666666 but the hierarchy has no channels"),
            std::string::npos)
      << s.message();
}

TEST(BvhTest, RowsThatDisagreeWithFramesAreReadWithAWarning) {
  // MotionBuilder exports have been seen with one row more than Frames: says; others stop
  // short. Both are read as they are, with a warning giving both counts.
  std::ostringstream more;
  more << kTwoJoints << "1 90 2 0 0 0 0 0 45\n";
  auto bvh = BvhMotion::parse(more.str(), "more.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  EXPECT_EQ(bvh->num_frames(), 3);
  EXPECT_DOUBLE_EQ(bvh->value(2, 8), 45);
  ASSERT_EQ(bvh->warnings().size(), 1u);
  EXPECT_NE(bvh->warnings()[0].find("Frames: says 2 but the motion section has 3 rows"),
            std::string::npos);
  std::string fewer = kTwoJoints;
  fewer[fewer.find("Frames: 2") + 8] = '5';
  bvh = BvhMotion::parse(fewer, "fewer.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  EXPECT_EQ(bvh->num_frames(), 2);
  ASSERT_EQ(bvh->warnings().size(), 1u);
  EXPECT_TRUE(BvhMotion::parse(kTwoJoints, "clean.bvh")->warnings().empty());
}

TEST(BvhTest, AMotionSectionWithNoRowsIsRefused) {
  const std::string clean = kTwoJoints;
  const Status s = parse_error(clean.substr(0, clean.find("1 90 2 0 0 0 0 0 0")));
  EXPECT_NE(s.message().find("Frames: 2 but the motion section has no rows"), std::string::npos)
      << s.message();
}

TEST(BvhTest, ARowWithTooManyValuesIsReportedAtItsLine) {
  const std::string clean = kTwoJoints;
  const size_t end = clean.find("1 90 2 0 0 0 0 0 0") + 18;
  const Status s = parse_error(clean.substr(0, end) + " 7" + clean.substr(end));
  EXPECT_NE(s.message().find("bad.bvh:19: frame 0 has more than 9 values"), std::string::npos)
      << s.message();
}

TEST(BvhTest, WrongChannelCountOnALineIsReported) {
  std::string text = kTwoJoints;
  text.replace(text.find("1 90 2 0 0 0 0 0 0"), 18, "1 90 2 0 0 0 0 0");
  const Status s = parse_error(text);
  EXPECT_NE(s.message().find("bad.bvh:19: frame 0 has 8 values, expected 9"), std::string::npos)
      << s.message();
}

TEST(BvhTest, NonNumberIsReportedWithItsLine) {
  std::string text = kTwoJoints;
  text.replace(text.find("OFFSET 0 -40 0"), 14, "OFFSET 0 -4x 0");
  const Status s = parse_error(text);
  EXPECT_NE(s.message().find("bad.bvh:8: expected a number, found '-4x'"), std::string::npos)
      << s.message();
}

TEST(BvhTest, UnknownKeywordIsReported) {
  std::string text = kTwoJoints;
  text.replace(text.find("JOINT Knee"), 10, "BONE Knee ");
  const Status s = parse_error(text);
  EXPECT_NE(s.message().find("bad.bvh:6: unknown keyword 'BONE'"), std::string::npos)
      << s.message();
}

// Found by the BVH fuzzer: a second CHANNELS line used to move the joint's first column past
// the channels it already had, and reading a frame ran off the end of the values.
TEST(BvhTest, ASecondChannelsLineForAJointIsRefused) {
  std::string text = kTwoJoints;
  text.replace(text.find("    CHANNELS 3"), 0, "    CHANNELS 1 Xrotation\n");
  const Status s = parse_error(text);
  EXPECT_NE(s.message().find("bad.bvh:10: joint 'Knee' has a second CHANNELS line"),
            std::string::npos)
      << s.message();
}

TEST(BvhTest, MissingFileIsNotFound) {
  EXPECT_EQ(BvhMotion::read("/nonexistent/take.bvh").status().code(), ErrorCode::kNotFound);
}

}  // namespace
}  // namespace fusion::data
