#include "data/prepare.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "data/dataset.h"
#include "data/sources.h"
#include "motion/features.h"
#include "motion/normalization.h"
#include "support/data_paths.h"
#include "support/temp_dir.h"

namespace fusion::data {
namespace {

namespace fs = std::filesystem;

std::set<std::string> lines(const fs::path& file) {
  std::set<std::string> out;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) out.insert(line);
  return out;
}

std::string file_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

PrepareParams small(const testing::ScopedTempDir& dir) {
  PrepareParams p;
  p.body_paths = {(testing::data_dir() / "bandai2").string()};
  p.hand_paths = {(testing::data_dir() / "manipnet").string()};
  p.out_dir = dir.file("ds");
  p.limit = 24;
  p.seed = 3;
  p.val_fraction = 0.2;
  p.test_fraction = 0.2;
  return p;
}

TEST(PrepareTest, SmallDatasetIsConsistentAndReadable) {
  FUSION_REQUIRE_CAPTURES();
  testing::ScopedTempDir dir;
  const PrepareParams params = small(dir);
  const auto report = prepare_dataset(params, body::BodyModel::default_body());
  ASSERT_TRUE(report.ok()) << report.status().to_string();
  EXPECT_EQ(report->body_files, 24);
  EXPECT_EQ(report->hand_files, 12);
  EXPECT_EQ(report->hand_clips, 24);  // with time reversal
  EXPECT_EQ(report->failed_files, 0);
  EXPECT_GT(report->merges_accepted, 0);

  const auto dataset = Dataset::open(params.out_dir);
  ASSERT_TRUE(dataset.ok()) << dataset.status().to_string();
  EXPECT_EQ(dataset->frames(), 120);
  EXPECT_EQ(dataset->feature_dim(), motion::kFeatureDim);
  int64_t windows = 0;
  std::set<std::string> seen;
  for (int s = 0; s < 3; ++s) {
    const auto split = dataset->split(kSplitNames[s]);
    ASSERT_TRUE(split.ok());
    EXPECT_EQ((*split)->windows, report->splits[s].windows);
    windows += (*split)->windows;
    // Every value finite; contacts are 0 or 1.
    for (int64_t w = 0; w < (*split)->windows; ++w) {
      const float* x = dataset->window(**split, w);
      for (int64_t i = 0; i < 120 * motion::kFeatureDim; ++i) ASSERT_TRUE(std::isfinite(x[i]));
      const float c = x[motion::kContacts];
      EXPECT_TRUE(c == 0.0f || c == 1.0f);
    }
    // Splits by take: no take in two splits; the CSV has one row per window.
    const auto takes =
        lines(fs::path(params.out_dir) / "splits" / (std::string(kSplitNames[s]) + ".txt"));
    EXPECT_EQ(static_cast<int64_t>(takes.size()), report->splits[s].takes);
    for (const auto& t : takes) EXPECT_TRUE(seen.insert(t).second) << t << " in two splits";
    const auto rows =
        lines(fs::path(params.out_dir) / (std::string(kSplitNames[s]) + "_windows.csv"));
    EXPECT_EQ(static_cast<int64_t>(rows.size()),
              1 + (*split)->windows + static_cast<int64_t>((*split)->partial.size()));
  }
  EXPECT_GT(windows, 0);
  EXPECT_EQ(seen.size(), 24u);
  const auto normalizer =
      motion::Normalizer::load(dataset->normalization_path(), motion::kFeatureDim);
  ASSERT_TRUE(normalizer.ok()) << normalizer.status().to_string();

  // The header carries provenance.
  std::ifstream in(fs::path(params.out_dir) / "dataset.json");
  const auto header = nlohmann::json::parse(in);
  EXPECT_EQ(header["seed"], 3);
  ASSERT_EQ(header["sources"].size(), 2u);
  for (const auto& source : header["sources"]) EXPECT_EQ(source["licence"], "CC BY-NC 4.0");
  EXPECT_EQ(header["curation"]["merges_accepted"], report->merges_accepted);
  EXPECT_EQ(lines(fs::path(params.out_dir) / "source_files.txt").size(), 24u + 12u);
}

TEST(PrepareTest, SameSeedSameDataset) {
  FUSION_REQUIRE_CAPTURES();
  testing::ScopedTempDir dir;
  PrepareParams a = small(dir), b = small(dir);
  a.limit = b.limit = 6;
  b.out_dir = dir.file("ds2");
  ASSERT_TRUE(prepare_dataset(a, body::BodyModel::default_body()).ok());
  ASSERT_TRUE(prepare_dataset(b, body::BodyModel::default_body()).ok());
  for (const char* f : {"train.f32", "train_windows.csv", "splits/train.txt"})
    EXPECT_EQ(file_bytes(fs::path(a.out_dir) / f), file_bytes(fs::path(b.out_dir) / f)) << f;
}

TEST(PrepareTest, ArmSwapsAddCompositeTrainingWindowsAndLeaveTheOtherSplitsAlone) {
  FUSION_REQUIRE_CAPTURES();
  testing::ScopedTempDir dir;
  PrepareParams plain = small(dir), composed = small(dir);
  composed.out_dir = dir.file("composed");
  composed.arm_swaps = 0.5;
  const auto a = prepare_dataset(plain, body::BodyModel::default_body());
  const auto b = prepare_dataset(composed, body::BodyModel::default_body());
  ASSERT_TRUE(a.ok()) << a.status().to_string();
  ASSERT_TRUE(b.ok()) << b.status().to_string();
  EXPECT_EQ(a->composites, 0);
  // Standing windows are looked for only to be composed; half as many composites as there are.
  ASSERT_GT(b->standing_windows, 1);
  EXPECT_LT(b->standing_windows, b->splits[0].windows);
  EXPECT_EQ(a->standing_windows, 0);
  EXPECT_EQ(b->composites + b->composites_dropped, (b->standing_windows + 1) / 2);
  EXPECT_GT(b->composites, 0);
  EXPECT_EQ(b->splits[0].windows, a->splits[0].windows + b->composites);
  EXPECT_EQ(b->splits[0].partial_windows, a->splits[0].partial_windows);
  // Validation and test are the same bytes, and so are the training windows before the
  // composites: the composites' draws do not disturb the hand merges.
  for (const char* f : {"val.f32", "test.f32", "splits/train.txt", "splits/val.txt"})
    EXPECT_EQ(file_bytes(fs::path(plain.out_dir) / f), file_bytes(fs::path(composed.out_dir) / f))
        << f;
  // The partial windows come after the composites.
  const std::string plain_train = file_bytes(fs::path(plain.out_dir) / "train.f32");
  const std::string composed_train = file_bytes(fs::path(composed.out_dir) / "train.f32");
  const size_t window_bytes = 120 * motion::kFeatureDim * sizeof(float);
  const auto full = [&](const PrepareReport& r) {
    return static_cast<size_t>(r.splits[0].windows) * window_bytes;
  };
  ASSERT_EQ(plain_train.size(), full(*a) + a->splits[0].partial_windows * window_bytes);
  ASSERT_EQ(composed_train.size(), full(*b) + b->splits[0].partial_windows * window_bytes);
  EXPECT_EQ(composed_train.substr(0, full(*a)), plain_train.substr(0, full(*a)));
  EXPECT_EQ(composed_train.substr(full(*b)), plain_train.substr(full(*a)));
  // Each composite's row names its arm and the window it came from.
  const auto rows = lines(fs::path(composed.out_dir) / "train_windows.csv");
  int composite_rows = 0;
  for (const auto& row : rows) composite_rows += row.find(" arm: ") != std::string::npos ? 1 : 0;
  EXPECT_EQ(composite_rows, b->composites);
  std::ifstream in(fs::path(composed.out_dir) / "dataset.json");
  const auto header = nlohmann::json::parse(in);
  EXPECT_EQ(header["curation"]["composites"], b->composites);
  EXPECT_EQ(header["curation"]["arm_swaps"], 0.5);
}

TEST(PrepareTest, ShortClipsThatMoveBecomePartialTrainingWindows) {
  FUSION_REQUIRE_CAPTURES();
  testing::ScopedTempDir dir;
  PrepareParams with = small(dir), without = small(dir);
  without.out_dir = dir.file("without");
  without.partial_windows = false;
  const auto a = prepare_dataset(with, body::BodyModel::default_body());
  const auto b = prepare_dataset(without, body::BodyModel::default_body());
  ASSERT_TRUE(a.ok()) << a.status().to_string();
  ASSERT_TRUE(b.ok()) << b.status().to_string();
  // The small set's short runs: kept for training, dropped from validation and test.
  const int64_t partial = a->splits[0].partial_windows;
  ASSERT_GT(partial, 0);
  EXPECT_EQ(a->splits[1].partial_windows + a->splits[2].partial_windows, 0);
  EXPECT_EQ(b->splits[0].partial_windows, 0);
  EXPECT_EQ(b->dropped_short, a->dropped_short + partial);
  EXPECT_EQ(a->splits[0].windows, b->splits[0].windows);
  // The full windows and the normalisation are those of a dataset without them.
  const std::string with_train = file_bytes(fs::path(with.out_dir) / "train.f32");
  const std::string without_train = file_bytes(fs::path(without.out_dir) / "train.f32");
  EXPECT_EQ(with_train.substr(0, without_train.size()), without_train);
  const auto na = motion::Normalizer::load(with.out_dir + "/normalization.npz");
  const auto nb = motion::Normalizer::load(without.out_dir + "/normalization.npz");
  ASSERT_TRUE(na.ok() && nb.ok());
  EXPECT_TRUE(na->mean().equal(nb->mean()) && na->std().equal(nb->std()));
  // Each is its clip from the first frame, held past the last: after its motion the body is one
  // pose standing still (its merged fingers go on).
  const auto dataset = Dataset::open(with.out_dir);
  ASSERT_TRUE(dataset.ok()) << dataset.status().to_string();
  const Dataset::Split& train = **dataset->split("train");
  ASSERT_EQ(static_cast<int64_t>(train.partial.size()), partial);
  for (size_t i = 0; i < train.partial.size(); ++i) {
    const Dataset::Split::Partial& p = train.partial[i];
    EXPECT_EQ(p.first, 0);
    EXPECT_GE(p.count, with.min_frames - 1);
    EXPECT_LT(p.count, 120);
    const float* x = dataset->window(train, train.windows + static_cast<int64_t>(i));
    const auto frame = [&](int f) { return x + static_cast<ptrdiff_t>(f) * motion::kFeatureDim; };
    const auto body_still = [&](int f) {  // no root velocity, the body joints as at frame 119
      const int rotations_end = motion::kLocalRotations + 21 * 6;  // joints 1-21
      return std::all_of(frame(f), frame(f) + 3, [](float v) { return v == 0.0f; }) &&
             std::equal(frame(f) + motion::kLocalRotations, frame(f) + rotations_end,
                        frame(119) + motion::kLocalRotations);
    };
    if (p.count + 2 < 120) {
      EXPECT_TRUE(body_still(p.count + 1));
    }
    EXPECT_FALSE(body_still(1));
  }
  std::ifstream in(fs::path(with.out_dir) / "dataset.json");
  EXPECT_EQ(nlohmann::json::parse(in)["splits"]["train"]["partial"].size(),
            static_cast<size_t>(partial));
}

TEST(PrepareTest, SplitAllPutsEveryTakeInOneSplit) {
  FUSION_REQUIRE_CAPTURES();
  testing::ScopedTempDir dir;
  PrepareParams p = small(dir);
  p.limit = 6;
  p.split_all = "test";
  const auto report = prepare_dataset(p, body::BodyModel::default_body());
  ASSERT_TRUE(report.ok()) << report.status().to_string();
  EXPECT_EQ(report->splits[0].windows, 0);
  EXPECT_EQ(report->splits[1].windows, 0);
  EXPECT_EQ(report->splits[2].takes, 6);
  p.split_all = "holdout";
  const auto bad = prepare_dataset(p, body::BodyModel::default_body());
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("'holdout': expected train, val or test"),
            std::string::npos);
}

