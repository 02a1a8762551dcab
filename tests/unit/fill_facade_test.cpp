// SPDX-License-Identifier: GPL-3.0-or-later
// The fill style through the facade and api/ (issue #17 item 5): Engine::render with a
// fill::Request (GLB, JSON, thumbnails from the stylized soup without re-parsing), the configured
// limits, and api::runJob's outputs and JSON document.
#include <gtest/gtest.h>

#include <cstring>
#include <nlohmann/json.hpp>

#include "bwthumb/api/job_runner.h"
#include "bwthumb/engine.h"
#include "scenes.h"
#include "synthetic_gltf.h"

namespace bwthumb::engine {
namespace {

std::shared_ptr<const Prepared> prepareScene(const test::SceneDesc& scene) {
  auto p = Engine::prepareSoup(test::toSoup(scene), PrepareOptions{}, Deadline::never());
  EXPECT_TRUE(p.ok());
  return p.ok() ? *p : nullptr;
}

fill::Request request(std::vector<Format> formats, uint32_t voxels = 48) {
  fill::Request r;
  r.options.resolution = voxels;
  r.view.internal_long_side = 320;
  for (Format f : formats) {
    OutputRequest o;
    o.format = f;
    o.width = o.height = 96;
    o.width_px = widthForSize(96, 320, 2.5);
    r.outputs.push_back(o);
  }
  return r;
}

TEST(FillFacade, GlbJsonAndThumbnailsInRequestOrder) {
  auto prepared = prepareScene(test::table());
  ASSERT_TRUE(prepared);
  auto rendered = Engine::render(prepared, request({Format::kPng, Format::kGlb, Format::kJson, Format::kSvg}),
                                 Limits{}, Deadline::never());
  ASSERT_TRUE(rendered.ok()) << rendered.error().internal_message;
  const auto& r = std::get<fill::Rendered>(*rendered);
  ASSERT_EQ(r.outputs.size(), 4u);
  EXPECT_EQ(r.outputs[0].media_type, "image/png");
  EXPECT_EQ(r.outputs[0].bytes[1], 'P');
  EXPECT_EQ(std::string(r.outputs[1].bytes.begin(), r.outputs[1].bytes.begin() + 4), "glTF");
  EXPECT_EQ(r.outputs[1].media_type, "model/gltf-binary");
  EXPECT_TRUE(r.outputs[2].bytes.empty());
  EXPECT_NE(std::string(r.outputs[3].bytes.begin(), r.outputs[3].bytes.end()).find("<svg"), std::string::npos);
  ASSERT_TRUE(r.stylized);
  EXPECT_EQ(r.stylized->segments.size(), 5u);  // the table's top and four legs
  // The thumbnails' model is the stylized one, not the input.
  ASSERT_TRUE(r.thumbnail_model);
  uint64_t stylized_triangles = 0;
  for (const auto& s : r.stylized->segments) stylized_triangles += s.mesh.triangles.size();
  EXPECT_EQ(r.thumbnail_model->model.triangles.size(), stylized_triangles);
  EXPECT_EQ(r.thumbnail_model->model.components.size() >= r.stylized->segments.size(), true);
  // The GLB bytes are those of writeGlb.
  auto direct = fill::writeGlb(*r.stylized);
  ASSERT_TRUE(direct.ok());
  EXPECT_EQ(*direct, r.outputs[1].bytes);
  bool timed = false;
  for (const auto& t : r.timings) timed |= t.name == "fill_distance_field";
  EXPECT_TRUE(timed);
}

TEST(FillFacade, NoThumbnailNoSecondModel) {
  auto prepared = prepareScene(test::boxOnBox());
  auto rendered = Engine::render(prepared, request({Format::kGlb}), Limits{}, Deadline::never());
  ASSERT_TRUE(rendered.ok());
  EXPECT_FALSE(std::get<fill::Rendered>(*rendered).thumbnail_model);
}

TEST(FillFacade, LimitsAreConfiguration) {
  auto prepared = prepareScene(test::boxOnBox());
  Limits l;
  l.max_fill_voxels = 32;
  auto voxels = Engine::render(prepared, request({Format::kGlb}, 48), l, Deadline::never());
  ASSERT_FALSE(voxels.ok());
  EXPECT_EQ(voxels.error().code, ErrorCode::kTooManyPixels);
  l = Limits{};
  l.max_fill_triangles = 100;
  auto triangles = Engine::render(prepared, request({Format::kGlb}), l, Deadline::never());
  ASSERT_FALSE(triangles.ok());
  EXPECT_EQ(triangles.error().code, ErrorCode::kTooManyTriangles);
  l = Limits{};
  l.max_fill_bytes = 1000;
  auto bytes = Engine::render(prepared, request({Format::kGlb}), l, Deadline::never());
  ASSERT_FALSE(bytes.ok());
  EXPECT_EQ(bytes.error().code, ErrorCode::kDecodedTooLarge);
  // Bad thumbnail boxes fail before the stylization.
  auto big = request({Format::kPng});
  big.outputs[0].width = 100000;
  auto box = Engine::render(prepared, big, Limits{}, Deadline::never());
  ASSERT_FALSE(box.ok());
  EXPECT_EQ(box.error().code, ErrorCode::kTooManyPixels);
  // The deadline is checked.
  auto late = Engine::render(prepared, request({Format::kGlb}), Limits{}, Deadline::after(std::chrono::milliseconds(-1)));
  ASSERT_FALSE(late.ok());
  EXPECT_EQ(late.error().code, ErrorCode::kDeadlineExceeded);
}

TEST(FillFacade, RunJobJsonHasRankingAndEvidencePerSegment) {
  const auto glb = test::writeGltf(test::table(), {});
  ModelInput input{ByteView(glb.model.data(), glb.model.size()), {}};
  auto params = api::parseRenderParams({{"style", "fill"}, {"format", "json,glb"}, {"voxels", "48"},
                                        {"segment_pattern", "1=tubes"}});
  ASSERT_TRUE(params.ok()) << params.error().public_message;
  auto job = api::runJob(input, *params, {}, Limits{}, Deadline::never());
  ASSERT_TRUE(job.ok()) << job.error().internal_message;
  ASSERT_EQ(api::outputCount(*job), 2u);
  EXPECT_EQ(api::outputFormat(*job, 1), Format::kGlb);
  ASSERT_NE(api::outputRequest(*job, 1), nullptr);
  const auto doc = nlohmann::json::parse(api::outputBody(*job, 0, -1));
  EXPECT_EQ(doc["style"], "fill");
  ASSERT_EQ(doc["segments"].size(), 5u);
  EXPECT_EQ(doc["segments"][1]["pattern"], "tubes");
  for (const auto& s : doc["segments"]) {
    EXPECT_EQ(s["ranking"].size(), static_cast<size_t>(fill::kPatternCount));
    EXPECT_EQ(s["evidence"]["eigenvalues"].size(), 3u);
    EXPECT_GT(s["evidence"]["interior_voxels"].get<uint64_t>(), 0u);
    EXPECT_EQ(s["params"]["origin"].size(), 3u);
  }
  // Congruent legs (segments 1-4) share the ranking of the first of them (D-fill-4).
  EXPECT_EQ(doc["segments"][2]["ranking"], doc["segments"][3]["ranking"]);
  bool stage = false;
  for (const auto& t : job->timings) stage |= t.name == "fill_ransac";
  EXPECT_TRUE(stage);
}

// D-fill-17: a second request for the same upload and fill parameters (another size, another
// format) takes the stylized model and its thumbnail preparation from the cache: no fill stage
// runs, the GLB is the same bytes; other fill parameters (another seed) stylize again.
TEST(FillFacade, SecondRequestReusesTheCachedStylizedModel) {
  const auto glb = test::writeGltf(test::table(), {});
  ModelInput input{ByteView(glb.model.data(), glb.model.size()), {}};
  api::PreparedCache cache(256u << 20);
  api::JobOptions options;
  options.cache = &cache;
  options.model_hash = "table-hash";
  auto run = [&](std::vector<std::pair<std::string, std::string>> query) {
    auto params = api::parseRenderParams(query);
    EXPECT_TRUE(params.ok()) << params.error().public_message;
    return api::runJob(input, *params, options, Limits{}, Deadline::never());
  };
  auto ran = [](const api::JobResult& job, const std::string& stage) {
    for (const auto& t : job.timings)
      if (t.name == stage) return true;
    return false;
  };
  auto first = run({{"style", "fill"}, {"format", "glb,png"}, {"size", "64"}, {"voxels", "48"}});
  ASSERT_TRUE(first.ok()) << first.error().internal_message;
  EXPECT_TRUE(ran(*first, "fill_distance_field"));
  auto second = run({{"style", "fill"}, {"format", "png,glb"}, {"size", "128"}, {"voxels", "48"}});
  ASSERT_TRUE(second.ok()) << second.error().internal_message;
  EXPECT_TRUE(second->prepared_from_cache);
  EXPECT_FALSE(ran(*second, "fill_distance_field"));
  EXPECT_FALSE(ran(*second, "fill_ransac"));
  const auto& a = std::get<fill::Rendered>(first->result);
  const auto& b = std::get<fill::Rendered>(second->result);
  EXPECT_EQ(a.stylized.get(), b.stylized.get());
  EXPECT_EQ(a.thumbnail_model.get(), b.thumbnail_model.get());  // its preparation came along
  EXPECT_EQ(api::outputBody(*first, 0, -1), api::outputBody(*second, 1, -1));  // the GLB
  const std::string png = api::outputBody(*second, 0, -1);
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png[1], 'P');
  auto other = run({{"style", "fill"}, {"format", "glb"}, {"voxels", "48"}, {"seed", "7"}});
  ASSERT_TRUE(other.ok());
  EXPECT_TRUE(ran(*other, "fill_distance_field"));
  EXPECT_NE(std::get<fill::Rendered>(other->result).stylized.get(), a.stylized.get());
  // The key holds every fill-only parameter and nothing of the view or the outputs.
  auto p1 = api::parseRenderParams({{"style", "fill"}, {"voxels", "48"}, {"size", "64"}});
  auto p2 = api::parseRenderParams({{"style", "fill"}, {"voxels", "48"}, {"size", "256"}, {"view", "auto"}});
  auto p3 = api::parseRenderParams({{"style", "fill"}, {"voxels", "64"}});
  ASSERT_TRUE(p1.ok() && p2.ok() && p3.ok());
  EXPECT_EQ(api::fillKey("k", *p1), api::fillKey("k", *p2));
  EXPECT_NE(api::fillKey("k", *p1), api::fillKey("k", *p3));
}

}  // namespace
}  // namespace bwthumb::engine

