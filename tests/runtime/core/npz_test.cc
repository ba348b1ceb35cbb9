#include "core/npz.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "support/temp_dir.h"

namespace fusion {
namespace {

namespace fs = std::filesystem;

class NpzTest : public ::testing::Test {
 protected:
  std::string path(const std::string& name) const { return dir_.file(name); }
  fusion::testing::ScopedTempDir dir_;
};

NpzArchive sample_archive() {
  NpzArchive archive;
  const std::vector<float> f = {1.5f, -2.0f, 3.25f, 4.0f, 5.0f, 6.0f};
  const std::vector<int64_t> k = {-1, 0, 0, 1};
  archive.set("values", NpyArray::from_float({2, 3}, f));
  archive.set("kintree", NpyArray::from_int64({2, 2}, k));
  archive.set("gender", NpyArray::from_string("neutral"));
  return archive;
}

TEST_F(NpzTest, RoundTripsCompressedAndStored) {
  for (bool compress : {true, false}) {
    const std::string file = path(compress ? "c.npz" : "s.npz");
    ASSERT_TRUE(sample_archive().write(file, compress).ok());
    const auto read = NpzArchive::read(file);
    ASSERT_TRUE(read.ok()) << read.status().to_string();
    const NpyArray* values = read->get("values").value();
    EXPECT_EQ(values->shape, (std::vector<int64_t>{2, 3}));
    EXPECT_EQ(values->dtype, DType::kFloat32);
    EXPECT_EQ(values->to_float().value(), (std::vector<float>{1.5f, -2.0f, 3.25f, 4, 5, 6}));
    EXPECT_EQ(read->get("kintree").value()->to_int64().value(),
              (std::vector<int64_t>{-1, 0, 0, 1}));
    EXPECT_EQ(read->get("gender").value()->to_string().value(), "neutral");
    // Doubles convert from any numeric dtype.
    EXPECT_EQ(read->get("kintree").value()->to_double().value()[0], -1.0);
  }
}

TEST_F(NpzTest, ReadsFortranOrder) {
  // A (2, 3) array written by numpy with fortran_order=True: memory holds columns.
  NpyArray a = NpyArray::from_double({2, 3}, std::vector<double>{1, 4, 2, 5, 3, 6});
  std::vector<uint8_t> image = serialize_npy(a);
  std::string text(image.begin(), image.end());
  text.replace(text.find("False"), 5, "True ");
  const auto parsed =
      parse_npy(std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()), "test");
  ASSERT_TRUE(parsed.ok()) << parsed.status().to_string();
  EXPECT_EQ(parsed->to_double().value(), (std::vector<double>{1, 2, 3, 4, 5, 6}));
}

TEST_F(NpzTest, MissingFileNamesThePath) {
  const auto read = NpzArchive::read(path("absent.npz"));
  ASSERT_FALSE(read.ok());
  EXPECT_EQ(read.status().code(), ErrorCode::kNotFound);
  EXPECT_NE(read.status().message().find("absent.npz"), std::string::npos);
}

TEST_F(NpzTest, TruncatedFileIsAParseError) {
  const std::string file = path("t.npz");
  ASSERT_TRUE(sample_archive().write(file, false).ok());
  fs::resize_file(file, fs::file_size(file) / 2);
  const auto read = NpzArchive::read(file);
  ASSERT_FALSE(read.ok());
  EXPECT_EQ(read.status().code(), ErrorCode::kParseError);
  EXPECT_NE(read.status().message().find("t.npz"), std::string::npos);
}

// Found by tests/fuzz (fuzz_npz): a member that claims gigabytes was allocated before reading.
TEST_F(NpzTest, AMemberClaimingMoreThanTheFileCanHoldIsRefused) {
  NpzArchive a;
  a.set("x", NpyArray::from_float({4}, std::vector<float>{1, 2, 3, 4}));
  ASSERT_TRUE(a.write(path("a.npz"), /*compress=*/false).ok());
  std::string bytes;
  {
    std::ifstream in(path("a.npz"), std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  // The central directory's uncompressed size (offset 24 of its entry): 3 GB.
  const size_t entry = bytes.find("PK\x01\x02");
  ASSERT_NE(entry, std::string::npos);
  const uint32_t huge = 3'000'000'000u;
  std::memcpy(&bytes[entry + 24], &huge, sizeof huge);
  std::ofstream(path("bomb.npz"), std::ios::binary) << bytes;
  Result<NpzArchive> r = NpzArchive::read(path("bomb.npz"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("array 'x.npy': corrupt member (claims 3000000000 bytes"),
            std::string::npos)
      << r.status().message();
}

TEST_F(NpzTest, MissingArrayAndWrongShapeAreNamed) {
  const std::string file = path("m.npz");
  ASSERT_TRUE(sample_archive().write(file).ok());
  const auto archive = NpzArchive::read(file).value();
  const auto missing = archive.get("shapedirs");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("'shapedirs' is missing"), std::string::npos);
  const std::vector<int64_t> expected = {-1, 55};
  const auto wrong = archive.get("values", expected, "(V, 55)");
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("'values' has shape (2, 3), expected (V, 55)"),
            std::string::npos)
      << wrong.status().message();
}

TEST_F(NpzTest, ObjectArraysLoadButRefuseValues) {
  std::vector<uint8_t> image = serialize_npy(NpyArray::from_string("x"));
  std::string text(image.begin(), image.end());
  text.replace(text.find("<U1"), 3, "|O ");
  const auto parsed =
      parse_npy(std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()), "obj");
  ASSERT_TRUE(parsed.ok());
  EXPECT_EQ(parsed->dtype, DType::kUnsupported);
  EXPECT_FALSE(parsed->to_float().ok());
}

TEST_F(NpzTest, TruncatedNpyDataIsReported) {
  std::vector<uint8_t> image =
      serialize_npy(NpyArray::from_float({4}, std::vector<float>{1, 2, 3, 4}));
  image.resize(image.size() - 5);
  const auto parsed = parse_npy(image, "arr");
  ASSERT_FALSE(parsed.ok());
  EXPECT_NE(parsed.status().message().find("truncated data"), std::string::npos);
}

// Found by tests/fuzz (fuzz_npz): a shape whose element count overflows int64.
TEST_F(NpzTest, AShapeTooLargeForAnyFileIsRefused) {
  std::vector<uint8_t> image =
      serialize_npy(NpyArray::from_float({4}, std::vector<float>{1, 2, 3, 4}));
  std::string text(image.begin(), image.end());
  const size_t at = text.find("(4,)");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 4, "(9223372036854775807, 2)");
  const auto parsed =
      parse_npy({reinterpret_cast<const uint8_t*>(text.data()), text.size()}, "arr");
  ASSERT_FALSE(parsed.ok());
  EXPECT_NE(parsed.status().message().find("holds more elements than any file"), std::string::npos)
      << parsed.status().message();
  text.replace(text.find("(9223372036854775807, 2)"), 24, "(1000000000000, 2)");
  const auto big = parse_npy({reinterpret_cast<const uint8_t*>(text.data()), text.size()}, "arr");
  ASSERT_FALSE(big.ok());
  EXPECT_NE(big.status().message().find("truncated data"), std::string::npos);
  // An array whose bytes do not cover its shape (an unread dtype keeps its raw payload) refuses
  // its values instead of allocating for them.
  NpyArray odd;
  odd.dtype = DType::kFloat64;
  odd.descr = "<f8";
  odd.shape = {1'000'000'000'000};
  EXPECT_FALSE(odd.to_double().ok());
  odd.dtype = DType::kUnsupported;
  EXPECT_FALSE(odd.to_double().ok());
}

}  // namespace
}  // namespace fusion