TEST(PrepareTest, HeldOutCategoriesStayOutOrStandAlone) {
  FUSION_REQUIRE_CAPTURES();
  testing::ScopedTempDir dir;
  PrepareParams seen = small(dir);
  seen.limit = 12;
  seen.exclude = {"walk-turn-left", "run"};
  ASSERT_TRUE(prepare_dataset(seen, body::BodyModel::default_body()).ok());
  PrepareParams unseen = small(dir);
  unseen.out_dir = dir.file("unseen");
  unseen.limit = 4;
  unseen.only = {"_run_"};
  unseen.split_all = "test";
  ASSERT_TRUE(prepare_dataset(unseen, body::BodyModel::default_body()).ok());
  auto body_files = [](const std::string& out) {
    std::vector<std::string> files;
    for (const std::string& line : lines(fs::path(out) / "source_files.txt"))
      if (line.find("manipnet") == std::string::npos) files.push_back(line);
    return files;
  };
  const auto kept = body_files(seen.out_dir);
  EXPECT_EQ(kept.size(), 12u);
  for (const std::string& f : kept) {
    EXPECT_EQ(f.find("walk-turn-left"), std::string::npos) << f;
    EXPECT_EQ(f.find("run"), std::string::npos) << f;
  }
  const auto alone = body_files(unseen.out_dir);
  EXPECT_EQ(alone.size(), 4u);
  for (const std::string& f : alone) EXPECT_NE(f.find("_run_"), std::string::npos) << f;
}

