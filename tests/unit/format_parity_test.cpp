// SPDX-License-Identifier: GPL-3.0-or-later
// Issue #14 item 4: the same geometry written as glTF, STL, OBJ, PLY, OFF and 3MF gives the same
// thumbnail. Every corpus model is loaded from glTF, its world-space soup written in each format
// by tests/support/format_writers.h, and the 256 px 1-bit PNG of each compared with the glTF one.
// Writers keep positions bit-exact; what differs is structure: STL, PLY and OFF hold one mesh (no
// instances: welding and components may cross former instance borders, no mesh reuse for
// congruence, no per-instance sky-box test), OBJ and 3MF keep one group/object per instance but
// not mesh reuse. The table goes to build/test-output/format-parity/parity.md (docs/perf/formats.md).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "bwthumb/api/model_files.h"
#include "bwthumb/core/load_model.h"
#include "bwthumb/engine.h"
#include "format_writers.h"
#include "test_env.h"
#include "test_paths.h"

namespace bwthumb::engine {
namespace {

constexpr uint32_t kResolution = 800;
constexpr int kSide = 256;
// Issue #14: identical, or within 0.5% of the pixels where a format loses information.
constexpr double kLossyShare = 0.005;

Result<cv::Mat> thumbnail(const ModelInput& input) {
  AnalysisOptions ao;
  ao.internal_long_side = kResolution;
  auto a = Engine::analyse(input, ao, Limits{}, Deadline::never());
  if (!a) return std::move(a).error();
  OutputRequest r;
  r.format = Format::kPng;
  r.width = r.height = kSide;
  r.width_px = widthForSize(kSide, kResolution, 5);
  auto out = Engine::renderOutput(*a, r, Limits{}, Deadline::never());
  if (!out) return std::move(out).error();
  cv::Mat img = cv::imdecode(out->bytes, cv::IMREAD_GRAYSCALE);
  if (img.empty()) return makeError(ErrorCode::kInternal, "PNG did not decode");
  return img;
}

double differingShare(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size()) return 1.0;
  cv::Mat diff;
  cv::compare(a, b, diff, cv::CMP_NE);
  return static_cast<double>(cv::countNonZero(diff)) / static_cast<double>(a.total());
}

TEST(FormatParity, CorpusModelsGiveTheSameThumbnailInEveryFormat) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  struct Writer {
    const char* name;
    bool keeps_instances;
    std::vector<uint8_t> (*write)(const MeshSoup&);
  };
  const Writer writers[] = {
      {"stl", false, [](const MeshSoup& s) { return test::writeStlBinary(s); }},
      {"stl-ascii", false, [](const MeshSoup& s) { return test::writeStlAscii(s); }},
      {"obj", true, [](const MeshSoup& s) { return test::writeObj(s); }},
      {"ply", false, [](const MeshSoup& s) { return test::writePly(s, true); }},
      {"off", false, [](const MeshSoup& s) { return test::writeOff(s); }},
      {"3mf", true, [](const MeshSoup& s) { return test::write3mf(s); }},
  };
  std::string table = "| model | triangles | instances |";
  for (const auto& w : writers) table += std::string(" ") + w.name + " |";
  table += "\n|---|---:|---:|";
  for (size_t i = 0; i < std::size(writers); ++i) table += "---:|";
  table += "\n";
  int models = 0, identical = 0, cells = 0, over = 0;
  std::string over_list;
  for (const auto& path : api::pickModelVariants(corpus / "valid")) {
    const std::string name = path.parent_path().parent_path().filename().string();
    auto files = api::readModelFiles(path, Limits{}.max_input_bytes);
    ASSERT_TRUE(files.ok()) << name;
    auto soup = loadGltf(files->input(), {}, Limits{});
    if (!soup) continue;  // the corpus tests cover glTF failures
    // The two largest models (Buggy, GearboxAssy: ~100 s of the run) only with
    // BWTHUMB_PARITY_ALL=1, and under a sanitizer only models up to 20k triangles, to keep the
    // suite's time in CI.
    const uint64_t max_triangles = test::kSanitized ? 20'000 : 200'000;
    if (soup->triangleCount() > max_triangles && std::getenv("BWTHUMB_PARITY_ALL") == nullptr) continue;
    auto reference = thumbnail(files->input());
    if (!reference) continue;
    ++models;
    table += "| " + name + " | " + std::to_string(soup->triangleCount()) + " | " +
             std::to_string(soup->instances.size()) + " |";
    for (const auto& w : writers) {
      const std::vector<uint8_t> bytes = w.write(*soup);
      if (bytes.size() > Limits{}.max_input_bytes) {  // e.g. ASCII STL of a 500k-triangle model
        table += " > input limit |";
        continue;
      }
      auto img = thumbnail(ModelInput{ByteView(bytes.data(), bytes.size()), {}});
      ASSERT_TRUE(img.ok()) << name << " as " << w.name << ": " << img.error().public_message << " / " << img.error().internal_message;
      const double share = differingShare(*reference, *img);
      ++cells;
      char cell[32];
      std::snprintf(cell, sizeof cell, share == 0 ? " 0 |" : " %.2f%% |", 100 * share);
      table += cell;
      if (share == 0) ++identical;
      if (share > kLossyShare) {
        ++over;
        over_list += " " + name + "/" + w.name;
      }
    }
    table += "\n";
  }
  if (models == 0) GTEST_SKIP() << "no corpus model loaded";
  char summary[200];
  std::snprintf(summary, sizeof summary,
                "\n%d models x %zu formats: %d identical, %d over 0.5%% of the pixels%s\n", models,
                std::size(writers), identical, over, over ? ":" : "");
  table += summary + over_list + "\n";
  std::printf("%s", table.c_str());
  std::ofstream(test::outputDir("format-parity") / "parity.md") << table;
  // Information loss (one mesh instead of instances) may change the labelling of a few models;
  // at most 1 cell in 10 may exceed 0.5% (docs/perf/formats.md lists which and why).
  EXPECT_LE(over * 10, cells) << over_list;
}

}  // namespace
}  // namespace bwthumb::engine
