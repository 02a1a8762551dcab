// SPDX-License-Identifier: GPL-3.0-or-later
// Layout stage (paper §6, Eq. 1-13, §6.4): hand-built patch graphs with exact expectations,
// exact solver vs brute force, BP+ICM vs exact on seeded random graphs.
#include "bwthumb/styles/bw/layout.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <map>
#include <random>
#include <set>

#include "random_patch_graph.h"

namespace bwthumb::engine {
namespace {

Patch makePatch(uint32_t component, double area, double max_dt_px, double perimeter_px = 100,
                double background_px = 0) {
  Patch p;
  p.component = component;
  p.area = area;
  p.max_dt_px = max_dt_px;
  p.perimeter_px = perimeter_px;
  p.background_px = background_px;
  return p;
}

Boundary makeBoundary(uint32_t front, uint32_t back, double length, double depth_diff) {
  Boundary b;
  b.front = front;
  b.back = back;
  b.length = length;
  b.depth_diff = depth_diff;
  return b;
}

// One class per component (no congruence).
ShapeGraph uniqueShapes(uint32_t components) {
  ShapeGraph s;
  for (uint32_t c = 0; c < components; ++c) {
    s.component_class.push_back(c);
    s.classes.push_back({c});
  }
  return s;
}

ShapeGraph shapesFromClasses(const std::vector<uint32_t>& component_class) {
  ShapeGraph s;
  s.component_class = component_class;
  for (uint32_t c = 0; c < component_class.size(); ++c) {
    if (component_class[c] >= s.classes.size()) s.classes.resize(component_class[c] + 1);
    s.classes[component_class[c]].push_back(c);
  }
  return s;
}

uint32_t freeVariables(const PatchGraph& g, const LayoutOptions& o) {
  uint32_t n = 0;
  for (const Patch& p : g.patches) n += o.fixed.count(p.component) ? 0 : 1;
  return n;
}

// Best labelling by enumerating every colouring of the free patches; each halo is chosen per
// triplet (it appears in no other term), enabled only when strictly better (Table 1).
double bruteForce(const PatchGraph& g, const ShapeGraph& s, const LayoutOptions& o) {
  std::vector<uint32_t> free_patches;
  Labels labels;
  labels.color.assign(g.patches.size(), kBlack);
  for (uint32_t p = 0; p < g.patches.size(); ++p) {
    const auto it = o.fixed.find(g.patches[p].component);
    if (it == o.fixed.end()) {
      free_patches.push_back(p);
    } else {
      labels.color[p] = it->second;
    }
  }
  std::vector<TripletScores> scores;
  for (uint32_t b = 0; b < g.boundaries.size(); ++b) scores.push_back(tripletScores(g, b, o));
  labels.halo.assign(g.boundaries.size(), 0);
  double best = -std::numeric_limits<double>::infinity();
  for (uint64_t mask = 0; mask < (uint64_t{1} << free_patches.size()); ++mask) {
    for (size_t k = 0; k < free_patches.size(); ++k) {
      labels.color[free_patches[k]] = (mask >> k) & 1 ? kWhite : kBlack;
    }
    for (size_t b = 0; b < g.boundaries.size(); ++b) {
      const bool same = labels.color[g.boundaries[b].front] == labels.color[g.boundaries[b].back];
      labels.halo[b] =
          same ? scores[b].halo > scores[b].merge : scores[b].invalid > scores[b].contrast;
    }
    best = std::max(best, layoutEnergy(g, s, labels, o));
  }
  return best;
}

// --- Scores
// ---------------------------------------------------------------------------------------

TEST(LayoutScores, TripletScoresMatchEquations2To9) {
  PatchGraph g;
  g.patches = {makePatch(0, 0.3, 10), makePatch(1, 0.5, 20)};
  g.boundaries = {makeBoundary(0, 1, 0.4, 0.25)};
  LayoutOptions o;  // Width = 5
  TripletScores s = tripletScores(g, 0, o);
  // ScaleContrast = 1 - 5 / min(20, 40) = 0.75; Relative = 0.4 * min(0.3, 0.5) = 0.12.
  EXPECT_NEAR(s.contrast, 0.75 * 0.12 * (1 - 0.25) * 1.0, 1e-15);
  // ScaleHalo = 1 - 5 / min(10, 20) = 0.5.
  EXPECT_NEAR(s.halo, 0.5 * 0.12 * 0.25, 1e-15);
  EXPECT_EQ(s.merge, 1e-8);
  EXPECT_EQ(s.invalid, 0.0);

  // Inclusion (Eq. 5) multiplies contrast by W_I, in either direction (D-layout-3).
  g.inclusions = {{1, 0}};
  s = tripletScores(g, 0, o);
  EXPECT_NEAR(s.contrast, 0.75 * 0.12 * 0.75 * 1.5, 1e-15);
  EXPECT_NEAR(s.halo, 0.5 * 0.12 * 0.25, 1e-15);
  g.inclusions = {{0, 1}};
  EXPECT_NEAR(tripletScores(g, 0, o).contrast, 0.75 * 0.12 * 0.75 * 1.5, 1e-15);

  // Width at the patch scale: D = 4 gives ScaleHalo = max(0, 1 - 5/4) = 0 and
  // ScaleContrast = 1 - 5/8; D = 2 switches contrast off too.
  g.inclusions.clear();
  g.patches[0].max_dt_px = 4;
  s = tripletScores(g, 0, o);
  EXPECT_EQ(s.halo, 0.0);
  EXPECT_NEAR(s.contrast, 0.375 * 0.12 * 0.75, 1e-15);
  g.patches[0].max_dt_px = 2;
  s = tripletScores(g, 0, o);
  EXPECT_EQ(s.contrast, 0.0);
  EXPECT_EQ(s.halo, 0.0);
  g.patches[0].max_dt_px = 0;  // degenerate width: nothing activates
  EXPECT_EQ(tripletScores(g, 0, o).contrast, 0.0);
}

TEST(LayoutEnergy, MatchesHandComputedEquation1) {
  // 0: large, touches background; 1, 2: congruent (class 1), 1 in front of 0, 2 in front of 0.
  PatchGraph g;
  g.patches = {makePatch(0, 0.6, 50, 200, 100), makePatch(1, 0.2, 20), makePatch(2, 0.1, 10)};
  g.boundaries = {makeBoundary(1, 0, 0.5, 0.0), makeBoundary(2, 0, 1.0, 0.5)};
  const ShapeGraph s = shapesFromClasses({0, 1, 1});
  LayoutOptions o;
  Labels l;
  l.color = {kBlack, kWhite, kBlack};
  l.halo = {0, 1};
  double fn = 0, fc = 0, fb = 0;
  const double f = layoutEnergy(g, s, l, o, &fn, &fc, &fb);
  // B0: contrast = (1 - 5/40) * 0.5 * 0.2 * 1 = 0.0875. B1: halo = (1 - 5/10) * 1.0 * 0.1 * 0.5.
  EXPECT_NEAR(fn, 0.0875 + 0.025, 1e-15);
  EXPECT_EQ(fc, 0.0);  // patches 1 and 2 differ
  EXPECT_NEAR(fb, (100.0 / 200.0) * 0.6, 1e-15);
  EXPECT_NEAR(f, 1.0 * fn + 1.0 * fc + 5.0 * fb, 1e-15);

  l.color = {kBlack, kBlack, kBlack};
  l.halo = {1, 0};  // halo on B0 (halo score 0), merge on B1
  layoutEnergy(g, s, l, o, &fn, &fc, &fb);
  EXPECT_NEAR(fn, 0.0 + 1e-8, 1e-18);
  EXPECT_NEAR(fc, 0.1, 1e-15);
  l.color = {kWhite, kBlack, kBlack};  // both halos invalid (score 0); white touches background
  l.halo = {1, 1};
  layoutEnergy(g, s, l, o, &fn, &fc, &fb);
  EXPECT_EQ(fn, 0.0);
  EXPECT_NEAR(fc, 0.1, 1e-15);
  EXPECT_EQ(fb, 0.0);
}

TEST(LayoutEnergy, ConsistencySumsAllPairsOfAClass) {
  test::RandomGraphOptions ro;
  ro.patches = 60;
  ro.classes_ratio = 0.2;
  const test::RandomGraph rg = test::makeRandomGraph(7, ro);
  std::mt19937 rng(11);
  Labels l;
  for (size_t p = 0; p < rg.graph.patches.size(); ++p) l.color.push_back(rng() & 1);
  l.halo.assign(rg.graph.boundaries.size(), 0);
  double fc = 0;
  layoutEnergy(rg.graph, rg.shapes, l, LayoutOptions{}, nullptr, &fc, nullptr);
  double expected = 0;
  const auto& ps = rg.graph.patches;
  for (size_t m = 0; m < ps.size(); ++m) {
    for (size_t n = m + 1; n < ps.size(); ++n) {
      if (rg.shapes.component_class[ps[m].component] ==
              rg.shapes.component_class[ps[n].component] &&
          l.color[m] == l.color[n]) {
        expected += std::min(ps[m].area, ps[n].area);
      }
    }
  }
  EXPECT_NEAR(fc, expected, 1e-12);

  // A component missing from the shape graph is congruent only to itself.
  PatchGraph g;
  g.patches = {makePatch(5, 0.2, 10), makePatch(5, 0.3, 10), makePatch(6, 0.4, 10)};
  Labels all_black{{kBlack, kBlack, kBlack}, {}};
  layoutEnergy(g, ShapeGraph{}, all_black, LayoutOptions{}, nullptr, &fc, nullptr);
  EXPECT_NEAR(fc, 0.2, 1e-15);
}

// --- Labelling of analytic scenes
// -----------------------------------------------------------------

TEST(LayoutOptimize, SinglePatchTouchingBackgroundIsBlack) {
  PatchGraph g;
  g.patches = {makePatch(0, 1.0, 80, 400, 400)};
  const Labels l = optimizeLayout(g, uniqueShapes(1), LayoutOptions{});
  ASSERT_EQ(l.color.size(), 1u);
  EXPECT_EQ(l.color[0], kBlack);
  EXPECT_EQ(l.stats.solver, "trivial");
  EXPECT_NEAR(l.energy, 5.0 * 1.0 * 1.0, 1e-15);
  EXPECT_NEAR(l.energy_background, 1.0, 1e-15);
}

TEST(LayoutOptimize, NoPatchesIsTrivial) {
  const Labels l = optimizeLayout(PatchGraph{}, ShapeGraph{}, LayoutOptions{});
  EXPECT_TRUE(l.color.empty());
  EXPECT_TRUE(l.halo.empty());
  EXPECT_EQ(l.energy, 0.0);
  EXPECT_EQ(l.stats.solver, "trivial");
  EXPECT_EQ(l.stats.variables, 0u);
}

TEST(LayoutOptimize, SideBySidePatchesTouchingBackgroundAreBothBlack) {
  PatchGraph g;
  g.patches = {makePatch(0, 0.5, 60, 300, 150), makePatch(1, 0.5, 60, 300, 150)};
  g.boundaries = {makeBoundary(0, 1, 0.3, 0.0)};  // contrast-friendly boundary
  for (bool force_bp : {false, true}) {
    LayoutOptions o;
    o.force_bp = force_bp;
    const Labels l = optimizeLayout(g, uniqueShapes(2), o);
    EXPECT_EQ(l.color[0], kBlack);
    EXPECT_EQ(l.color[1], kBlack);
    EXPECT_EQ(l.halo[0], 0);  // d = 0: no halo score, merge
    EXPECT_EQ(l.stats.solver, force_bp ? "bp" : "exact");
  }
}

// Large box (touching background) behind a small box that it surrounds.
PatchGraph boxInFrontOfBox(double small_dt_px, double depth_diff, bool inclusion) {
  PatchGraph g;
  g.patches = {makePatch(0, 0.8, 100, 400, 200), makePatch(1, 0.2, small_dt_px, 150, 0)};
  g.boundaries = {makeBoundary(1, 0, 1.0, depth_diff)};
  if (inclusion) g.inclusions = {{0, 1}};
  return g;
}

TEST(LayoutOptimize, DepthGapGivesHaloOnSameColours) {
  const PatchGraph g = boxInFrontOfBox(30, 0.8, false);
  for (bool force_bp : {false, true}) {
    LayoutOptions o;
    o.force_bp = force_bp;
    const Labels l = optimizeLayout(g, uniqueShapes(2), o);
    EXPECT_EQ(l.color[0], kBlack);
    EXPECT_EQ(l.color[1], kBlack);
    EXPECT_EQ(l.halo[0], 1);
    // halo = (1 - 5/30) * 1.0 * 0.2 * 0.8; background = 5 * 0.5 * 0.8.
    EXPECT_NEAR(l.energy, (1 - 5.0 / 30) * 0.2 * 0.8 + 5 * 0.5 * 0.8, 1e-14);
  }
}

TEST(LayoutOptimize, HollowWithoutDepthGapGivesContrast) {
  const PatchGraph g = boxInFrontOfBox(30, 0.0, true);
  for (bool force_bp : {false, true}) {
    LayoutOptions o;
    o.force_bp = force_bp;
    const Labels l = optimizeLayout(g, uniqueShapes(2), o);
    EXPECT_EQ(l.color[0], kBlack);
    EXPECT_EQ(l.color[1], kWhite);
    EXPECT_EQ(l.halo[0], 0);
    // contrast = (1 - 5/60) * 1.0 * 0.2 * 1 * W_I.
    EXPECT_NEAR(l.energy_neighbor, (1 - 5.0 / 60) * 0.2 * 1.5, 1e-15);
  }
}

TEST(LayoutOptimize, ScaleDecidesWhetherHaloIsPossible) {
  // D(P) = 4 < Width = 5: ScaleHalo = 0, so the depth gap cannot be shown as a halo; contrast
  // ((1 - 5/8) > 0) is the best remaining choice.
  {
    const PatchGraph g = boxInFrontOfBox(4, 0.8, false);
    const Labels l = optimizeLayout(g, uniqueShapes(2), LayoutOptions{});
    EXPECT_EQ(l.color[0], kBlack);
    EXPECT_EQ(l.color[1], kWhite);
    EXPECT_EQ(l.halo[0], 0);
  }
  // The same geometry (D = 30) at two scales: Width 5 -> halo, Width 35 -> contrast (§6.3).
  const PatchGraph g = boxInFrontOfBox(30, 0.8, false);
  LayoutOptions o;
  o.width_px = 5;
  Labels l = optimizeLayout(g, uniqueShapes(2), o);
  EXPECT_EQ(l.color[1], kBlack);
  EXPECT_EQ(l.halo[0], 1);
  o.width_px = 35;
  l = optimizeLayout(g, uniqueShapes(2), o);
  EXPECT_EQ(l.color[1], kWhite);
  EXPECT_EQ(l.halo[0], 0);
  // Width 70: neither contrast (2D = 60 < 70) nor halo: merge.
  o.width_px = 70;
  l = optimizeLayout(g, uniqueShapes(2), o);
  EXPECT_EQ(l.color[1], kBlack);
  EXPECT_EQ(l.halo[0], 0);
  EXPECT_NEAR(l.energy_neighbor, 1e-8, 1e-20);
}

// Body (touching background) with four congruent legs in front of it; three legs sit flush
// (contrast), one with a depth gap (halo).
PatchGraph bodyWithLegs() {
  PatchGraph g;
  g.patches.push_back(makePatch(0, 0.5, 100, 400, 200));
  for (uint32_t k = 1; k <= 4; ++k) {
    g.patches.push_back(makePatch(k, 0.1, 30));
    g.boundaries.push_back(makeBoundary(k, 0, 1.0, k == 4 ? 0.9 : 0.0));
  }
  return g;
}

TEST(LayoutOptimize, CongruentLegsGetOneColour) {
  const PatchGraph g = bodyWithLegs();
  const ShapeGraph s = shapesFromClasses({0, 1, 1, 1, 1});
  for (bool force_bp : {false, true}) {
    LayoutOptions o;
    o.force_bp = force_bp;
    const Labels l = optimizeLayout(g, s, o);
    EXPECT_EQ(l.color[0], kBlack);
    for (uint32_t k = 1; k <= 4; ++k) EXPECT_EQ(l.color[k], kWhite) << "leg " << k;
    EXPECT_NEAR(l.energy_consistency, 6 * 0.1, 1e-15);
  }
  // Without the consistency term the odd leg prefers the halo.
  LayoutOptions o;
  o.w_c = 0;
  const Labels l = optimizeLayout(g, s, o);
  EXPECT_EQ(l.color[1], kWhite);
  EXPECT_EQ(l.color[4], kBlack);
  EXPECT_EQ(l.halo[3], 1);
}

TEST(LayoutOptimize, FixedComponentKeepsItsColour) {
  // §6.4: the background wants patch 0 black; the user fixes it white.
  PatchGraph g;
  g.patches = {makePatch(0, 1.0, 80, 400, 400)};
  LayoutOptions o;
  o.fixed[0] = kWhite;
  Labels l = optimizeLayout(g, uniqueShapes(1), o);
  EXPECT_EQ(l.color[0], kWhite);
  EXPECT_EQ(l.energy, 0.0);
  EXPECT_EQ(l.stats.variables, 0u);

  // Fixed leg 4 black: the free legs follow it through consistency (against three contrasts)
  // only partly; every fixed patch keeps its colour in both solvers, and both agree.
  const PatchGraph legs = bodyWithLegs();
  const ShapeGraph s = shapesFromClasses({0, 1, 1, 1, 1});
  o.fixed.clear();
  o.fixed[0] = kWhite;  // body fixed white against the background term
  o.fixed[4] = kBlack;
  const Labels exact = optimizeLayout(legs, s, o);
  o.force_bp = true;
  const Labels bp = optimizeLayout(legs, s, o);
  for (const Labels* r : {&exact, &bp}) {
    EXPECT_EQ(r->color[0], kWhite);
    EXPECT_EQ(r->color[4], kBlack);
    EXPECT_EQ(r->stats.variables, 3u);
  }
  EXPECT_EQ(exact.energy, bp.energy);
  EXPECT_NEAR(exact.energy, bruteForce(legs, s, o), 0.0);
}

TEST(LayoutOptimize, IsolatedPatchesUseTrivialSolver) {
  PatchGraph g;
  g.patches = {makePatch(0, 0.5, 10, 100, 50), makePatch(1, 0.5, 10, 100, 0)};
  const Labels l = optimizeLayout(g, uniqueShapes(2), LayoutOptions{});
  EXPECT_EQ(l.stats.solver, "trivial");
  EXPECT_EQ(l.color[0], kBlack);
  EXPECT_EQ(l.color[1], kBlack);  // no preference: black
}

TEST(LayoutOptimize, NonFiniteInputStillTerminates) {
  PatchGraph g = bodyWithLegs();
  g.patches[2].area = std::numeric_limits<double>::quiet_NaN();
  g.boundaries[0].length = std::numeric_limits<double>::infinity();
  const ShapeGraph s = shapesFromClasses({0, 1, 1, 1, 1});
  for (bool force_bp : {false, true}) {
    LayoutOptions o;
    o.force_bp = force_bp;
    const Labels l = optimizeLayout(g, s, o);
    EXPECT_EQ(l.color.size(), 5u);
    EXPECT_EQ(l.halo.size(), 4u);
  }
}

// --- Solvers on random graphs
// ---------------------------------------------------------------------

test::RandomGraph randomCase(uint32_t seed, uint32_t min_patches, uint32_t max_patches,
                             LayoutOptions& o) {
  std::mt19937 rng(seed * 7919u + 17u);
  test::RandomGraphOptions ro;
  ro.patches = std::uniform_int_distribution<uint32_t>(min_patches, max_patches)(rng);
  ro.components_ratio = std::uniform_real_distribution<double>(0.3, 1.0)(rng);
  ro.classes_ratio = std::uniform_real_distribution<double>(0.2, 1.0)(rng);
  test::RandomGraph rg = test::makeRandomGraph(seed, ro);
  o = LayoutOptions{};
  o.width_px = std::uniform_real_distribution<double>(3.0, 20.0)(rng);
  if (rng() % 4 == 0) o.fixed[rng() % rg.components] = rng() % 2 ? kWhite : kBlack;
  return rg;
}

TEST(LayoutSolvers, ExactEqualsBruteForce) {
  int cases = 0;
  for (uint32_t seed = 1; seed <= 150; ++seed) {
    LayoutOptions o;
    const test::RandomGraph rg = randomCase(seed, 2, 12, o);
    if (freeVariables(rg.graph, o) > 12) continue;
    const Labels exact = solveExact(rg.graph, rg.shapes, o);
    EXPECT_EQ(exact.energy, bruteForce(rg.graph, rg.shapes, o)) << "seed " << seed;
    EXPECT_EQ(exact.stats.solver, "exact");
    EXPECT_NEAR(exact.energy,
                o.w_n * exact.energy_neighbor + o.w_c * exact.energy_consistency +
                    o.w_b * exact.energy_background,
                1e-12);
    ++cases;
  }
  EXPECT_GE(cases, 100);
}

TEST(LayoutSolvers, BeliefPropagationMatchesExactOnMostGraphs) {
  int cases = 0, matched = 0;
  double worst_gap = 0;
  for (uint32_t seed = 1; seed <= 300; ++seed) {
    LayoutOptions o;
    const test::RandomGraph rg = randomCase(seed, 6, 20, o);
    const Labels exact = solveExact(rg.graph, rg.shapes, o);
    o.force_bp = true;
    const Labels bp = optimizeLayout(rg.graph, rg.shapes, o);
    if (bp.stats.solver != "trivial") {  // e.g. every patch fixed
      EXPECT_EQ(bp.stats.solver, "bp");
      EXPECT_GT(bp.stats.iterations, 0u);
    }
    const double tol = 1e-12 * std::max(1.0, std::abs(exact.energy));
    EXPECT_LE(bp.energy, exact.energy + tol) << "seed " << seed;
    const double gap = (exact.energy - bp.energy) / std::max(1e-300, std::abs(exact.energy));
    if (std::abs(exact.energy - bp.energy) <= tol) ++matched;
    worst_gap = std::max(worst_gap, gap);
    ++cases;
  }
  std::cout << "[ layout ] BP+ICM matched exact on " << matched << "/" << cases
            << " graphs; worst relative gap " << worst_gap << "\n";
  EXPECT_GE(matched, cases * 9 / 10);
}

TEST(LayoutSolvers, DefaultPathUsesExactWhenSmall) {
  LayoutOptions o;
  const test::RandomGraph rg = randomCase(5, 10, 10, o);
  o.fixed.clear();
  const Labels l = optimizeLayout(rg.graph, rg.shapes, o);
  EXPECT_EQ(l.stats.solver, "exact");
  EXPECT_EQ(l.stats.variables, 10u);
  EXPECT_GT(l.stats.nodes_explored, 0u);
  EXPECT_EQ(l.energy, solveExact(rg.graph, rg.shapes, o).energy);
}

TEST(LayoutSolvers, LargeGraphsAreDeterministicAndLocallyOptimal) {
  for (bool single_class : {false, true}) {
    test::RandomGraphOptions ro;
    ro.patches = single_class ? 1500 : 400;
    ro.single_class = single_class;
    const test::RandomGraph rg = test::makeRandomGraph(99, ro);
    const LayoutOptions o;
    const Labels a = optimizeLayout(rg.graph, rg.shapes, o);
    const Labels b = optimizeLayout(rg.graph, rg.shapes, o);
    EXPECT_EQ(a.stats.solver, "bp");
    EXPECT_EQ(a.color, b.color);
    EXPECT_EQ(a.halo, b.halo);
    EXPECT_EQ(a.energy, b.energy);
    EXPECT_EQ(a.energy, layoutEnergy(rg.graph, rg.shapes, a, o));
    // No single colour flip (with its halos re-chosen) increases Eq. 1 (ICM pass).
    std::vector<TripletScores> scores;
    for (uint32_t k = 0; k < rg.graph.boundaries.size(); ++k) {
      scores.push_back(tripletScores(rg.graph, k, o));
    }
    const uint32_t checks = std::min<uint32_t>(120, static_cast<uint32_t>(a.color.size()));
    for (uint32_t p = 0; p < checks; ++p) {
      Labels f = a;
      f.color[p] = static_cast<uint8_t>(1 - f.color[p]);
      for (size_t k = 0; k < rg.graph.boundaries.size(); ++k) {
        const Boundary& bd = rg.graph.boundaries[k];
        const bool same = f.color[bd.front] == f.color[bd.back];
        f.halo[k] =
            same ? scores[k].halo > scores[k].merge : scores[k].invalid > scores[k].contrast;
      }
      EXPECT_LE(layoutEnergy(rg.graph, rg.shapes, f, o), a.energy + 1e-12) << "patch " << p;
    }
  }
}

// D-quality-6: with tie_congruent, every congruence class whose members are one free patch each
// has one colour, and the result is never worse than forcing either colour on a split class.
TEST(Layout, TieCongruentGivesSinglePatchClassesOneColour) {
  int split_before = 0;
  for (uint32_t seed = 1; seed <= 40; ++seed) {
    test::RandomGraphOptions ro;
    ro.patches = 18;
    ro.components_ratio = 1.0;  // one patch per component
    ro.classes_ratio = 0.4;
    const test::RandomGraph rg = test::makeRandomGraph(seed, ro);
    LayoutOptions o;
    const Labels paper = optimizeLayout(rg.graph, rg.shapes, o);
    o.tie_congruent = true;
    const Labels tied = optimizeLayout(rg.graph, rg.shapes, o);
    std::map<uint32_t, std::set<uint8_t>> paper_colours, tied_colours;
    std::map<uint32_t, int> patches_of_component;
    for (const Patch& p : rg.graph.patches) ++patches_of_component[p.component];
    for (uint32_t p = 0; p < rg.graph.patches.size(); ++p) {
      const uint32_t c = rg.graph.patches[p].component;
      if (patches_of_component[c] != 1 || c >= rg.shapes.component_class.size()) continue;
      paper_colours[rg.shapes.component_class[c]].insert(paper.color[p]);
      tied_colours[rg.shapes.component_class[c]].insert(tied.color[p]);
    }
    for (const auto& [cls, colours] : tied_colours) EXPECT_EQ(colours.size(), 1u) << "seed " << seed;
    for (const auto& [cls, colours] : paper_colours) split_before += colours.size() > 1;
    EXPECT_NEAR(tied.energy, layoutEnergy(rg.graph, rg.shapes, tied, o), 1e-9);
  }
  EXPECT_GT(split_before, 0) << "the random graphs never split a class; the test checks nothing";
}

}  // namespace
}  // namespace bwthumb::engine
