// SPDX-License-Identifier: GPL-3.0-or-later
// Prepare once, render styles: the ray scene's queries on analytic scenes, a Prepared shared by
// several renders giving the bytes of fresh runs, and the Prepared cache.
#include <gtest/gtest.h>

#include <random>
#include <thread>

#include "bwthumb/api/job_runner.h"
#include "bwthumb/engine.h"
#include "scenes.h"
#include "synthetic_gltf.h"

namespace bwthumb::engine {
namespace {

std::shared_ptr<const Prepared> prepareScene(const test::GltfFile& file, unsigned threads = 1) {
  PrepareOptions options;
  options.threads = threads;
  auto p = Engine::prepare(file.input(), options, Limits{}, Deadline::never());
  EXPECT_TRUE(p.ok()) << (p.ok() ? "" : p.error().internal_message);
  return p.ok() ? *p : nullptr;
}

// The unit cube [-1,1]^3 normalises to itself.
TEST(RayScene, HitsTheCubeWhereGeometrySaysAndVotesInsideOutside) {
  auto file = test::writeGltf(test::unitCube(), {});
  auto prepared = prepareScene(file);
  ASSERT_TRUE(prepared);
  auto scene = prepared->rayScene(BuildQuality::kLow, Deadline::never());
  ASSERT_TRUE(scene.ok());
  EXPECT_EQ(scene->model(), &prepared->model);

  // From +Z 5 units away straight at the centre: the face z = 1 at t = 4.
  const RayHit hit = scene->intersect(Ray{{0.1f, 0.2f, 5.0f}, {0, 0, -1}});
  ASSERT_TRUE(hit.hit());
  EXPECT_NEAR(hit.t, 4.0f, 1e-5);
  const Vec3 n = normalize(hit.normal.toDouble());
  EXPECT_NEAR(std::abs(n.z), 1.0, 1e-6);
  EXPECT_FALSE(scene->intersect(Ray{{3, 3, 5}, {0, 0, -1}}).hit());
  EXPECT_TRUE(scene->occluded(Ray{{0, 0, 5}, {0, 0, -1}}));
  EXPECT_FALSE(scene->occluded(Ray{{0, 0, 5}, {0, 0, -1}, 0.0f, 3.9f}));  // stops short of the face

  // Batched casts equal single casts, packet tails included (13 rays: one full packet and 5).
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.5f, 1.5f);
  std::vector<Ray> rays;
  for (int i = 0; i < 13; ++i) rays.push_back(Ray{{u(rng), u(rng), 4.0f}, {u(rng) * 0.1f, u(rng) * 0.1f, -1.0f}});
  std::vector<RayHit> hits(rays.size());
  scene->intersect(rays, hits);
  for (size_t i = 0; i < rays.size(); ++i) {
    const RayHit one = scene->intersect(rays[i]);
    EXPECT_EQ(hits[i].triangle, one.triangle) << i;
    EXPECT_FLOAT_EQ(hits[i].t, one.t) << i;
  }

  EXPECT_TRUE(scene->inside(Vec3{0, 0, 0}));
  EXPECT_TRUE(scene->inside(Vec3{0.9, -0.9, 0.5}));
  EXPECT_FALSE(scene->inside(Vec3{1.5, 0, 0}));
  EXPECT_FALSE(scene->inside(Vec3{0, 3, 0}));