TEST(PrepareTest, ArchiveAndFolderGiveTheSameFiles) {
  FUSION_REQUIRE_CAPTURES();
  const fs::path archive = testing::shared_data_dir() / "manipnet-hands.tar.xz";
  if (!fs::exists(archive)) GTEST_SKIP() << archive << " not present";
  const std::string_view suffixes[] = {".bvh"};
  std::map<std::string, size_t> from_folder, from_archive;
  ASSERT_TRUE(for_each_source_file((testing::data_dir() / "manipnet").string(), suffixes,
                                   [&](SourceFile&& f) {
                                     from_folder[f.member] = f.content.size();
                                     return ok_status();
                                   })
                  .ok());
  ASSERT_TRUE(for_each_source_file(archive.string(), suffixes, [&](SourceFile&& f) {
                from_archive[f.member] = f.content.size();
                EXPECT_NE(f.display.find("manipnet-hands.tar.xz:"), std::string::npos);
                return ok_status();
              }).ok());
  EXPECT_EQ(from_folder.size(), 18u);  // 6 sessions x (left, right, object)
  EXPECT_EQ(from_folder, from_archive);
}

TEST(PrepareTest, BadSourcesSayWhatIsWrong) {
  testing::ScopedTempDir dir;
  const std::string_view suffixes[] = {".bvh"};
  const Status missing = for_each_source_file("/nonexistent/bodies", suffixes,
                                              [](SourceFile&&) { return ok_status(); });
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.message().find("'/nonexistent/bodies': no such file or folder"),
            std::string::npos);
  std::ofstream(dir.file("notes.txt")) << "hello";
  const Status not_archive = for_each_source_file(dir.file("notes.txt"), suffixes,
                                                  [](SourceFile&&) { return ok_status(); });
  ASSERT_FALSE(not_archive.ok());
  EXPECT_NE(not_archive.message().find("not a folder or a .tar.xz"), std::string::npos);
  std::ofstream(dir.file("broken.tar.xz")) << "not xz at all";
  const Status corrupt = for_each_source_file(dir.file("broken.tar.xz"), suffixes,
                                              [](SourceFile&&) { return ok_status(); });
  ASSERT_FALSE(corrupt.ok());
  EXPECT_NE(corrupt.message().find("broken.tar.xz"), std::string::npos) << corrupt.message();

  PrepareParams p;
  p.out_dir = dir.file("ds");
  p.body_paths = {dir.path().string()};
  const auto no_hands = prepare_dataset(p, body::BodyModel::default_body());
  ASSERT_FALSE(no_hands.ok());
  EXPECT_NE(no_hands.status().message().find("no --hands"), std::string::npos);
}

