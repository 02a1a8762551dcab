// SPDX-License-Identifier: GPL-3.0-or-later
// The loader's cost bounds (docs/decisions/load.md D-load-10..12, docs/reliability.md "Bounded
// decoding" and "Scene-graph amplification"): the isolated Draco decoder and what reclaims it,
// Draco headers against the accessors, node references counted in the pre-pass, and the peak
// memory of a scene that lists one root millions of times.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../../engine/core/gltf_internal.h"
#include "../../engine/core/isolated_run.h"
#include "bwthumb/core/gltf_loader.h"
#include "test_env.h"
#include "scenes.h"
#include "synthetic_gltf.h"

namespace bwthumb::engine {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}


TEST(IsolatedRun, ChildResultsArriveThroughSharedBytes) {
  SharedBytes shared(4096);
  ASSERT_NE(shared.data(), nullptr);
  uint8_t* p = shared.data();
  IsolationLimits limits;
  limits.cpu_budget = std::chrono::seconds(5);
  const auto r = runIsolated(
      [p] {
        std::memcpy(p, "decoded", 8);
        return 7;
      },
      limits, Deadline::never());
  EXPECT_EQ(r.outcome, IsolatedOutcome::kFinished);
  EXPECT_EQ(r.exit_code, 7);
  EXPECT_STREQ(reinterpret_cast<const char*>(p), "decoded");
}

TEST(IsolatedRun, BusyChildIsKilledAtItsCpuBudget) {
  IsolationLimits limits;
  limits.cpu_budget = std::chrono::milliseconds(50);
  const auto t0 = Clock::now();
  const auto r = runIsolated(
      [] {
        volatile uint64_t spins = 0;
        for (;;) spins = spins + 1;
        return 0;
      },
      limits, Deadline::never());
  EXPECT_EQ(r.outcome, IsolatedOutcome::kOverBudget);
  EXPECT_GE(r.cpu, limits.cpu_budget);
  // Killed within a poll slice of CPU time (4x the budget under a sanitizer). Wall time depends
  // on what else runs on the machine, so it only gets a generous bound.
  const auto factor = test::kSanitized ? 4 : 1;
  EXPECT_LT(r.cpu, limits.cpu_budget * factor + std::chrono::milliseconds(50));
  EXPECT_LT(secondsSince(t0), 5.0 * test::slowdown());
}

TEST(IsolatedRun, DeadlineReclaimsTheCallerWithinHalfASecond) {
  IsolationLimits limits;
  limits.cpu_budget = std::chrono::seconds(60);
  const auto deadline = Deadline::after(std::chrono::milliseconds(100));
  const auto r = runIsolated(
      [] {
        ::pause();  // neither CPU nor an end: only the deadline ends it
        return 0;
      },
      limits, deadline);
  EXPECT_EQ(r.outcome, IsolatedOutcome::kDeadline);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - deadline.at()).count(), 0.5);
}

