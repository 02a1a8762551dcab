// SPDX-License-Identifier: GPL-3.0-or-later
// Where tests find the shared real-model corpus, and small file helpers.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace bwthumb::test {

// The corpus root: $BWTHUMB_CORPUS if set, else ../shared/corpus beside the source tree.
// Returns nullopt when the folder does not exist (tests then GTEST_SKIP with a clear message).
std::optional<std::filesystem::path> corpusDir();

// Skip message used by every corpus test.
inline constexpr const char* kNoCorpus =
    "real-model corpus not found: set BWTHUMB_CORPUS or place it at ../shared/corpus";

std::vector<uint8_t> readFileBytes(const std::filesystem::path& path);
void writeFileBytes(const std::filesystem::path& path, const std::vector<uint8_t>& bytes);

// A scratch folder under the build tree, created on demand: <build dir>/test-output/<name>
// ($BWTHUMB_TEST_OUTPUT/<name> when set), wherever the test binary runs from.
std::filesystem::path outputDir(const std::string& name);

}  // namespace bwthumb::test

#define BWTHUMB_REQUIRE_CORPUS(var)                         \
  auto var##_opt = ::bwthumb::test::corpusDir();            \
  if (!var##_opt) GTEST_SKIP() << ::bwthumb::test::kNoCorpus; \
  const std::filesystem::path var = *var##_opt