namespace bwthumb::engine::fill {
namespace {

// D-fill-11: the narrow band of each pattern gives the same mesh as a wide band.
TEST(FillBand, NarrowBandGivesTheSameMesh) {
  auto model = buildModel(test::toSoup(test::boxOnBox()), {});
  ASSERT_TRUE(model.ok());
  const ShapeGraph shapes = findCongruentComponents(*model, {}, Deadline::never());
  // A 3-voxel clipping band, a ring band, a growth band.
  for (Pattern p : {Pattern::kCrossedPlanes, Pattern::kRings, Pattern::kSplines}) {
    FillOptions narrow;
    narrow.resolution = 48;
    narrow.pattern = p;
    narrow.decimate = false;
    FillOptions wide = narrow;
    wide.band_voxels = 8;
    auto a = stylize(*model, shapes, narrow, Deadline::never());
    auto b = stylize(*model, shapes, wide, Deadline::never());
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_EQ(a->segments.size(), b->segments.size());
    for (size_t s = 0; s < a->segments.size(); ++s) {
      EXPECT_EQ(a->segments[s].mesh.triangles, b->segments[s].mesh.triangles) << patternName(p) << " segment " << s;
      EXPECT_EQ(a->segments[s].mesh.vertices, b->segments[s].mesh.vertices) << patternName(p) << " segment " << s;
    }
  }
}

}  // namespace
}  // namespace bwthumb::engine::fill