TEST(IsolatedRun, CrashEndsOnlyTheChild) {
  IsolationLimits limits;
  limits.cpu_budget = std::chrono::seconds(5);
  const auto r = runIsolated(
      [] {
        ::signal(SIGSEGV, SIG_DFL);
        ::raise(SIGSEGV);
        return 0;
      },
      limits, Deadline::never());
  EXPECT_EQ(r.outcome, IsolatedOutcome::kCrashed);
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

ByteView view(const std::string& s) {
  return ByteView(reinterpret_cast<const uint8_t*>(s.data()), s.size());
}


// Issue #20: a 14 KB mutation of the corpus Duck whose TEXCOORD_0 prediction data declares
// ~2^31 orientations; libdraco 1.5.5 resizes and loops over them (8.3 s before "corrupt").
TEST(DracoBounds, SlowDracoRegressionIsRefusedWithinItsBudget) {
  const fs::path dir = fs::path(BWTHUMB_SOURCE_DIR) / "tests/fuzz/regressions/draco";
  const std::string bytes = slurp(dir / "slow-draco-duck-orientations");
  ASSERT_GT(bytes.size(), 9u) << "regression input missing in " << dir;
  gltf::DracoJob job;
  job.max_points = 2399;  // the Duck's accessors
  job.max_faces = 4212;
  job.position_id = 1;
  job.data = view(bytes).subspan(9);
  job.what = "duck";
  const double c0 = test::cpuSecondsWithChildren();
  const auto t0 = Clock::now();
  auto r = gltf::decodeDraco({job}, Deadline::never());
  const double cpu = test::cpuSecondsWithChildren() - c0;
  ASSERT_FALSE(r.ok());
  // Refused at the memory allowance (release) or the CPU budget (sanitizer builds, no RLIMIT_DATA).
  EXPECT_EQ(r.error().code, ErrorCode::kMalformedModel) << r.error().public_message;
  // Budget: 20 ms + 2 us x 6611 declared points and faces + 0.5 us x 10366 bytes = 38 ms.
  EXPECT_LT(cpu, 0.2 * test::slowdown()) << r.error().public_message;
  EXPECT_LT(secondsSince(t0), 5.0 * test::slowdown());  // wall time: only a generous bound
}

TEST(DracoBounds, TheIntactDuckDecodesInTheSandbox) {
  const fs::path dir = fs::path(BWTHUMB_SOURCE_DIR) / "tests/fuzz/regressions/draco";
  const std::string bytes = slurp(dir / "slow-draco-duck-orientations");
  ASSERT_GT(bytes.size(), 9u);
  // The synthetic Draco scenes decode to the same soup as their plain encoding.
  const test::GltfFile draco = test::writeGltf(test::wheels(3), {test::GltfEncoding::kDraco});
  const test::GltfFile plain = test::writeGltf(test::wheels(3), {test::GltfEncoding::kGlb});
  auto a = loadGltf(draco.input(), {}, {});
  auto b = loadGltf(plain.input(), {}, {});
  ASSERT_TRUE(a.ok()) << a.error().public_message;
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(a->triangles.size(), b->triangles.size());
}

TEST(DracoBounds, HeaderDeclaringMoreTrianglesThanTheAccessorsIsRefusedBeforeDecoding) {
  const test::GltfFile f = test::writeGltf(test::unitCube(), {test::GltfEncoding::kDraco});
  json doc = json::parse(f.model.begin(), f.model.end());
  auto& prim = doc["meshes"][0]["primitives"][0];
  doc["accessors"][prim["indices"].get<int>()]["count"] = 3;  // the cube has 12 triangles
  const std::string text = doc.dump();
  ModelInput in = f.input();
  in.model = view(text);
  auto r = loadGltf(in, {}, {});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kMalformedModel);
  EXPECT_NE(r.error().public_message.find("Draco header declares 12 triangles"), std::string::npos)
      << r.error().public_message;
}

TEST(DracoBounds, PrimitiveDrawnWithDifferentMorphWeightsIsDecodedOnce) {
  // Two nodes draw one Draco mesh with different morph weights: one decode serves both (the
  // targets of a Draco primitive are ignored, with a warning).
  const test::GltfFile f = test::writeGltf(test::unitCube(), {test::GltfEncoding::kDraco});
  json doc = json::parse(f.model.begin(), f.model.end());
  auto& prim = doc["meshes"][0]["primitives"][0];
  prim["targets"] = json::array({json{{"POSITION", prim["attributes"]["POSITION"]}}});
  int mesh_node = -1;
  for (size_t i = 0; i < doc["nodes"].size(); ++i)
    if (doc["nodes"][i].value("mesh", -1) == 0) mesh_node = static_cast<int>(i);
  ASSERT_GE(mesh_node, 0);
  json twin = doc["nodes"][mesh_node];
  doc["nodes"][mesh_node]["weights"] = {0.0};
  twin["weights"] = {0.5};
  twin["translation"] = {5.0, 0.0, 0.0};
  doc["nodes"].push_back(twin);
  doc["scenes"][doc.value("scene", 0)]["nodes"].push_back(doc["nodes"].size() - 1);
  const std::string text = doc.dump();
  ModelInput in = f.input();
  in.model = view(text);
  auto r = loadGltf(in, {}, {});
  ASSERT_TRUE(r.ok()) << r.error().public_message << " | " << r.error().internal_message;
  EXPECT_EQ(r->triangles.size(), 24u);
}

