// SPDX-License-Identifier: GPL-3.0-or-later
// Every input a fuzzer crashed on or was slow on (tests/fuzz/regressions/TARGET/*, checked in
// after the fix) is replayed in the ordinary build too, so that the regular and sanitizer CI runs
// replay them. Each must fail cleanly with an error code or load; under ASan/UBSan, without a
// report. And each must be cheap (docs/reliability.md, "Bounded decoding"): an input of <= 64 KiB
// costs at most 100 ms of loader CPU in a release build; the test allows 10x that (times
// BWTHUMB_TEST_SLOWDOWN in the sanitizer phases), counting the isolated decoders' CPU too.
// A folder without inputs fails (a replay of nothing cannot fail). Inputs listed in
// tests/fuzz/regressions/expected.tsv (the hand-made hostile files of make_regressions.py) must
// also give the listed outcome: "ok" or an error name (engine::errorCodeName).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include "../fuzz/accessor_input.h"
#include "../fuzz/fuzz_input.h"
#include "../fuzz/part_inputs.h"
#include "bwthumb/core/gltf_loader.h"
#include "test_env.h"

namespace bwthumb::engine {
namespace {

namespace fs = std::filesystem;

constexpr double kCheapSeconds = 1.0;  // 10x the 100 ms rule
constexpr size_t kSmallInput = 64u << 10;



// "target/name" -> expected outcome, from tests/fuzz/regressions/expected.tsv.
std::map<std::string, std::string> expectedOutcomes() {
  std::map<std::string, std::string> out;
  std::ifstream f(fs::path(BWTHUMB_SOURCE_DIR) / "tests/fuzz/regressions/expected.tsv");
  std::string line;
  while (std::getline(f, line)) {
    if (line.empty() || line[0] == '#') continue;
    const auto tab = line.find('\t');
    if (tab != std::string::npos) out[line.substr(0, tab)] = line.substr(tab + 1);
  }
  return out;
}

// "ok" or the error's name.
template <class T>
std::string outcome(const Result<T>& r) {
  return r.ok() ? "ok" : errorCodeName(r.error().code);
}

// Calls `replay(bytes)` for every checked-in input of `target`; fails when there is none. Inputs of
// <= 64 KiB must cost at most kCheapSeconds of CPU; listed inputs must give their outcome.
void replayAll(const std::string& target,
               const std::function<std::string(const std::string&)>& replay) {
  const fs::path dir = fs::path(BWTHUMB_SOURCE_DIR) / "tests/fuzz/regressions" / target;
  static const auto expected = expectedOutcomes();
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file() || e.path().filename().string()[0] == '.') continue;
    std::ifstream f(e.path(), std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string bytes = ss.str();
    const double c0 = test::cpuSecondsWithChildren();
    const std::string got = replay(bytes);
    const double cpu = test::cpuSecondsWithChildren() - c0;
    if (bytes.size() <= kSmallInput) {
      EXPECT_LT(cpu, kCheapSeconds * test::slowdown())
          << e.path() << " (" << bytes.size() << " bytes)";
    }
    const std::string key = target + "/" + e.path().filename().string();
    if (auto want = expected.find(key); want != expected.end()) {
      EXPECT_EQ(got, want->second) << key;
    }
    std::printf("%s: %zu bytes, %.1f ms CPU, %s\n", key.c_str(), bytes.size(), cpu * 1e3,
                got.c_str());
    ++n;
  }
  EXPECT_GT(n, 0) << dir << " holds no inputs";
}

Limits fuzzLimits() {
  Limits limits;
  limits.max_triangles = 200'000;
  limits.max_nodes = 20'000;
  limits.max_decoded_bytes = 64u << 20;
  return limits;
}

void expectClean(const Result<MeshSoup>& r, const std::string& what) {
  if (!r.ok()) {
    EXPECT_NE(r.error().code, ErrorCode::kInternal) << what << ": " << r.error().internal_message;
  }
}

TEST(FuzzRegressions, GltfInputsLoadOrFailCleanly) {
  replayAll("gltf", [](const std::string& bytes) {
    const auto framed = fuzz::unframe(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    ModelInput input;
    input.model = ByteView(reinterpret_cast<const uint8_t*>(framed.model.data()), framed.model.size());
    for (const auto& [name, b] : framed.resources)
      input.resources[name] = ByteView(reinterpret_cast<const uint8_t*>(b.data()), b.size());
    const auto r = loadGltf(input, {.scene = framed.scene}, fuzzLimits());
    expectClean(r, "gltf input");
    return outcome(r);
  });
}

TEST(FuzzRegressions, AccessorInputsLoadOrFailCleanly) {
  replayAll("accessors", [](const std::string& bytes) {
    if (bytes.size() < fuzz::kAccessorHeaderSize) return std::string("short");
    const auto* data = reinterpret_cast<const uint8_t*>(bytes.data());
    const std::string json = fuzz::toGltf(fuzz::decodeHeader(data), bytes.size() - fuzz::kAccessorHeaderSize);
    ModelInput input;
    input.model = ByteView(reinterpret_cast<const uint8_t*>(json.data()), json.size());
    input.resources["b.bin"] =
        ByteView(data + fuzz::kAccessorHeaderSize, bytes.size() - fuzz::kAccessorHeaderSize);
    const auto r = loadGltf(input, {}, fuzzLimits());
    expectClean(r, "accessor input");
    return outcome(r);
  });
}

TEST(FuzzRegressions, PrepassInputsFailCleanly) {
  replayAll("prepass", [](const std::string& bytes) {
    ModelInput input;
    input.model = ByteView(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    auto r = gltf::prepareModel(input, fuzzLimits());
    if (!r.ok()) {
      EXPECT_NE(r.error().code, ErrorCode::kInternal);
    }
    return outcome(r);
  });
}

TEST(FuzzRegressions, DracoInputsDecodeOrFailCleanly) {
  replayAll("draco", [](const std::string& bytes) {
    const auto job = fuzz::dracoJob(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    if (!job) return std::string("short");
    auto r = gltf::decodeDraco({*job}, Deadline::never());
    if (!r.ok()) {
      EXPECT_NE(r.error().code, ErrorCode::kInternal) << r.error().internal_message;
    }
    return outcome(r);
  });
}

TEST(FuzzRegressions, MeshoptInputsDecodeOrFailCleanly) {
  replayAll("meshopt", [](const std::string& bytes) {
    const auto view = fuzz::meshoptView(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    if (!view) return std::string("short");
    auto r = gltf::decodeMeshopt(*view, "regression");
    if (!r.ok()) {
      EXPECT_NE(r.error().code, ErrorCode::kInternal);
    }
    return outcome(r);
  });
}

}  // namespace
}  // namespace bwthumb::engine