  // One BVH per quality, kept: the same scene comes back.
  auto again = prepared->rayScene(BuildQuality::kLow, Deadline::never());
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(&*again->model(), &*scene->model());
  EXPECT_GT(prepared->memoryBytes(), 0u);
}

TEST(RayScene, EmptySceneMissesEverything) {
  RayScene empty;
  EXPECT_TRUE(empty.empty());
  EXPECT_FALSE(empty.intersect(Ray{{0, 0, 5}, {0, 0, -1}}).hit());
  EXPECT_FALSE(empty.occluded(Ray{{0, 0, 5}, {0, 0, -1}}));
  EXPECT_FALSE(empty.inside(Vec3{0, 0, 0}));
}

std::vector<std::vector<uint8_t>> bytesOf(const std::vector<Output>& outputs) {
  std::vector<std::vector<uint8_t>> out;
  for (const auto& o : outputs) out.push_back(o.bytes);
  return out;
}

// One Prepared rendered at two sizes and two views, from two threads at once, gives the bytes
// of a fresh analyse + renderAll of each.
TEST(Prepared, SharedByRendersGivesTheBytesOfFreshRuns) {
  auto file = test::writeGltf(test::wheels(6), {});
  auto prepared = prepareScene(file, 2);
  ASSERT_TRUE(prepared);
  struct Case {
    double azimuth;
    int size;
  };
  const Case cases[] = {{35, 128}, {120, 64}};
  std::vector<std::vector<std::vector<uint8_t>>> shared(2), fresh(2);
  std::vector<std::jthread> threads;
  for (int k = 0; k < 2; ++k)
    threads.emplace_back([&, k] {
      bw::Request r;
      r.view.azimuth_deg = cases[k].azimuth;
      r.internal_long_side = 400;
      OutputRequest o;
      o.width = o.height = cases[k].size;
      o.width_px = widthForSize(cases[k].size, 400, 3);
      r.outputs = {o};
      auto result = Engine::render(prepared, StyleRequest{r}, Limits{}, Deadline::never());
      ASSERT_TRUE(result.ok());
      shared[k] = bytesOf(std::get<bw::Rendered>(*result).outputs);
    });
  threads.clear();
  for (int k = 0; k < 2; ++k) {
    AnalysisOptions ao;
    ao.view.azimuth_deg = cases[k].azimuth;
    ao.internal_long_side = 400;
    ao.render.threads = 1;
    auto a = Engine::analyse(file.input(), ao, Limits{}, Deadline::never());
    ASSERT_TRUE(a.ok());
    OutputRequest o;
    o.width = o.height = cases[k].size;
    o.width_px = widthForSize(cases[k].size, 400, 3);
    auto outs = Engine::renderAll(*a, {o}, Limits{}, Deadline::never());
    ASSERT_TRUE(outs.ok());
    fresh[k] = bytesOf(*outs);
    EXPECT_EQ(shared[k], fresh[k]) << "case " << k;
  }
  EXPECT_TRUE(prepared->complete());
}

// A view that sees nothing fails the B&W style, not prepare: prepare needs no view.
TEST(Prepared, PrepareNeedsNoView) {
  auto file = test::writeGltf(test::unitCube(), {});
  auto prepared = prepareScene(file);
  ASSERT_TRUE(prepared);
  auto shape = prepared->shapeAnalysis();
  ASSERT_TRUE(shape.ok());
  EXPECT_EQ((*shape)->shapes.component_class.size(), prepared->model.components.size());
  bw::Request r;
  r.view.distance = 0.5;  // inside the model: makeCamera refuses
  r.outputs = {OutputRequest{}};
  auto result = Engine::render(prepared, StyleRequest{r}, Limits{}, Deadline::never());
  EXPECT_FALSE(result.ok());
}

// An expired deadline during prepare fails it; nothing half-done is returned.
TEST(Prepared, ExpiredDeadlineFailsPrepare) {
  auto file = test::writeGltf(test::table(), {});
  auto p = Engine::prepare(file.input(), PrepareOptions{}, Limits{},
                           Deadline(Deadline::Clock::now() - std::chrono::seconds(1)));
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().code, ErrorCode::kDeadlineExceeded);
}

}  // namespace
}  // namespace bwthumb::engine

namespace bwthumb::api {
namespace {

TEST(PreparedCache, ReusesByKeyAndEvictsLeastRecentlyUsed) {
  auto a = test::writeGltf(test::unitCube(), {});
  auto b = test::writeGltf(test::table(), {});
  auto params = parseRenderParams({{"size", "64"}, {"format", "png"}});
  ASSERT_TRUE(params.ok());
  PreparedCache cache(size_t{64} << 20);
  JobOptions options;
  options.cache = &cache;
  options.model_hash = "cube";
  auto first = runJob(a.input(), *params, options, engine::Limits{}, engine::Deadline::never());
  ASSERT_TRUE(first.ok());
  EXPECT_FALSE(first->prepared_from_cache);
  auto other_size = parseRenderParams({{"size", "128"}, {"format", "png"}});
  auto second = runJob(a.input(), *other_size, options, engine::Limits{}, engine::Deadline::never());
  ASSERT_TRUE(second.ok());
  EXPECT_TRUE(second->prepared_from_cache);
  EXPECT_EQ(second->prepared.get(), first->prepared.get());
  for (const auto& t : second->timings) EXPECT_NE(t.name, "weld") << "a cached job does not weld";
  // Another scene index is another Prepared.
  auto scene0 = parseRenderParams({{"size", "64"}, {"format", "png"}, {"scene", "0"}});
  EXPECT_NE(preparedKey("cube", *scene0), preparedKey("cube", *params));
  EXPECT_EQ(cache.stats().hits, 1u);
  EXPECT_EQ(cache.stats().entries, 1u);

  // A budget for one entry: the second model evicts the first.
  JobOptions uncached;
  auto table = runJob(b.input(), *params, uncached, engine::Limits{}, engine::Deadline::never());
  ASSERT_TRUE(table.ok());
  const size_t entry = std::max(first->prepared->memoryBytes(), table->prepared->memoryBytes()) + 256;
  PreparedCache small(entry);
  small.put("a", first->prepared);
  EXPECT_TRUE(small.get("a"));
  small.put("b", table->prepared);
  EXPECT_TRUE(small.get("b"));
  EXPECT_FALSE(small.get("a"));
  EXPECT_EQ(small.stats().entries, 1u);
  PreparedCache off(0);
  off.put("a", first->prepared);
  EXPECT_FALSE(off.get("a"));
}

}  // namespace
}  // namespace bwthumb::api