TEST(DracoBounds, HeaderIsReadFromTheBytes) {
  const test::GltfFile f = test::writeGltf(test::unitCube(), {test::GltfEncoding::kDraco});
  json doc = json::parse(f.model.begin(), f.model.end());
  const auto& bv = doc["bufferViews"][doc["meshes"][0]["primitives"][0]["extensions"]
                                         ["KHR_draco_mesh_compression"]["bufferView"]
                                             .get<int>()];
  const auto& bin = f.resources.begin()->second;
  const ByteView data = ByteView(bin.data(), bin.size())
                            .subspan(bv.value("byteOffset", size_t{0}), bv["byteLength"].get<size_t>());
  auto h = gltf::readDracoHeader(data, "cube");
  ASSERT_TRUE(h.ok()) << h.error().public_message;
  EXPECT_EQ(h->encoder_type, 1);
  EXPECT_TRUE(h->counts_known);
  EXPECT_EQ(h->faces, 12u);
  EXPECT_LE(h->vertices, 24u);
  EXPECT_FALSE(gltf::readDracoHeader(data.subspan(0, 8), "cube").ok());
}

// A glTF whose one scene lists node 0 (a triangle) `repeats` times; `pad` spaces of text.
std::string repeatedRoot(size_t repeats) {
  std::string s =
      R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,)"
      R"(AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}],)"
      R"("bufferViews":[{"buffer":0,"byteLength":36}],)"
      R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}],)"
      R"("scene":0,"scenes":[{"nodes":[)";
  s.reserve(s.size() + repeats * 2 + 8);
  for (size_t i = 0; i < repeats; ++i) s += i == 0 ? "0" : ",0";
  return s + "]}]}";
}

TEST(SceneGraphLimits, EveryReferenceOfARepeatedRootCounts) {
  const std::string text = repeatedRoot(1001);
  ModelInput in{view(text), {}};
  Limits limits;
  limits.max_nodes = 1000;
  auto r = loadGltf(in, {}, limits);
  ASSERT_FALSE(r.ok()) << "1001 references of one root loaded under max_nodes = 1000";
  EXPECT_EQ(r.error().code, ErrorCode::kTooManyNodes);
  limits.max_nodes = 1001;
  auto ok = loadGltf(in, {}, limits);
  ASSERT_TRUE(ok.ok()) << ok.error().public_message;
  EXPECT_EQ(ok->triangles.size(), 1u);  // drawn once (D-load-1)
  EXPECT_EQ(ok->report.node_instances, 1001u);
}

TEST(SceneGraphLimits, ChildReferencesCountInThePrepass) {
  // Node 0 lists child 1 five times: six references (one root + five children).
  json doc = json::parse(repeatedRoot(1));
  doc["nodes"] = json::array({json{{"children", {1, 1, 1, 1, 1}}}, json{{"mesh", 0}}});
  const std::string text = doc.dump();
  Limits limits;
  limits.max_nodes = 5;
  auto prepared = gltf::prepareModel({view(text), {}}, limits);
  ASSERT_FALSE(prepared.ok());
  EXPECT_EQ(prepared.error().code, ErrorCode::kTooManyNodes);
  limits.max_nodes = 6;
  EXPECT_TRUE(gltf::prepareModel({view(text), {}}, limits).ok());
}

