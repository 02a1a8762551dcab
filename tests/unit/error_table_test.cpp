// SPDX-License-Identifier: GPL-3.0-or-later
// The one table of error names (engine::errorCodeName) and the statuses api/ gives them: every
// ErrorCode has a distinct name, an HTTP status, and a place in the OpenAPI document's Problem
// `code` enum.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "bwthumb/api/errors.h"
#include "bwthumb/core/result.h"

namespace bwthumb::api {
namespace {

using engine::ErrorCode;

TEST(ErrorTable, EveryCodeHasADistinctNameAndAStatus) {
  std::set<std::string> names;
  for (int c = 0; c < engine::kErrorCodeCount; ++c) {
    const auto code = static_cast<ErrorCode>(c);
    const std::string name = engine::errorCodeName(code);
    EXPECT_FALSE(name.empty()) << c;
    // errorCodeName falls back to "internal" for a value its switch does not name.
    if (code != ErrorCode::kInternal) {
      EXPECT_NE(name, "internal") << "code " << c << " has no name";
    }
    EXPECT_TRUE(names.insert(name).second) << name << " is used twice";
    const ErrorMapping& m = mapError(code);
    EXPECT_EQ(m.code, code) << name;
    EXPECT_STREQ(m.problem_code, name.c_str()) << "api must use the engine's name";
    EXPECT_GE(m.http_status, 400) << name;
    EXPECT_LT(m.http_status, 600) << name;
    EXPECT_NE(std::string(m.title), "") << name;
  }
  EXPECT_EQ(static_cast<int>(names.size()), engine::kErrorCodeCount);
}

TEST(ErrorTable, OpenApiProblemCodesListEveryEngineName) {
  const auto path = std::filesystem::path(BWTHUMB_SOURCE_DIR) / "api/openapi.json";
  std::ifstream in(path);
  ASSERT_TRUE(in) << path;
  const auto doc = nlohmann::json::parse(in);
  const auto& codes =
      doc.at("components").at("schemas").at("Problem").at("properties").at("code").at("enum");
  std::set<std::string> listed;
  for (const auto& c : codes) listed.insert(c.get<std::string>());
  for (int c = 0; c < engine::kErrorCodeCount; ++c) {
    const std::string name = engine::errorCodeName(static_cast<ErrorCode>(c));
    EXPECT_TRUE(listed.count(name)) << name << " is missing from api/openapi.json Problem.code";
  }
}

}  // namespace
}  // namespace bwthumb::api
