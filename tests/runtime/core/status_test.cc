#include "core/status.h"

#include <gtest/gtest.h>

#include <memory>

namespace fusion {
namespace {

Result<int> parse_positive(int value) {
  if (value <= 0) return Status::error(ErrorCode::kInvalidArgument, "value must be positive");
  return value;
}

Result<int> doubled(int value) {
  FUSION_ASSIGN_OR_RETURN(int checked, parse_positive(value));
  return 2 * checked;
}

TEST(StatusTest, DefaultIsOk) {
  EXPECT_TRUE(Status().ok());
  EXPECT_EQ(Status().to_string(), "ok");
}

TEST(StatusTest, ContextIsPrefixedToMessage) {
  const Status s = Status::error(ErrorCode::kNotFound, "array 'f' is missing")
                       .with_context("loading 'model.npz'");
  EXPECT_EQ(s.code(), ErrorCode::kNotFound);
  EXPECT_EQ(s.message(), "loading 'model.npz': array 'f' is missing");
  EXPECT_EQ(s.to_string(), "not found: loading 'model.npz': array 'f' is missing");
}

TEST(ResultTest, AssignOrReturnPropagatesErrors) {
  EXPECT_EQ(doubled(4).value(), 8);
  const Result<int> bad = doubled(-1);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().message(), "value must be positive");
}

TEST(ResultTest, HoldsMoveOnlyValues) {
  Result<std::unique_ptr<int>> r = std::make_unique<int>(3);
  ASSERT_TRUE(r.ok());
  std::unique_ptr<int> p = std::move(r).value();
  EXPECT_EQ(*p, 3);
}

TEST(ResultDeathTest, ValueOfErrorAborts) {
  const Result<int> bad = parse_positive(0);
  EXPECT_DEATH((void)bad.value(), "value must be positive");
}

}  // namespace
}  // namespace fusion
