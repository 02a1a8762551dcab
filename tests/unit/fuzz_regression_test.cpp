// SPDX-License-Identifier: GPL-3.0-or-later
// Every input a fuzzer crashed on or was slow on (tests/fuzz/regressions/TARGET/*, checked in
// after the fix) is replayed in the ordinary build too, so that the regular and sanitizer CI runs
// replay them. Each must fail cleanly with an error code or load; under ASan/UBSan, without a
// report. And each must be cheap (docs/reliability.md, "Bounded decoding"): an input of <= 64 KiB
// costs at most 100 ms of loader CPU in a release build; the test allows 10x that (times
// BWTHUMB_TEST_SLOWDOWN in the sanitizer phases), counting the isolated decoders' CPU too.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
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



// Calls `replay(bytes)` for every checked-in input of `target`; returns how many there were.
// Inputs of <= 64 KiB must cost at most kCheapSeconds of CPU.
int replayAll(const std::string& target, const std::function<void(const std::string&)>& replay) {
  const fs::path dir = fs::path(BWTHUMB_SOURCE_DIR) / "tests/fuzz/regressions" / target;
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file() || e.path().filename().string()[0] == '.') continue;
    std::ifstream f(e.path(), std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string bytes = ss.str();
    const double c0 = test::cpuSecondsWithChildren();
    replay(bytes);
    const double cpu = test::cpuSecondsWithChildren() - c0;
    if (bytes.size() <= kSmallInput) {
      EXPECT_LT(cpu, kCheapSeconds * test::slowdown()) << e.path() << " (" << bytes.size() << " bytes)";
    }
    std::printf("%s: %zu bytes, %.1f ms CPU\n", e.path().filename().c_str(), bytes.size(),
                cpu * 1e3);
    ++n;
  }
  return n;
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
  const int n = replayAll("gltf", [](const std::string& bytes) {
    const auto framed = fuzz::unframe(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    ModelInput input;
    input.model = ByteView(reinterpret_cast<const uint8_t*>(framed.model.data()), framed.model.size());
    for (const auto& [name, b] : framed.resources)
      input.resources[name] = ByteView(reinterpret_cast<const uint8_t*>(b.data()), b.size());
    expectClean(loadGltf(input, {.scene = framed.scene}, fuzzLimits()), "gltf input");
  });
  // The slow-draco input of issue #20 is there at least: an empty folder means a broken checkout.
  EXPECT_GT(n, 0) << "tests/fuzz/regressions/gltf holds no inputs";
}

TEST(FuzzRegressions, AccessorInputsLoadOrFailCleanly) {
  replayAll("accessors", [](const std::string& bytes) {
    if (bytes.size() < fuzz::kAccessorHeaderSize) return;
    const auto* data = reinterpret_cast<const uint8_t*>(bytes.data());
    const std::string json = fuzz::toGltf(fuzz::decodeHeader(data), bytes.size() - fuzz::kAccessorHeaderSize);
    ModelInput input;
    input.model = ByteView(reinterpret_cast<const uint8_t*>(json.data()), json.size());
    input.resources["b.bin"] =
        ByteView(data + fuzz::kAccessorHeaderSize, bytes.size() - fuzz::kAccessorHeaderSize);
    expectClean(loadGltf(input, {}, fuzzLimits()), "accessor input");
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
  });
}

TEST(FuzzRegressions, DracoInputsDecodeOrFailCleanly) {
  const int n = replayAll("draco", [](const std::string& bytes) {
    const auto job = fuzz::dracoJob(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    if (!job) return;
    auto r = gltf::decodeDraco({*job}, Deadline::never());
    if (!r.ok()) {
      EXPECT_NE(r.error().code, ErrorCode::kInternal) << r.error().internal_message;
    }
  });
  EXPECT_GT(n, 0) << "tests/fuzz/regressions/draco holds no inputs";
}

TEST(FuzzRegressions, MeshoptInputsDecodeOrFailCleanly) {
  replayAll("meshopt", [](const std::string& bytes) {
    const auto view = fuzz::meshoptView(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    if (!view) return;
    auto r = gltf::decodeMeshopt(*view, "regression");
    if (!r.ok()) {
      EXPECT_NE(r.error().code, ErrorCode::kInternal);
    }
  });
}

}  // namespace
}  // namespace bwthumb::engine
