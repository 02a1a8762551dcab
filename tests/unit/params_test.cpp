// SPDX-License-Identifier: GPL-3.0-or-later
#include <gtest/gtest.h>

#include "bwthumb/api/errors.h"
#include "bwthumb/api/params.h"

namespace bwthumb::api {
namespace {

TEST(Params, DefaultsGiveOne256Png) {
  auto p = parseRenderParams({});
  ASSERT_TRUE(p.ok());
  p->formats = {engine::Format::kPng};
  auto reqs = outputRequests(*p, 1600);
  ASSERT_EQ(reqs.size(), 1u);
  EXPECT_EQ(reqs[0].width, 256);
  EXPECT_EQ(reqs[0].height, 256);
  // §6.3: Width = min_feature * 1600 / N, with the size policy's min_feature (D-quality-1).
  EXPECT_DOUBLE_EQ(reqs[0].width_px, defaultMinFeature(256) * 1600 / 256);
}

TEST(Params, SizesTimesFormats) {
  auto p = parseRenderParams({{"size", "64,256"}, {"format", "png,svg"}});
  ASSERT_TRUE(p.ok());
  auto reqs = outputRequests(*p, 1600);
  ASSERT_EQ(reqs.size(), 4u);
  EXPECT_DOUBLE_EQ(reqs[0].width_px, 50.0);  // 64 px, min_feature 2: beyond 35, as §6.3 allows
  EXPECT_EQ(reqs[3].format, engine::Format::kSvg);
}

TEST(Params, ScaleMapsLinearlyToWidth) {
  for (auto [s, w] : {std::pair{0.0, 35.0}, {1.0, 5.0}, {0.5, 20.0}}) {
    auto p = parseRenderParams({{"scale", std::to_string(s)}, {"format", "png"}});
    ASSERT_TRUE(p.ok());
    auto reqs = outputRequests(*p, 1600);
    ASSERT_EQ(reqs.size(), 1u);
    EXPECT_DOUBLE_EQ(reqs[0].width_px, w);
    EXPECT_EQ(reqs[0].width, static_cast<int>(std::lround(5 * 1600 / w)));
  }
}

TEST(Params, ScaleGivesTheSameOutputAtAnyAnalysisResolution) {
  auto p = parseRenderParams({{"scale", "0"}, {"format", "png"}});
  ASSERT_TRUE(p.ok());
  auto at1600 = outputRequests(*p, 1600)[0];
  auto at800 = outputRequests(*p, 800)[0];
  EXPECT_DOUBLE_EQ(at800.width_px, 17.5);
  EXPECT_EQ(at800.width, at1600.width);
}

TEST(Params, MinFeatureChangesWidth) {
  auto p = parseRenderParams({{"size", "256"}, {"min_feature", "8"}, {"format", "png"}});
  ASSERT_TRUE(p.ok());
  EXPECT_DOUBLE_EQ(outputRequests(*p, 1600)[0].width_px, 50.0);
}

TEST(Params, RejectsUnknownAndOutOfRange) {
  auto unknown = parseRenderParams({{"sise", "64"}});
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().public_message.find("sise"), std::string::npos);
  for (KeyValues kv : {KeyValues{{"size", "0"}}, KeyValues{{"size", "abc"}}, KeyValues{{"scale", "1.5"}},
                       KeyValues{{"elevation", "91"}}, KeyValues{{"format", "jpeg"}},
                       KeyValues{{"projection", "fisheye"}}, KeyValues{{"width", "10"}},
                       KeyValues{{"fix", "3=red"}}, KeyValues{{"azimuth", "nan"}},
                       KeyValues{{"roll", "1"}, {"roll", "2"}}, KeyValues{{"size", "1e3"}}}) {
    auto r = parseRenderParams(kv);
    ASSERT_FALSE(r.ok()) << kv[0].first << "=" << kv[0].second;
    EXPECT_EQ(r.error().code, engine::ErrorCode::kInvalidParameter);
    EXPECT_NE(r.error().public_message.find(kv[0].first), std::string::npos) << r.error().public_message;
  }
}

TEST(Params, FixAndViewParsed) {
  auto p = parseRenderParams({{"fix", "3=white,5=black"}, {"azimuth", "-30"}, {"up", "z"},
                              {"projection", "orthographic"}, {"invert", ""}, {"background", "transparent"}});
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->fix.at(3), engine::kWhite);
  EXPECT_EQ(p->fix.at(5), engine::kBlack);
  EXPECT_DOUBLE_EQ(p->view.azimuth_deg, -30);
  EXPECT_EQ(p->view.up, engine::UpAxis::kZ);
  EXPECT_EQ(p->view.projection, engine::Projection::kOrthographic);
  EXPECT_TRUE(p->invert);
  EXPECT_EQ(p->background, engine::Background::kTransparent);
}

