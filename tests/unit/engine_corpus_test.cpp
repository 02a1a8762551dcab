// SPDX-License-Identifier: GPL-3.0-or-later
// Invariants of the whole pipeline over the real-model corpus, and golden images.
// The analysis runs at 800 px here (not 1600) to keep the suite fast; Width scales with it (§6.3).
#include <gtest/gtest.h>

#include <cstdlib>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "bwthumb/api/model_files.h"
#include "bwthumb/engine.h"
#include "test_paths.h"

namespace bwthumb::engine {
namespace {

namespace fs = std::filesystem;
constexpr uint32_t kResolution = 800;

struct Analysed {
  std::string name;
  Analysis analysis;
};

const std::vector<Analysed>& corpusAnalyses() {
  static std::vector<Analysed> all = [] {
    std::vector<Analysed> out;
    auto corpus = test::corpusDir();
    if (!corpus) return out;
    for (const auto& path : api::pickModelVariants(*corpus / "valid")) {
      auto files = api::readModelFiles(path, Limits{}.max_input_bytes);
      if (!files) continue;
      AnalysisOptions ao;
      ao.internal_long_side = kResolution;
      auto a = Engine::analyse(files->input(), ao, Limits{}, Deadline::never());
      if (!a) {
        ADD_FAILURE() << path << ": " << a.error().public_message;
        continue;
      }
      out.push_back({path.parent_path().parent_path().filename().string(), std::move(a).value()});
    }
    return out;
  }();
  return all;
}

TEST(EngineCorpus, BpReachesTheExactOptimumWhereExactIsFeasible) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  int graphs = 0, exact_feasible = 0, matched = 0;
  double worst_gap = 0;
  std::string worst;
  for (const auto& m : corpusAnalyses()) {
    for (double s : {0.0, 0.5, 1.0}) {
      LayoutOptions lo;
      lo.width_px = widthForScale(s, 5.0, kResolution);
      ++graphs;
      if (m.analysis.graph.patches.size() > lo.exact_max_variables) continue;
      ++exact_feasible;
      LayoutOptions bp = lo;
      bp.force_bp = true;
      const Labels by_bp = optimizeLayout(m.analysis.graph, m.analysis.shapes(), bp);
      const Labels exact = solveExact(m.analysis.graph, m.analysis.shapes(), lo);
      const double gap = (exact.energy - by_bp.energy) / std::max(1e-12, std::abs(exact.energy));
      EXPECT_LE(by_bp.energy, exact.energy + 1e-9 * std::abs(exact.energy)) << m.name;
      if (gap <= 1e-9) ++matched;
      if (gap > worst_gap) {
        worst_gap = gap;
        worst = m.name + " s=" + std::to_string(s);
      }
    }
  }
  std::printf("[bp-vs-exact] %d graphs, %d small enough for the exact solver, BP optimal on %d, worst gap %.3g%% (%s)\n",
              graphs, exact_feasible, matched, 100 * worst_gap, worst.c_str());
  EXPECT_GT(exact_feasible, 10);
  EXPECT_EQ(matched, exact_feasible);
}

TEST(EngineCorpus, ScaleChangesLabelsOrHalosOnMostMultiComponentModels) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  int multi = 0, differ = 0;
  std::string same;
  for (const auto& m : corpusAnalyses()) {
    if (m.analysis.model().components.size() < 2 || m.analysis.graph.patches.size() < 2) continue;
    ++multi;
    LayoutOptions large, small;
    large.width_px = widthForScale(1.0, 5.0, kResolution);
    small.width_px = widthForScale(0.0, 5.0, kResolution);
    const Labels a = optimizeLayout(m.analysis.graph, m.analysis.shapes(), large);
    const Labels b = optimizeLayout(m.analysis.graph, m.analysis.shapes(), small);
    if (a.color != b.color || a.halo != b.halo) ++differ;
    else same += " " + m.name;
  }
  std::printf("[scale] %d multi-component models, %d differ between s=0 and s=1; same:%s\n", multi, differ,
              same.c_str());
  EXPECT_GT(multi, 10);
  EXPECT_GE(2 * differ, multi);
}

