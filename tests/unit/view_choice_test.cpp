// SPDX-License-Identifier: GPL-3.0-or-later
// view=auto and up=auto (issue #14 items 1-2; docs/decisions/camera-render.md D-camera-7..9):
// the upright frame of rotated models, the view score's penalties, determinism, explicit angles,
// the format's up convention, and rotation invariance of the 1-bit thumbnail (a synthetic chair
// everywhere; with the corpus, every model wrapped in a root node with seeded random rotations,
// table in build/test-output/view-choice/rotation.md, docs/perf/view.md).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "bwthumb/api/job_runner.h"
#include "bwthumb/api/json_view.h"
#include "bwthumb/api/model_files.h"
#include "bwthumb/api/params.h"
#include "bwthumb/engine.h"
#include "scenes.h"
#include "synthetic_gltf.h"
#include "test_env.h"
#include "test_paths.h"

namespace bwthumb::engine {
namespace {

using test::SceneDesc;

// A chair: seat, four legs (one mesh reused), a backrest at -Z. Y up, no horizontal symmetry.
SceneDesc chair() {
  SceneDesc s;
  s.meshes.push_back(test::boxMesh("seat", {-0.6, 0.45, -0.45}, {0.6, 0.55, 0.45}));
  s.meshes.push_back(test::boxMesh("leg", {-0.05, 0, -0.05}, {0.05, 0.45, 0.05}));
  s.meshes.push_back(test::boxMesh("back", {-0.6, 0.55, -0.45}, {0.6, 1.3, -0.35}));
  s.nodes.push_back({"seat", 0, Mat4::identity()});
  for (double x : {-0.5, 0.5})
    for (double z : {-0.35, 0.35}) s.nodes.push_back({"leg", 1, test::translation({x, 0, z})});
  s.nodes.push_back({"back", 2, Mat4::identity()});
  return s;
}

// A uniformly random rotation (Shoemake's quaternion), seeded; q = (x, y, z, w).
std::array<double, 4> randomQuaternion(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double u1 = u(rng), u2 = u(rng) * 2 * std::numbers::pi, u3 = u(rng) * 2 * std::numbers::pi;
  const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
  return {a * std::sin(u2), a * std::cos(u2), b * std::sin(u3), b * std::cos(u3)};
}

Mat4 rotationOf(const std::array<double, 4>& q) {
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  Mat4 m;
  m(0, 0) = 1 - 2 * (y * y + z * z), m(0, 1) = 2 * (x * y - z * w), m(0, 2) = 2 * (x * z + y * w);
  m(1, 0) = 2 * (x * y + z * w), m(1, 1) = 1 - 2 * (x * x + z * z), m(1, 2) = 2 * (y * z - x * w);
  m(2, 0) = 2 * (x * z - y * w), m(2, 1) = 2 * (y * z + x * w), m(2, 2) = 1 - 2 * (x * x + y * y);
  return m;
}

Vec3 rotate(const Mat4& m, const Vec3& v) {
  return {m(0, 0) * v.x + m(0, 1) * v.y + m(0, 2) * v.z, m(1, 0) * v.x + m(1, 1) * v.y + m(1, 2) * v.z,
          m(2, 0) * v.x + m(2, 1) * v.y + m(2, 2) * v.z};
}

SceneDesc rotated(SceneDesc s, const Mat4& r) {
  for (auto& n : s.nodes) n.world = r * n.world;
  return s;
}

std::shared_ptr<const Prepared> prepare(const ModelInput& input) {
  auto p = Engine::prepare(input, {}, Limits{}, Deadline::never());
  EXPECT_TRUE(p.ok()) << (p.ok() ? "" : p.error().internal_message);
  return p.ok() ? *p : nullptr;
}

struct Thumb {
  cv::Mat image;
  ViewChoice view;
};

// The 256-px 1-bit thumbnail through api::runJob (the server's and CLI's path).
Result<Thumb> thumbnail(const ModelInput& input, const api::KeyValues& extra) {
  api::KeyValues kv{{"size", "256"}, {"format", "png"}};
  kv.insert(kv.end(), extra.begin(), extra.end());
  auto params = api::parseRenderParams(kv);
  if (!params) return std::move(params).error();
  auto job = api::runJob(input, *params, {}, Limits{}, Deadline::never());
  if (!job) return std::move(job).error();
  const std::string png = api::outputBody(*job, 0, -1);
  cv::Mat img = cv::imdecode(std::vector<uint8_t>(png.begin(), png.end()), cv::IMREAD_GRAYSCALE);
  if (img.empty()) return makeError(ErrorCode::kInternal, "PNG did not decode");
  return Thumb{img, job->view};
}

double agreement(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size()) return 0;
  cv::Mat diff;
  cv::compare(a, b, diff, cv::CMP_EQ);
  return static_cast<double>(cv::countNonZero(diff)) / static_cast<double>(a.total());
}

const api::KeyValues kAuto{{"view", "auto"}, {"up", "auto"}};

// up=auto's contract: the frame turns with the model (whatever pose it picks), orthonormal and
// right-handed.
TEST(UpAuto, FrameTurnsWithTheModel) {
  auto base_file = test::writeGltf(chair(), {});
  auto base = prepare(base_file.input());
  ASSERT_TRUE(base);
  auto f0 = detectUpright(base->model);
  ASSERT_TRUE(f0.ok());
  std::mt19937_64 rng(14);
  for (int i = 0; i < 6; ++i) {
    const Mat4 r = rotationOf(randomQuaternion(rng));
    auto file = test::writeGltf(rotated(chair(), r), {});
    auto p = prepare(file.input());
    ASSERT_TRUE(p);
    auto up = detectUpright(p->model);
    ASSERT_TRUE(up.ok());
    const double c2 = std::cos(2 * std::numbers::pi / 180);
    EXPECT_GT(dot(up->frame.up, rotate(r, f0->frame.up)), c2) << "rotation " << i;
    EXPECT_GT(dot(up->frame.right, rotate(r, f0->frame.right)), c2) << "rotation " << i;
    EXPECT_NEAR(dot(cross(up->frame.right, up->frame.up), up->frame.front), 1.0, 1e-9);
    EXPECT_NEAR(up->tipping_deg, f0->tipping_deg, 0.5);
  }
}

// The most stable pose of a standing lamp (disc foot, pole, shade) is on its foot, of a small box
// on a large one on the large box, in any orientation of the file. (Not of a table: it rests more
// stably on its top, D-camera-7.)
TEST(UpAuto, LampAndStackedBoxesStandUpright) {
  SceneDesc lamp;
  lamp.meshes.push_back(test::cylinderMesh("foot", 0.5, 0.08, 32));
  lamp.meshes.push_back(test::cylinderMesh("pole", 0.04, 1.6, 12));
  lamp.meshes.push_back(test::cylinderMesh("shade", 0.35, 0.4, 32));
  lamp.nodes.push_back({"foot", 0, test::translation({0, 0.04, 0})});
  lamp.nodes.push_back({"pole", 1, test::translation({0, 0.88, 0})});
  lamp.nodes.push_back({"shade", 2, test::translation({0, 1.6, 0})});
  std::mt19937_64 rng(3);
  for (const auto& [name, scene] : {std::pair{"boxes", test::boxOnBox()}, std::pair{"lamp", lamp}})
    for (int i = 0; i < 3; ++i) {
      const Mat4 r = i == 0 ? Mat4::identity() : rotationOf(randomQuaternion(rng));
      auto file = test::writeGltf(rotated(scene, r), {});
      auto p = prepare(file.input());
      ASSERT_TRUE(p);
      auto up = detectUpright(p->model);
      ASSERT_TRUE(up.ok());
      EXPECT_GT(dot(up->frame.up, rotate(r, {0, 1, 0})), std::cos(2 * std::numbers::pi / 180))
          << name << " rotation " << i;
      EXPECT_GT(up->tipping_deg, 10) << name;
    }
}

TEST(UpAuto, FormatConventionAndFixedAxes) {
  auto file = test::writeGltf(chair(), {});
  auto p = prepare(file.input());
  ASSERT_TRUE(p);
  ViewParams v;
  v.up = UpAxis::kFromFormat;
  ViewChoice c;
  auto stl = resolveView(p->model, ModelFormat::kStlBinary, RayScene{}, v, {}, Deadline::never(), &c);
  ASSERT_TRUE(stl.ok());
  EXPECT_EQ(stl->up, UpAxis::kZ);
  EXPECT_EQ(c.up_name, "+z");
  auto glb = resolveView(p->model, ModelFormat::kGlb, RayScene{}, v, {}, Deadline::never(), &c);
  ASSERT_TRUE(glb.ok());
  EXPECT_EQ(glb->up, UpAxis::kY);
  EXPECT_EQ(c.up_name, "+y");
  EXPECT_TRUE(glb->resolved());
  // makeCamera refuses what resolveView has not resolved.
  EXPECT_FALSE(makeCamera(v, p->model, 64, 64).ok());
}

TEST(ViewAuto, DeterministicAndExplicitAnglesWin) {
  auto file = test::writeGltf(chair(), {});
  auto p = prepare(file.input());
  ASSERT_TRUE(p);
  ViewParams v;
  v.auto_azimuth = v.auto_elevation = true;
  ViewChoice a, b;
  auto first = Engine::resolveView(*p, v, BuildQuality::kLow, Deadline::never(), &a);
  auto again = Engine::resolveView(*p, v, BuildQuality::kLow, Deadline::never(), &b);
  ASSERT_TRUE(first.ok() && again.ok());
  EXPECT_EQ(first->azimuth_deg, again->azimuth_deg);
  EXPECT_EQ(first->elevation_deg, again->elevation_deg);
  ASSERT_EQ(a.scores.size(), 32u);
  for (size_t i = 0; i < a.scores.size(); ++i) EXPECT_EQ(a.scores[i].total, b.scores[i].total);
  EXPECT_TRUE(first->resolved());
  // An explicit azimuth keeps its value; only the elevation is chosen.
  v.auto_azimuth = false;
  v.azimuth_deg = 200;
  ViewChoice c;
  auto el_only = Engine::resolveView(*p, v, BuildQuality::kLow, Deadline::never(), &c);
  ASSERT_TRUE(el_only.ok());
  EXPECT_EQ(el_only->azimuth_deg, 200);
  EXPECT_EQ(c.scores.size(), 4u);
  // Through the parameters: view=auto with azimuth= chooses the elevation only.
  auto params = api::parseRenderParams({{"view", "auto"}, {"azimuth", "10"}});
  ASSERT_TRUE(params.ok());
  const ViewParams pv = api::analysisOptions(*params).view;
  EXPECT_FALSE(pv.auto_azimuth);
  EXPECT_TRUE(pv.auto_elevation);
  EXPECT_NE(api::canonicalParams(*params), api::canonicalParams(*api::parseRenderParams({{"view", "auto"}})));
}

TEST(ViewAuto, AThinSignIsSeenFaceOnNotEdgeOn) {
  // A thin vertical sign facing ±X on a post: from the default 35° azimuth it is seen at 55° off
  // its normal; edge-on views (azimuths near 0° and 180°) are penalised.
  SceneDesc s;
  s.meshes.push_back(test::boxMesh("sign", {-0.02, 0.6, -0.8}, {0.02, 1.6, 0.8}));
  s.meshes.push_back(test::boxMesh("post", {-0.05, 0, -0.05}, {0.05, 0.6, 0.05}));
  s.meshes.push_back(test::boxMesh("foot", {-0.4, -0.05, -0.4}, {0.4, 0, 0.4}));
  for (int m = 0; m < 3; ++m) s.nodes.push_back({"n", m, Mat4::identity()});
  auto file = test::writeGltf(s, {});
  auto p = prepare(file.input());
  ASSERT_TRUE(p);
  ViewParams v;
  v.auto_azimuth = v.auto_elevation = true;
  ViewChoice c;
  auto chosen = Engine::resolveView(*p, v, BuildQuality::kLow, Deadline::never(), &c);
  ASSERT_TRUE(chosen.ok());
  const double az = chosen->azimuth_deg * std::numbers::pi / 180;
  EXPECT_GT(std::abs(std::sin(az)), std::sin(60 * std::numbers::pi / 180)) << chosen->azimuth_deg;
  // The candidate closest to edge-on (350°) carries the edge-on penalty, the face-on one none.
  double edge_on_350 = -1, edge_on_80 = -1;
  for (const auto& sc : c.scores)
    if (sc.elevation_deg == 25) {
      if (sc.azimuth_deg == 350) edge_on_350 = sc.edge_on;
      if (sc.azimuth_deg == 80) edge_on_80 = sc.edge_on;
    }
  EXPECT_GT(edge_on_350, 0.1);
  EXPECT_EQ(edge_on_80, 0.0);
}

TEST(ViewAuto, RotatedChairGivesTheSameThumbnail) {
  auto base_file = test::writeGltf(chair(), {});
  auto base = thumbnail(base_file.input(), kAuto);
  ASSERT_TRUE(base.ok()) << base.error().internal_message;
  EXPECT_GT(cv::countNonZero(base->image < 128), 500);  // something black is drawn
  std::mt19937_64 rng(7);
  for (int i = 0; i < 4; ++i) {
    const Mat4 r = rotationOf(randomQuaternion(rng));
    auto file = test::writeGltf(rotated(chair(), r), {});
    auto t = thumbnail(file.input(), kAuto);
    ASSERT_TRUE(t.ok());
    EXPECT_GE(agreement(base->image, t->image), 0.95)
        << "rotation " << i << ": " << api::viewHeader(base->view) << " vs " << api::viewHeader(t->view);
    // Without up=auto the rotated chair is drawn lying somewhere else.
    if (i == 0) {
      auto fixed = thumbnail(file.input(), {{"view", "auto"}});
      ASSERT_TRUE(fixed.ok());
      EXPECT_LT(agreement(base->image, fixed->image), 0.95);
    }
  }
}

// Flat sheets rest equally on either side and a square has no longer side: the side the faces
// face and the farthest corner give the frame (D-camera-10), so a rotated sheet looks the same.
TEST(ViewAuto, RotatedFlatSheetsGiveTheSameThumbnail) {
  SceneDesc triangle, square;
  triangle.meshes.push_back({"triangle", {{0, 0, 0}, {1, 0, 0}, {0.2, 0, -0.6}}, {{0, 1, 2}}});
  triangle.nodes.push_back({"triangle", 0, Mat4::identity()});
  square.meshes.push_back({"square", {{0, 0, 0}, {1, 0, 0}, {1, 0, -1}, {0, 0, -1}}, {{0, 1, 2}, {0, 2, 3}}});
  square.nodes.push_back({"square", 0, Mat4::identity()});
  std::mt19937_64 rng(11);
  for (const SceneDesc* scene : {&triangle, &square}) {
    auto base_file = test::writeGltf(*scene, {});
    auto base = thumbnail(base_file.input(), kAuto);
    ASSERT_TRUE(base.ok()) << base.error().internal_message;
    EXPECT_GT(cv::countNonZero(base->image < 128), 200);
    for (int i = 0; i < 4; ++i) {
      auto file = test::writeGltf(rotated(*scene, rotationOf(randomQuaternion(rng))), {});
      auto t = thumbnail(file.input(), kAuto);
      ASSERT_TRUE(t.ok());
      EXPECT_GE(agreement(base->image, t->image), 0.95)
          << scene->meshes[0].name << " rotation " << i << ": " << api::viewHeader(base->view) << " vs "
          << api::viewHeader(t->view);
    }
  }
}

// The glTF of `files` with every scene's roots under one new node rotated by q.
Result<api::ModelFiles> wrapInRotatedRoot(const api::ModelFiles& files, const std::array<double, 4>& q) {
  const auto& m = files.model;
  const bool glb = m.size() >= 20 && std::equal(m.begin(), m.begin() + 4, "glTF");
  std::string json_text;
  std::vector<uint8_t> bin;
  if (glb) {
    auto u32 = [&](size_t at) {
      return uint32_t(m[at]) | uint32_t(m[at + 1]) << 8 | uint32_t(m[at + 2]) << 16 | uint32_t(m[at + 3]) << 24;
    };
    const uint32_t json_len = u32(12);
    if (20 + size_t(json_len) > m.size()) return makeError(ErrorCode::kMalformedModel, "bad glb");
    json_text.assign(m.begin() + 20, m.begin() + 20 + json_len);
    const size_t bin_at = 20 + json_len;
    if (bin_at + 8 <= m.size()) {
      const uint32_t bin_len = u32(bin_at);
      if (bin_at + 8 + bin_len > m.size()) return makeError(ErrorCode::kMalformedModel, "bad glb");
      bin.assign(m.begin() + bin_at + 8, m.begin() + bin_at + 8 + bin_len);
    }
  } else {
    json_text.assign(m.begin(), m.end());
  }
  nlohmann::json doc = nlohmann::json::parse(json_text, nullptr, false);
  if (doc.is_discarded() || !doc.contains("scenes")) return makeError(ErrorCode::kMalformedModel, "no scenes");
  auto& nodes = doc["nodes"];
  for (auto& scene : doc["scenes"]) {
    nlohmann::json root{{"name", "rotated-root"}, {"rotation", {q[0], q[1], q[2], q[3]}}};
    root["children"] = scene.value("nodes", nlohmann::json::array());
    nodes.push_back(root);
    scene["nodes"] = {nodes.size() - 1};
  }
  api::ModelFiles out = files;
  const std::string text = doc.dump();
  if (glb) out.model = test::packGlb(text, bin);
  else out.model.assign(text.begin(), text.end());
  return out;
}

TEST(ViewAuto, CorpusModelsInRotatedRootsGiveTheSameThumbnail) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  // The documented figures (docs/perf/view.md) are of BWTHUMB_VIEW_ALL=1: every model, three
  // rotations (~2 min under load); by default models up to 20k triangles, two rotations.
  const bool all = std::getenv("BWTHUMB_VIEW_ALL") != nullptr;
  const int kRotations = all ? 3 : 2;
  constexpr double kAgree = 0.95;
  std::string table =
      "| model | triangles | view (unrotated) | azimuth/elevation (rotated) | agreement, " +
      std::to_string(kRotations) + " rotations | ≥ 95% |\n|---|---:|---|---|---|---:|\n";
  int models = 0, passing = 0;
  std::string failing;
  for (const auto& path : api::pickModelVariants(corpus / "valid")) {
    const std::string name = path.parent_path().parent_path().filename().string();
    auto files = api::readModelFiles(path, Limits{}.max_input_bytes);
    if (!files.ok()) continue;
    auto soup = loadGltf(files->input(), {}, Limits{});
    if (!soup) continue;
    // Over 200k triangles (Buggy, GearboxAssy: minutes) only with BWTHUMB_VIEW_HUGE=1.
    const uint64_t max_triangles = all ? 200'000 : 20'000;
    if (soup->triangleCount() > max_triangles && std::getenv("BWTHUMB_VIEW_HUGE") == nullptr) continue;
    auto base = thumbnail(files->input(), kAuto);
    if (!base.ok()) continue;  // models the fixed pipeline refuses too (formats_test covers them)
    std::mt19937_64 rng(std::hash<std::string>{}(name) ^ 14);
    std::string cells, angles;
    int agreeing = 0, tried = 0;
    for (int i = 0; i < kRotations; ++i) {
      auto wrapped = wrapInRotatedRoot(*files, randomQuaternion(rng));
      if (!wrapped.ok()) break;
      auto t = thumbnail(wrapped->input(), kAuto);
      ASSERT_TRUE(t.ok()) << name << ": " << t.error().internal_message;
      const double a = agreement(base->image, t->image);
      char buf[32];
      std::snprintf(buf, sizeof buf, "%s%.1f%%", cells.empty() ? "" : ", ", 100 * a);
      cells += buf;
      std::snprintf(buf, sizeof buf, "%s%g/%g", angles.empty() ? "" : ", ", t->view.azimuth_deg,
                    t->view.elevation_deg);
      angles += buf;
      agreeing += a >= kAgree;
      ++tried;
    }
    if (tried == 0) continue;
    ++models;
    const bool pass = agreeing == tried;
    passing += pass;
    if (!pass) failing += " " + name;
    table += "| " + name + " | " + std::to_string(soup->triangleCount()) +
             " | " + api::viewHeader(base->view) + " | " + angles + " | " + cells + " | " +
             (pass ? "yes" : "**no**") + " |\n";
  }
  table += "\n" + std::to_string(passing) + " of " + std::to_string(models) +
           " models agree on ≥ 95% of the pixels under every rotation; failing:" + failing + "\n";
  std::ofstream(test::outputDir("view-choice") / "rotation.md") << table;
  std::printf("%s", table.c_str());
  ASSERT_GT(models, 10);
  // Issue #14: "on most of them" (docs/perf/view.md says which fail and why).
  EXPECT_GT(passing * 2, models) << table;
}

}  // namespace
}  // namespace bwthumb::engine