TEST(Params, CanonicalFormIgnoresOrderOfKeys) {
  auto a = parseRenderParams({{"size", "64"}, {"azimuth", "10"}});
  auto b = parseRenderParams({{"azimuth", "10"}, {"size", "64"}});
  auto c = parseRenderParams({{"azimuth", "11"}, {"size", "64"}});
  EXPECT_EQ(canonicalParams(*a), canonicalParams(*b));
  EXPECT_NE(canonicalParams(*a), canonicalParams(*c));
}

TEST(ErrorTable, EveryCodeMapsToA4xxOr5xx) {
  for (int c = 0; c <= static_cast<int>(engine::ErrorCode::kInternal); ++c) {
    const auto& m = mapError(static_cast<engine::ErrorCode>(c));
    EXPECT_EQ(static_cast<int>(m.code), c);
    EXPECT_GE(m.http_status, 400);
    EXPECT_STREQ(m.problem_code, engine::errorCodeName(m.code));
  }
  EXPECT_EQ(mapError(engine::ErrorCode::kMalformedModel).http_status, 400);
  EXPECT_EQ(mapError(engine::ErrorCode::kInputTooLarge).http_status, 413);
  EXPECT_EQ(mapError(engine::ErrorCode::kEmptyScene).http_status, 422);
  EXPECT_EQ(mapError(engine::ErrorCode::kDeadlineExceeded).http_status, 504);
}


// D-camera-5: the analysis resolution follows the largest requested output side unless
// `resolution` is given; `scale` keeps the paper's 1600 px.
TEST(Params, ResolutionPolicyFollowsTheOutputSize) {
  EXPECT_EQ(defaultInternalLongSide(32), 320u);
  EXPECT_EQ(defaultInternalLongSide(64), 320u);
  EXPECT_EQ(defaultInternalLongSide(65), 640u);
  EXPECT_EQ(defaultInternalLongSide(256), 640u);
  EXPECT_EQ(defaultInternalLongSide(1024), 1024u);
  EXPECT_EQ(defaultInternalLongSide(2048), 1600u);
  uint32_t last = 0;
  for (uint32_t n = 1; n <= 4096; ++n) {
    const uint32_t r = defaultInternalLongSide(n);
    EXPECT_GE(r, last);
    EXPECT_LE(r, kPaperInternalLongSide);
    EXPECT_TRUE(r >= n || r == kPaperInternalLongSide);
    last = r;
  }
  auto sized = parseRenderParams({{"size", "64,256"}, {"format", "png"}});
  ASSERT_TRUE(sized.ok());
  EXPECT_EQ(internalLongSide(*sized), 640u);
  auto box = parseRenderParams({{"width", "1000"}, {"height", "300"}, {"format", "png"}});
  ASSERT_TRUE(box.ok());
  EXPECT_EQ(internalLongSide(*box), 1024u);
  auto none = parseRenderParams({{"format", "png"}});
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(internalLongSide(*none), 640u);
  auto scaled = parseRenderParams({{"scale", "0.5"}, {"size", "64"}, {"format", "png"}});
  ASSERT_TRUE(scaled.ok());
  EXPECT_EQ(internalLongSide(*scaled), 1600u);
  auto forced = parseRenderParams({{"size", "64"}, {"resolution", "1600"}, {"format", "png"}});
  ASSERT_TRUE(forced.ok());
  EXPECT_EQ(internalLongSide(*forced), 1600u);
}