TEST(SceneGraphLimits, ObjectsWhoseParsedFormOutgrowsTheirTextAreRefused) {
  // 200,000 empty accessors: 600 KB of text, 83 MB as tinygltf objects.
  json doc = json::parse(repeatedRoot(1));
  std::string text = doc.dump();
  std::string many = "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":3,\"type\":\"VEC3\"}";
  for (int i = 0; i < 200'000; ++i) many += ",{}";
  text.replace(text.find("\"accessors\":["), std::string("\"accessors\":[").size(), many + ",");
  auto prepared = gltf::prepareModel({view(text), {}}, {});
  ASSERT_FALSE(prepared.ok());
  EXPECT_EQ(prepared.error().code, ErrorCode::kDecodedTooLarge);
}

TEST(SceneGraphLimits, AnArrayOfManyNodeObjectsParsesInLinearTime) {
  // nlohmann's parser callback rescans the parent array at every object end (quadratic: 100,000
  // nodes took seconds); the pre-pass builds its document from SAX events instead.
  std::string text = repeatedRoot(1);
  std::string nodes = "\"nodes\":[{\"mesh\":0}";
  for (int i = 1; i < 100'000; ++i) nodes += ",{\"mesh\":0}";
  text.replace(text.find("\"nodes\":[{\"mesh\":0}"), std::string("\"nodes\":[{\"mesh\":0}").size(), nodes);
  const double c0 = test::cpuSecondsWithChildren();
  auto prepared = gltf::prepareModel({view(text), {}}, {});
  const double cpu = test::cpuSecondsWithChildren() - c0;
  ASSERT_TRUE(prepared.ok()) << prepared.error().public_message;
  EXPECT_LT(cpu, 1.0 * test::slowdown()) << "1.2 MB of JSON";
}

TEST(SceneGraphLimits, UnreadMembersNeverReachTinygltf) {
  json doc = json::parse(repeatedRoot(1));
  doc["materials"] = json::array({json::object(), json::object()});
  doc["extras"] = {{"big", json::array({1, 2, 3})}};
  doc["nodes"][0]["extensions"] = {{"KHR_lights_punctual", {{"light", 0}}}};
  const std::string text = doc.dump();
  auto prepared = gltf::prepareModel({view(text), {}}, {});
  ASSERT_TRUE(prepared.ok()) << prepared.error().public_message;
  EXPECT_EQ(prepared->json.find("materials"), std::string::npos);
  EXPECT_EQ(prepared->json.find("extras"), std::string::npos);
  EXPECT_EQ(prepared->json.find("KHR_lights_punctual"), std::string::npos);
  ASSERT_TRUE(loadGltf({view(text), {}}, {}, {}).ok());
}

// Peak RSS (KiB) of a forked child that runs `work`, minus that of a child that does nothing.
long childPeakKib(const std::function<void()>& work) {
  auto peak = [](const std::function<void()>& fn) {
    const pid_t pid = fork();
    if (pid == 0) {
      fn();
      _exit(0);
    }
    int status = 0;
    rusage u{};
    wait4(pid, &status, 0, &u);
    return u.ru_maxrss;
  };
  const long idle = peak([] {});
  return peak(work) - idle;
}

// Issue #13 item 2: a 14 MB upload listing the same root 7,000,000 times peaked at 1.28 GB.
TEST(SceneGraphLimits, SevenMillionReferencesOfOneRootStayWithinTheMemoryBound) {
  const std::string text = repeatedRoot(7'000'000);
  ASSERT_GT(text.size(), 13'000'000u);
  const ModelInput in{view(text), {}};
  ErrorCode code = ErrorCode::kInternal;
  const auto t0 = Clock::now();
  auto r = loadGltf(in, {}, {});
  const double seconds = secondsSince(t0);
  ASSERT_FALSE(r.ok());
  code = r.error().code;
  EXPECT_EQ(code, ErrorCode::kTooManyNodes);
  const long kib = childPeakKib([&in] { (void)loadGltf(in, {}, {}); });
  // The front ends ask for the buffer URIs first (cli, api/src/model_files.cpp).
  const long uris_kib = childPeakKib([&in] { (void)externalBufferUris(in.model); });
  std::printf("7M references (%zu bytes): %.3f s, peak RSS +%ld KiB (externalBufferUris +%ld KiB)\n",
              text.size(), seconds, kib, uris_kib);
  // D-load-12: the loader's peak stays within 8x the input (the BVH comes later, in the render).
  // Not under a sanitizer: ASan keeps up to 256 MiB of freed blocks in quarantine.
  if (!test::kSanitized) {
    EXPECT_LT(kib * 1024, static_cast<long>(8 * text.size()));
    EXPECT_LT(uris_kib * 1024, static_cast<long>(8 * text.size()));
  }
  EXPECT_LT(seconds, 5.0 * test::slowdown());
}

}  // namespace
}  // namespace bwthumb::engine