TEST(PrepareTest, ABadFileIsReportedAndSkipped) {
  FUSION_REQUIRE_CAPTURES();
  testing::ScopedTempDir dir;
  const fs::path bodies = dir.file("bodies");
  fs::create_directories(bodies);
  fs::copy_file(testing::data_dir() / "bandai2" / "data" / "dataset-2_walk_normal_001.bvh",
                bodies / "good.bvh");
  std::ofstream(bodies / "bad.bvh") << "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 x\n";
  PrepareParams p;
  p.body_paths = {bodies.string()};
  p.hand_paths = {(testing::data_dir() / "manipnet").string()};
  p.out_dir = dir.file("ds");
  const auto report = prepare_dataset(p, body::BodyModel::default_body());
  ASSERT_TRUE(report.ok()) << report.status().to_string();
  EXPECT_EQ(report->body_files, 1);
  EXPECT_EQ(report->failed_files, 1);
  ASSERT_EQ(report->failures.size(), 1u);
  EXPECT_NE(report->failures[0].find("bad.bvh:4: expected a number, found 'x'"), std::string::npos)
      << report->failures[0];
}

TEST(DatasetTest, OpenErrorsNameTheFile) {
  testing::ScopedTempDir dir;
  const auto missing = Dataset::open(dir.file("none"));
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("run fusion-data prepare first"), std::string::npos);
  fs::create_directories(dir.file("ds"));
  std::ofstream(dir.file("ds/dataset.json"))
      << R"({"format": "fusion-dataset", "version": 2, "window": {"frames": 120, "feature_dim": 508,
             "fps": 30}, "splits": {"train": {"file": "train.f32", "windows": 2},
             "val": {"file": "val.f32", "windows": 0}, "test": {"file": "test.f32", "windows": 0}}})";
  std::ofstream(dir.file("ds/train.f32")) << "short";
  const auto truncated = Dataset::open(dir.file("ds"));
  ASSERT_FALSE(truncated.ok());
  EXPECT_NE(truncated.status().message().find("train.f32': 5 bytes, expected 487680"),
            std::string::npos)
      << truncated.status().message();
  // A partial window's frames must lie within a window.
  std::ofstream(dir.file("ds/dataset.json"))
      << R"({"format": "fusion-dataset", "version": 2, "window": {"frames": 120, "feature_dim": 508,
             "fps": 30}, "splits": {"train": {"file": "train.f32", "windows": 2,
             "partial": [[0, 70], [60, 70]]}, "val": {"file": "val.f32", "windows": 0},
             "test": {"file": "test.f32", "windows": 0}}})";
  const auto bad_partial = Dataset::open(dir.file("ds"));
  ASSERT_FALSE(bad_partial.ok());
  EXPECT_NE(bad_partial.status().message().find(
                "splits.train.partial[1]: frames [60, 130) are not within a window of 120"),
            std::string::npos)
      << bad_partial.status().message();
  std::ofstream(dir.file("ds/dataset.json")) << R"({"format": "fusion-dataset", "version": 2})";
  const auto incomplete = Dataset::open(dir.file("ds"));
  ASSERT_FALSE(incomplete.ok());
  EXPECT_NE(incomplete.status().message().find("dataset.json"), std::string::npos);
  // A dataset of the layout before the per-frame heading is refused, not misread.
  std::ofstream(dir.file("ds/dataset.json")) << R"({"format": "fusion-dataset", "version": 1})";
  const auto old = Dataset::open(dir.file("ds"));
  ASSERT_FALSE(old.ok());
  EXPECT_NE(old.status().message().find("not a fusion-dataset version 2"), std::string::npos)
      << old.status().message();
}

}  // namespace
}  // namespace fusion::data
