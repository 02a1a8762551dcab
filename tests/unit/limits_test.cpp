// SPDX-License-Identifier: GPL-3.0-or-later
#include <gtest/gtest.h>

#include "bwthumb/core/limits.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {
namespace {

TEST(Limits, DefaultsAreValid) { EXPECT_EQ(Limits{}.validate(), ""); }

TEST(Limits, ZeroTrianglesIsNamed) {
  Limits l;
  l.max_triangles = 0;
  EXPECT_NE(l.validate().find("max_triangles"), std::string::npos);
}

TEST(Result, CarriesValueOrError) {
  Result<int> a = 3;
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(*a, 3);
  Result<int> b = makeError(ErrorCode::kEmptyScene, "nothing to render");
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.error().code, ErrorCode::kEmptyScene);
  EXPECT_STREQ(errorCodeName(b.error().code), "empty_scene");
}

TEST(Deadline, NeverDoesNotExpire) {
  EXPECT_FALSE(Deadline::never().expired());
  EXPECT_TRUE(Deadline::after(std::chrono::milliseconds(-1)).expired());
}

}  // namespace
}  // namespace bwthumb::engine
