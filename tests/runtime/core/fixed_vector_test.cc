#include "core/fixed_vector.h"

#include <gtest/gtest.h>

#include <vector>

namespace fusion {
namespace {

TEST(FixedVectorTest, HoldsWhatWasPutInUpToItsCapacity) {
  FixedVector<int, 4> v;
  EXPECT_TRUE(v.empty());
  v.push_back(3);
  v.push_back(5);
  EXPECT_EQ(v.size(), 2u);
  EXPECT_EQ(v.back(), 5);
  EXPECT_EQ(std::vector<int>(v.begin(), v.end()), (std::vector<int>{3, 5}));

  const std::vector<int> four{1, 2, 3, 4};
  v.assign(four.begin(), four.end());
  EXPECT_EQ(v.size(), (FixedVector<int, 4>::capacity()));
  EXPECT_EQ(v[3], 4);
  v.assign(1, 7);
  EXPECT_EQ(std::vector<int>(v.begin(), v.end()), std::vector<int>{7});
  v.clear();
  EXPECT_TRUE(v.empty());
}

TEST(FixedVectorTest, EqualityComparesTheHeldElementsOnly) {
  FixedVector<int, 3> a, b;
  a.push_back(1);
  b.push_back(1);
  b.push_back(2);
  EXPECT_FALSE(a == b);
  b.assign(1, 1);  // the 2 stays behind in the storage, past the size
  EXPECT_TRUE(a == b);
}

}  // namespace
}  // namespace fusion