TEST(EngineCorpus, EveryEncoderDecodesAtTheRequestedSize) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  for (const auto& m : corpusAnalyses()) {
    std::vector<OutputRequest> reqs;
    for (Format f : {Format::kPng, Format::kGray, Format::kSvg}) {
      OutputRequest r;
      r.format = f;
      r.width = 96;
      r.height = 64;
      r.width_px = widthForSize(96, kResolution, 5);
      reqs.push_back(r);
    }
    auto outs = Engine::renderAll(m.analysis, reqs, Limits{}, Deadline::never());
    ASSERT_TRUE(outs.ok()) << m.name;
    for (int i = 0; i < 2; ++i) {
      cv::Mat img = cv::imdecode((*outs)[i].bytes, cv::IMREAD_UNCHANGED);
      ASSERT_FALSE(img.empty()) << m.name;
      EXPECT_EQ(img.cols, 96) << m.name;
      EXPECT_EQ(img.rows, 64) << m.name;
    }
    const std::string svg((*outs)[2].bytes.begin(), (*outs)[2].bytes.end());
    EXPECT_NE(svg.find("viewBox=\"0 0 96 64\""), std::string::npos) << m.name;
    EXPECT_NE(svg.find("</svg>"), std::string::npos) << m.name;
  }
}

// Golden images: set BWTHUMB_REGENERATE_GOLDEN=1 to rewrite tests/golden/*.png after an intended
// change (and look at them before committing).
TEST(EngineCorpus, GoldenImages) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  const bool regenerate = std::getenv("BWTHUMB_REGENERATE_GOLDEN") != nullptr;
  const fs::path dir = fs::path(BWTHUMB_SOURCE_DIR) / "tests" / "golden";
  const std::vector<std::string> kModels{"BoxAnimated", "CesiumMilkTruck", "TrafficLight", "SheenChair",
                                         "2CylinderEngine", "LightsPunctualLamp"};
  int compared = 0;
  for (const auto& m : corpusAnalyses()) {
    if (std::find(kModels.begin(), kModels.end(), m.name) == kModels.end()) continue;
    OutputRequest r;
    r.format = Format::kPng;
    r.width = r.height = 256;
    r.width_px = widthForSize(256, kResolution, 5);
    auto out = Engine::renderOutput(m.analysis, r, Limits{}, Deadline::never());
    ASSERT_TRUE(out.ok()) << m.name;
    const fs::path golden = dir / (m.name + "-256.png");
    if (regenerate) {
      test::writeFileBytes(golden, out->bytes);
      continue;
    }
    ASSERT_TRUE(fs::exists(golden)) << golden << " missing: run with BWTHUMB_REGENERATE_GOLDEN=1";
    cv::Mat want = cv::imread(golden.string(), cv::IMREAD_GRAYSCALE);
    cv::Mat got = cv::imdecode(out->bytes, cv::IMREAD_GRAYSCALE);
    ASSERT_EQ(want.size(), got.size()) << m.name;
    cv::Mat diff;
    cv::bitwise_xor(want > 127, got > 127, diff);
    const double xor_fraction = cv::countNonZero(diff) / static_cast<double>(diff.total());
    std::printf("[golden] %s: XOR %.4f%%\n", m.name.c_str(), 100 * xor_fraction);
    EXPECT_LE(xor_fraction, 0.01) << m.name << ": differs from " << golden
                                  << " (regenerate with BWTHUMB_REGENERATE_GOLDEN=1 if intended)";
    test::writeFileBytes(test::outputDir("golden") / (m.name + "-256.png"), out->bytes);
    ++compared;
  }
  if (!regenerate) {
    EXPECT_EQ(compared, static_cast<int>(kModels.size()));
  }
}

}  // namespace
}  // namespace bwthumb::engine
