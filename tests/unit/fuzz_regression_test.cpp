// SPDX-License-Identifier: GPL-3.0-or-later
// Every input a fuzzer crashed on (tests/fuzz/regressions/gltf/*, checked in after the fix) is
// loaded in the ordinary build too, so that the regular and sanitizer CI runs replay them.
// Each must fail cleanly with an error code or load; under ASan/UBSan, without a report.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "../fuzz/fuzz_input.h"
#include "bwthumb/gltf_loader.h"

namespace bwthumb::engine {
namespace {

namespace fs = std::filesystem;

TEST(FuzzRegressions, GltfInputsLoadOrFailCleanly) {
  const fs::path dir = fs::path(BWTHUMB_SOURCE_DIR) / "tests/fuzz/regressions/gltf";
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file() || e.path().filename().string()[0] == '.') continue;
    std::ifstream f(e.path(), std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string bytes = ss.str();
    const auto framed = fuzz::unframe(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    ModelInput input;
    input.model = ByteView(reinterpret_cast<const uint8_t*>(framed.model.data()), framed.model.size());
    for (const auto& [name, b] : framed.resources)
      input.resources[name] = ByteView(reinterpret_cast<const uint8_t*>(b.data()), b.size());
    Limits limits;
    limits.max_triangles = 200'000;
    limits.max_decoded_bytes = 64u << 20;
    auto r = loadGltf(input, {.scene = framed.scene}, limits);
    if (!r.ok()) {
      EXPECT_NE(r.error().code, ErrorCode::kInternal) << e.path() << ": " << r.error().internal_message;
    }
    ++n;
  }
  std::printf("replayed %d glTF fuzz regression inputs\n", n);
}

}  // namespace
}  // namespace bwthumb::engine