// D-quality-1: size requests without min_feature follow the size policy (and draw the closed
// outline of D-quality-2); scale= and resolution= requests keep the paper's min_feature 5 and no
// outline.
TEST(Params, SizePolicyChoosesMinFeatureAndOutline) {
  EXPECT_DOUBLE_EQ(defaultMinFeature(64), 2.0);
  EXPECT_DOUBLE_EQ(defaultMinFeature(128), 2.0);
  EXPECT_DOUBLE_EQ(defaultMinFeature(256), 2.5);
  EXPECT_DOUBLE_EQ(defaultMinFeature(512), 4.0);
  EXPECT_DOUBLE_EQ(defaultMinFeature(1024), 5.0);
  for (uint32_t n = 16; n <= 4096; n *= 2) EXPECT_LE(defaultMinFeature(n), defaultMinFeature(2 * n)) << n;
  auto p = parseRenderParams({{"size", "64,256"}, {"format", "png"}});
  ASSERT_TRUE(p.ok());
  const auto r = outputRequests(*p, 640);
  EXPECT_DOUBLE_EQ(r[0].width_px, 2.0 * 640 / 64);
  EXPECT_DOUBLE_EQ(r[0].outline_px, 2.0 * 640 / 64);
  EXPECT_DOUBLE_EQ(r[1].width_px, 2.5 * 640 / 256);
  EXPECT_EQ(r[0].feature_lines.chain_gap_px, 3);  // D-quality-4
  EXPECT_TRUE(r[0].separate_bases);               // D-quality-5
  auto given = parseRenderParams({{"size", "64"}, {"min_feature", "5"}, {"format", "png"}});
  ASSERT_TRUE(given.ok());
  EXPECT_DOUBLE_EQ(outputRequests(*given, 320)[0].width_px, 25.0);
  // D-quality-9/-12/-14: the stroke cleaning by default up to 3-px strokes; an explicit
  // min_feature of 4 px or more cleans with the part-keeping guards; D-quality-13: congruent
  // members alike in pixels at every size.
  EXPECT_DOUBLE_EQ(r[0].clean_stroke_px, 2.0);
  EXPECT_FALSE(r[0].clean_keep_parts);
  auto big = parseRenderParams({{"size", "1024"}, {"format", "png"}});
  ASSERT_TRUE(big.ok());
  EXPECT_DOUBLE_EQ(outputRequests(*big, 1024)[0].clean_stroke_px, 0.0);
  EXPECT_DOUBLE_EQ(outputRequests(*big, 1024)[0].alike_pixels_tolerance, 0.2);
  EXPECT_DOUBLE_EQ(r[0].alike_pixels_tolerance, 0.2);
  EXPECT_DOUBLE_EQ(outputRequests(*given, 320)[0].clean_stroke_px, 5.0);
  EXPECT_TRUE(outputRequests(*given, 320)[0].clean_keep_parts);
  EXPECT_NE(canonicalParams(*given), canonicalParams(*parseRenderParams({{"size", "64"}, {"format", "png"}})));
  auto scale = parseRenderParams({{"scale", "0"}, {"format", "png"}});
  ASSERT_TRUE(scale.ok());
  EXPECT_DOUBLE_EQ(outputRequests(*scale, 1600)[0].outline_px, 0.0);
  EXPECT_EQ(outputRequests(*scale, 1600)[0].feature_lines.chain_gap_px, 0);
  EXPECT_FALSE(outputRequests(*scale, 1600)[0].separate_bases);
  EXPECT_DOUBLE_EQ(outputRequests(*scale, 1600)[0].clean_stroke_px, 0.0);
  EXPECT_FALSE(outputRequests(*scale, 1600)[0].clean_keep_parts);
  EXPECT_DOUBLE_EQ(outputRequests(*scale, 1600)[0].alike_pixels_tolerance, 0.0);
  auto res = parseRenderParams({{"size", "256"}, {"resolution", "1600"}, {"format", "png"}});
  ASSERT_TRUE(res.ok());
  EXPECT_DOUBLE_EQ(outputRequests(*res, 1600)[0].width_px, 5.0 * 1600 / 256);
  EXPECT_DOUBLE_EQ(outputRequests(*res, 1600)[0].outline_px, 0.0);
  EXPECT_DOUBLE_EQ(outputRequests(*res, 1600)[0].alike_pixels_tolerance, 0.0);
}

}  // namespace
}  // namespace bwthumb::api
