// SPDX-License-Identifier: GPL-3.0-or-later
// Measurement helpers for scripts/bench.sh (not part of the product):
//
//   bwthumb_benchtool floor MODEL LONG_SIDE THREADS REPEATS
//       The hardware floor for one thumbnail: an Embree BVH build of the welded model plus one
//       primary ray per pixel of a LONG_SIDE image (8-ray packets, THREADS threads), nothing
//       else. Prints JSON {triangles, width, height, build_ms, trace_ms, floor_ms} (medians; the
//       build is the faster of Embree's LOW and MEDIUM qualities). Loading is not timed.
//   bwthumb_benchtool pipeline MODEL SIZE THREADS REPEATS
//       The whole thumbnail pipeline (Engine::analyse + renderAll, one SIZE-px PNG at the default
//       analysis resolution), REPEATS times in this process after one untimed warm-up run, as a
//       long-running server runs it: loading from memory, weld, congruence, render, patches,
//       optimise, realise, encode. Prints JSON {total_ms, internal, stages: {name: ms}} (medians).
//       The floor and this are measured in the same warm state, so their ratio compares work,
//       not process start-up (the CLI's whole-process times are in the peer table).
//   bwthumb_benchtool prepared MODEL SIZE THREADS REPEATS
//       What the server's Prepared cache saves: api::runJob of one SIZE-px PNG from the bytes
//       (prepare + render), then of a 64-px PNG and of another view (azimuth 120) reusing that job's
//       Prepared from an api::PreparedCache, REPEATS times after a warm-up. Prints JSON {cold_ms,
//       other_size_ms, other_view_ms} (medians).
//   bwthumb_benchtool stages [--cpu] SIZE THREADS REPEATS MODEL...
//       Every 3D stage against its own floor (docs/perf/floor.md), REPEATS times per model after a
//       warm-up, stage and floor alternating so that both see the same load. Stages run one after
//       the other with the pipeline's options for a SIZE-px PNG (THREADS threads); floors:
//         load        memcpy of the input bytes plus a write of the soup's corner positions, plus
//                     libdraco's decode of each Draco stream of a Draco model (D-load-13)
//         weld        one pass over the soup's corners: one hash insert of each position
//         congruence  one shape descriptor per component: mean and covariance of its vertices
//         sharp_edges one pass over the edges: one hash insert of each triangle side
//         render      BVH build + one primary ray per pixel (as `floor`, its own camera)
//       Prints a Markdown table (medians, ms) with stage ÷ floor per stage, the worst stage named.
//   bwthumb_benchtool digest [--threads N] MODEL...
//       Per model one line: the counts and an FNV-1a hash of the welded model (vertices,
//       triangles, components with their OBBs) and of the congruence graph (classes, edges,
//       counters), for checking that an optimisation of weld or congruence changes no result
//       (diff the output of two builds; the picture check is scripts/byte-identity.sh).
//   bwthumb_benchtool agree A.png B.png
//       Fraction of pixels with equal grey value (both images must have the same size).
//   bwthumb_benchtool dog-svg NORMALS.png SIZE OUT.svg
//       The vector baseline of §8.1: a difference-of-Gaussians edge image of a normal map resized
//       to SIZE (long side), traced by Potrace with its default parameters. Prints JSON {anchors,
//       paths, bytes}; anchors count like engine::SvgStats (1 per Bezier, 2 per corner segment).
//   bwthumb_benchtool quality PATH [--sizes ...] [--only ...] [--out DIR] [key=value ...]
//   bwthumb_benchtool montage OUT.png CELL ROW...
//       Picture-quality figures and contact sheets (tools/quality.h, docs/perf/quality.md).
#include <draco/compression/decode.h>
#include <embree3/rtcore.h>
#include <nlohmann/json.hpp>
#include <sys/resource.h>
#include <potracelib.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cstring>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "bwthumb/api/job_runner.h"
#include "bwthumb/api/model_files.h"
#include "bwthumb/api/params.h"
#include "bwthumb/api/process.h"
#include "bwthumb/engine.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/load_model.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/render.h"
#include "bwthumb/core/sharp_edges.h"
#include "quality.h"

namespace {

using namespace bwthumb;
using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

int usage() {
  std::fprintf(stderr,
               "usage: bwthumb_benchtool floor MODEL LONG_SIDE THREADS REPEATS\n"
               "       bwthumb_benchtool pipeline MODEL SIZE THREADS REPEATS\n"
               "       bwthumb_benchtool stages [--cpu] SIZE THREADS REPEATS MODEL...\n"
               "       bwthumb_benchtool digest [--threads N] MODEL...\n"
               "       bwthumb_benchtool agree A.png B.png\n"
               "       bwthumb_benchtool dog-svg NORMALS.png SIZE OUT.svg\n"
               "       bwthumb_benchtool quality PATH [--sizes 64,128,256,1024] [--only A,B] [--out DIR] [key=value ...]\n"
               "       bwthumb_benchtool montage OUT.png CELL 'label|a.png|b.png' ...\n");
  return 2;
}

// One BVH build at `quality` plus one packet ray per pixel; returns {build_ms, trace_ms}.
std::pair<double, double> buildAndTrace(const engine::Model& model, const engine::Camera& cam,
                                        RTCBuildQuality quality, unsigned threads) {
  const auto t0 = Clock::now();
  const std::string cfg = "threads=" + std::to_string(threads);
  RTCDevice device = rtcNewDevice(cfg.c_str());
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneBuildQuality(scene, quality);
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  rtcSetGeometryBuildQuality(geom, quality);
  std::vector<float> verts(model.vertices.size() * 3 + 4, 0.0f);
  for (size_t i = 0; i < model.vertices.size(); ++i) {
    verts[3 * i] = model.vertices[i].x;
    verts[3 * i + 1] = model.vertices[i].y;
    verts[3 * i + 2] = model.vertices[i].z;
  }
  rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, verts.data(), 0,
                             3 * sizeof(float), model.vertices.size());
  rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, model.triangles.data(),
                             0, sizeof(model.triangles[0]), model.triangles.size());
  rtcCommitGeometry(geom);
  rtcAttachGeometry(scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(scene);
  const double build_ms = msSince(t0);

  const auto t1 = Clock::now();
  std::vector<uint32_t> prim(static_cast<size_t>(cam.width) * cam.height);
  std::atomic<int> next_row{0};
  auto work = [&] {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    alignas(32) RTCRayHit8 rh;
    alignas(32) int valid[8];
    for (;;) {
      const int ty = next_row.fetch_add(2);
      if (ty >= cam.height) break;
      for (int tx = 0; tx < cam.width; tx += 4) {
        for (int l = 0; l < 8; ++l) {
          const int px = tx + l % 4, py = ty + l / 4;
          valid[l] = (px < cam.width && py < cam.height) ? -1 : 0;
          engine::Vec3 o, d;
          cam.ray(px + 0.5, py + 0.5, &o, &d);
          rh.ray.org_x[l] = float(o.x), rh.ray.org_y[l] = float(o.y), rh.ray.org_z[l] = float(o.z);
          rh.ray.dir_x[l] = float(d.x), rh.ray.dir_y[l] = float(d.y), rh.ray.dir_z[l] = float(d.z);
          rh.ray.tnear[l] = 0, rh.ray.tfar[l] = std::numeric_limits<float>::infinity();
          rh.ray.time[l] = 0, rh.ray.mask[l] = 0xFFFFFFFFu, rh.ray.id[l] = 0, rh.ray.flags[l] = 0;
          rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
          rh.hit.instID[0][l] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect8(valid, scene, &ctx, &rh);
        for (int l = 0; l < 8; ++l)
          if (valid[l])
            prim[static_cast<size_t>(ty + l / 4) * cam.width + tx + l % 4] = rh.hit.primID[l];
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned k = 1; k < threads; ++k) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  const double trace_ms = msSince(t1);
  rtcReleaseScene(scene);
  rtcReleaseDevice(device);
  return {build_ms, trace_ms};
}

int cmdFloor(int argc, char** argv) {
  if (argc != 6) return usage();
  const int long_side = std::atoi(argv[3]);
  unsigned threads = static_cast<unsigned>(std::atoi(argv[4]));
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  const int repeats = std::max(1, std::atoi(argv[5]));
  engine::Limits limits;
  auto files = api::readModelFiles(argv[2], limits.max_input_bytes);
  if (!files) return std::fprintf(stderr, "cannot read %s\n", argv[2]), 1;
  auto soup = engine::loadGltf(files->input(), {}, limits);
  if (!soup) return std::fprintf(stderr, "cannot load %s\n", argv[2]), 1;
  auto model = engine::buildModel(*soup, {});
  if (!model) return std::fprintf(stderr, "cannot build %s\n", argv[2]), 1;
  auto cam = engine::makeCamera({}, *model, long_side, long_side);
  if (!cam) return std::fprintf(stderr, "no camera for %s\n", argv[2]), 1;
  std::vector<double> build, trace, total;
  for (int r = 0; r < repeats; ++r) {
    double best = std::numeric_limits<double>::infinity(), b = 0, t = 0;
    for (RTCBuildQuality q : {RTC_BUILD_QUALITY_LOW, RTC_BUILD_QUALITY_MEDIUM}) {
      auto [bm, tm] = buildAndTrace(*model, *cam, q, threads);
      if (bm + tm < best) best = bm + tm, b = bm, t = tm;
    }
    build.push_back(b), trace.push_back(t), total.push_back(best);
  }
  // The engine's own stage on the same camera, for comparison.
  std::vector<double> eb, et, ea;
  engine::RenderOptions ro;
  ro.threads = threads;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = Clock::now();
    auto buffers = engine::renderBuffers(*model, *cam, ro, engine::Deadline::never());
    ea.push_back(msSince(t0));
    if (!buffers) return std::fprintf(stderr, "renderBuffers failed\n"), 1;
    eb.push_back(buffers->build_seconds * 1e3), et.push_back(buffers->trace_seconds * 1e3);
  }
  std::printf("{\"triangles\": %zu, \"width\": %d, \"height\": %d, \"build_ms\": %.3f, "
              "\"trace_ms\": %.3f, \"floor_ms\": %.3f, \"engine_build_ms\": %.3f, "
              "\"engine_trace_ms\": %.3f, \"engine_render_ms\": %.3f}\n",
              model->triangles.size(), cam->width, cam->height, median(build), median(trace),
              median(total), median(eb), median(et), median(ea));
  return 0;
}

int cmdPipeline(int argc, char** argv) {
  if (argc != 6) return usage();
  const int size = std::atoi(argv[3]);
  const auto threads = static_cast<unsigned>(std::max(0, std::atoi(argv[4])));
  const int repeats = std::max(1, std::atoi(argv[5]));
  engine::Limits limits;
  auto files = api::readModelFiles(argv[2], limits.max_input_bytes);
  if (!files) return std::fprintf(stderr, "cannot read %s\n", argv[2]), 1;
  auto params = api::parseRenderParams({{"size", std::to_string(size)}, {"format", "png"}});
  if (!params) return std::fprintf(stderr, "bad size %s\n", argv[3]), 1;
  const uint32_t internal = api::internalLongSide(*params);
  engine::AnalysisOptions options = api::analysisOptions(*params);
  options.render.threads = threads;
  options.patches.threads = threads;
  const auto requests = api::outputRequests(*params, internal);
  std::vector<double> totals;
  std::map<std::string, std::vector<double>> stages;
  for (int r = 0; r <= repeats; ++r) {
    const auto t0 = Clock::now();
    auto analysis = engine::Engine::analyse(files->input(), options, limits, engine::Deadline::never());
    if (!analysis) return std::fprintf(stderr, "analyse failed: %s\n", analysis.error().public_message.c_str()), 1;
    auto outputs = engine::Engine::renderAll(*analysis, requests, limits, engine::Deadline::never());
    if (!outputs) return std::fprintf(stderr, "render failed: %s\n", outputs.error().public_message.c_str()), 1;
    const double total = msSince(t0);
    if (r == 0) continue;  // warm-up: first Embree device, TBB threads, heap growth
    totals.push_back(total);
    for (const auto& t : analysis->timings) stages[t.name].push_back(t.ms);
    for (const auto& o : *outputs)
      for (const auto& t : o.timings) stages[t.name].push_back(t.ms);
  }
  std::printf("{\"total_ms\": %.3f, \"internal\": %u, \"stages\": {", median(totals), internal);
  const char* sep = "";
  for (const auto& [name, v] : stages) std::printf("%s\"%s\": %.3f", std::exchange(sep, ", "), name.c_str(), median(v));
  std::printf("}}\n");
  return 0;
}

// ---------------------------------------------------------------------------------------------
// stages: each 3D stage against its floor.

// Linear-probing set of 64-bit keys (the floors' "one hash insert"); returns the distinct count.
size_t countDistinct(const uint64_t* keys, size_t n) {
  size_t cap = 64;
  while (cap < 2 * n) cap *= 2;
  std::vector<uint64_t> slots(cap, ~uint64_t{0});
  size_t distinct = 0;
  for (size_t i = 0; i < n; ++i) {
    const uint64_t k = keys[i];
    uint64_t h = k ^ (k >> 30);  // splitmix64 finaliser, as the engine's tables
    h *= 0xBF58476D1CE4E5B9ull;
    h ^= h >> 27;
    h *= 0x94D049BB133111EBull;
    h ^= h >> 31;
    for (size_t j = h & (cap - 1);; j = (j + 1) & (cap - 1)) {
      if (slots[j] == k) break;
      if (slots[j] == ~uint64_t{0}) {
        slots[j] = k, ++distinct;
        break;
      }
    }
  }
  return distinct;
}

volatile size_t g_sink;  // keeps the floors' results alive
bool g_cpu_clock = false;  // stages --cpu

// The stages tool's clock: wall time, or the process's CPU time with --cpu.
struct StageClock {
  static Clock::time_point now() {
    if (!g_cpu_clock) return Clock::now();
    // This process's threads plus its waited-for children (the Draco and 3MF readers run in a
    // forked child, isolated_run.h).
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    rusage children{};
    getrusage(RUSAGE_CHILDREN, &children);
    const auto us = [](const timeval& t) { return std::chrono::seconds(t.tv_sec) + std::chrono::microseconds(t.tv_usec); };
    return Clock::time_point(std::chrono::duration_cast<Clock::duration>(
        std::chrono::seconds(ts.tv_sec) + std::chrono::nanoseconds(ts.tv_nsec) + us(children.ru_utime) +
        us(children.ru_stime)));
  }
};
double stageMsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(StageClock::now() - t0).count();
}

// The Draco bitstreams of a glTF's primitives (KHR_draco_mesh_compression bufferViews), each once
// (a .glb's BIN chunk or an external buffer by its URI); empty for any other file.
std::vector<std::vector<char>> dracoStreamsOf(const engine::ModelInput& input);

// As dracoStreamsOf, empty for a document it cannot read (the load stage reports those).
std::vector<std::vector<char>> dracoStreams(const engine::ModelInput& input) {
  try {
    return dracoStreamsOf(input);
  } catch (const nlohmann::json::exception&) {
    return {};
  }
}

std::vector<std::vector<char>> dracoStreamsOf(const engine::ModelInput& input) {
  std::vector<std::vector<char>> out;
  const engine::ByteView m = input.model;
  nlohmann::json doc;
  engine::ByteView bin;
  if (m.size() >= 20 && std::memcmp(m.data(), "glTF", 4) == 0) {
    uint32_t json_len = 0;
    std::memcpy(&json_len, m.data() + 12, 4);
    if (20ull + json_len > m.size()) return out;
    doc = nlohmann::json::parse(m.data() + 20, m.data() + 20 + json_len, nullptr, false);
    const size_t at = 20ull + json_len;
    uint32_t bin_len = 0;
    if (at + 8 <= m.size()) std::memcpy(&bin_len, m.data() + at, 4);
    if (at + 8 + bin_len <= m.size()) bin = engine::ByteView(m.data() + at + 8, bin_len);
  } else {
    doc = nlohmann::json::parse(m.data(), m.data() + m.size(), nullptr, false);
  }
  if (!doc.is_object() || !doc.contains("meshes")) return out;
  std::vector<int> seen;
  for (const auto& mesh : doc["meshes"])
    for (const auto& prim : mesh.value("primitives", nlohmann::json::array())) {
      const auto ext = prim.value("extensions", nlohmann::json::object());
      if (!ext.contains("KHR_draco_mesh_compression")) continue;
      const int view = ext["KHR_draco_mesh_compression"].value("bufferView", -1);
      if (view < 0 || std::find(seen.begin(), seen.end(), view) != seen.end()) continue;
      seen.push_back(view);
      const auto& bv = doc["bufferViews"].at(static_cast<size_t>(view));
      const auto& buffer = doc["buffers"].at(bv.value("buffer", 0));
      engine::ByteView data = bin;
      if (buffer.contains("uri")) {
        const auto it = input.resources.find(buffer["uri"].get<std::string>());
        if (it == input.resources.end()) continue;
        data = it->second;
      }
      const size_t offset = bv.value("byteOffset", size_t{0}), length = bv.value("byteLength", size_t{0});
      if (offset + length > data.size()) continue;
      out.emplace_back(reinterpret_cast<const char*>(data.data()) + offset,
                       reinterpret_cast<const char*>(data.data()) + offset + length);
    }
  return out;
}

// D-load-13: the floor of a Draco model's load adds libdraco's own decode of every Draco stream
// (in this process, no child, no copy of its output).
double floorDracoDecode(const std::vector<std::vector<char>>& streams) {
  const auto t0 = StageClock::now();
  size_t points = 0;
  for (const auto& s : streams) {
    draco::DecoderBuffer buffer;
    buffer.Init(s.data(), s.size());
    draco::Decoder decoder;
    auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
    if (decoded.ok() && decoded.value()) points += decoded.value()->num_points();
  }
  g_sink = points;
  return stageMsSince(t0);
}

double floorLoad(const engine::ModelInput& input, const engine::MeshSoup& soup) {
  const auto t0 = StageClock::now();
  size_t bytes = input.model.size();
  for (const auto& [uri, view] : input.resources) bytes += view.size();
  std::vector<uint8_t> copy(bytes);
  size_t at = 0;
  std::memcpy(copy.data(), input.model.data(), input.model.size());
  at += input.model.size();
  for (const auto& [uri, view] : input.resources) {
    std::memcpy(copy.data() + at, view.data(), view.size());
    at += view.size();
  }
  std::vector<engine::Vec3f> positions(soup.positions.size());
  std::memcpy(positions.data(), soup.positions.data(), positions.size() * sizeof(engine::Vec3f));
  g_sink = copy[bytes / 2] + static_cast<size_t>(positions[positions.size() / 2].x);
  return stageMsSince(t0);
}

double floorWeld(const engine::MeshSoup& soup) {
  const auto t0 = StageClock::now();
  std::vector<uint64_t> keys(soup.positions.size());
  for (size_t c = 0; c < keys.size(); ++c) {
    const engine::Vec3f& p = soup.positions[c];
    keys[c] = (uint64_t{std::bit_cast<uint32_t>(p.x)} << 32 | std::bit_cast<uint32_t>(p.y)) ^
              (uint64_t{std::bit_cast<uint32_t>(p.z)} * 0xFF51AFD7ED558CCDull);
  }
  g_sink = countDistinct(keys.data(), keys.size());
  return stageMsSince(t0);
}

double floorCongruence(const engine::Model& model) {
  const auto t0 = StageClock::now();
  double acc = 0;
  for (const auto& comp : model.components) {
    engine::Vec3 mean;
    for (uint32_t v : comp.vertices) mean += model.vertices[v].toDouble();
    mean = mean / static_cast<double>(std::max<size_t>(1, comp.vertices.size()));
    double cov[6] = {};
    for (uint32_t v : comp.vertices) {
      const engine::Vec3 d = model.vertices[v].toDouble() - mean;
      cov[0] += d.x * d.x, cov[1] += d.x * d.y, cov[2] += d.x * d.z;
      cov[3] += d.y * d.y, cov[4] += d.y * d.z, cov[5] += d.z * d.z;
    }
    acc += cov[0] + cov[3] + cov[5];
  }
  g_sink = static_cast<size_t>(acc);
  return stageMsSince(t0);
}

double floorSharpEdges(const engine::Model& model) {
  const auto t0 = StageClock::now();
  std::vector<uint64_t> keys(3 * model.triangles.size());
  for (size_t t = 0; t < model.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = model.triangles[t][k], b = model.triangles[t][(k + 1) % 3];
      keys[3 * t + k] = uint64_t{std::min(a, b)} << 32 | std::max(a, b);
    }
  g_sink = countDistinct(keys.data(), keys.size());
  return stageMsSince(t0);
}

int cmdStages(int argc, char** argv) {
  // --cpu: CPU time (the process's and its readers' children's) instead of wall time, for runs
  // with THREADS 1 on a loaded machine (a stage of 100 ms is preempted many times there, a floor of
  // 1 ms hardly ever).
  if (argc > 2 && std::string(argv[1 + 1]) == "--cpu") {
    g_cpu_clock = true;
    ++argv, --argc;
  }
  if (argc < 6) return usage();
  const int size = std::atoi(argv[2]);
  const auto threads = static_cast<unsigned>(std::max(0, std::atoi(argv[3])));
  const int repeats = std::max(1, std::atoi(argv[4]));
  auto params = api::parseRenderParams({{"size", std::to_string(size)}, {"format", "png"}});
  if (!params) return std::fprintf(stderr, "bad size %s\n", argv[2]), 1;
  const uint32_t internal = api::internalLongSide(*params);
  engine::AnalysisOptions options = api::analysisOptions(*params);
  options.render.threads = threads;
  options.patches.threads = threads;
  const unsigned resolved = threads > 0 ? threads : std::max(1u, std::thread::hardware_concurrency());
  options.congruence.threads = resolved;
  const char* names[] = {"load", "weld", "congruence", "sharp_edges", "render"};
  std::printf("| model | triangles | components |");
  for (const char* n : names) std::printf(" %s ms | floor | ÷ |", n);
  std::printf(" worst |\n|---|---|---|");
  for (size_t i = 0; i < std::size(names); ++i) std::printf("---|---|---|");
  std::printf("---|\n");
  engine::Limits limits;
  for (int mi = 5; mi < argc; ++mi) {
    auto files = api::readModelFiles(argv[mi], limits.max_input_bytes);
    if (!files) return std::fprintf(stderr, "cannot read %s\n", argv[mi]), 1;
    const engine::ModelInput input = files->input();
    const auto draco = dracoStreams(input);
    std::vector<double> stage[5], floor[5];
    size_t triangles = 0, components = 0;
    for (int r = 0; r <= repeats; ++r) {
      double s[5], f[5];
      auto t0 = StageClock::now();
      auto soup = engine::loadModel(input, options.load, limits);
      s[0] = stageMsSince(t0);
      if (!soup) return std::fprintf(stderr, "cannot load %s\n", argv[mi]), 1;
      f[0] = floorLoad(input, *soup) + (draco.empty() ? 0.0 : floorDracoDecode(draco));
      engine::ModelOptions mo = options.model;
      mo.threads = resolved;
      t0 = StageClock::now();
      auto model = engine::buildModel(*soup, mo, engine::Deadline::never());
      s[1] = stageMsSince(t0);
      if (!model) return std::fprintf(stderr, "cannot build %s\n", argv[mi]), 1;
      f[1] = floorWeld(*soup);
      soup = engine::MeshSoup{};
      t0 = StageClock::now();
      auto shapes = engine::findCongruentComponents(*model, options.congruence, engine::Deadline::never());
      s[2] = stageMsSince(t0);
      f[2] = floorCongruence(*model);
      t0 = StageClock::now();
      auto sharp = engine::findSharpEdges(*model, options.sharp_edges);
      s[3] = stageMsSince(t0);
      f[3] = floorSharpEdges(*model);
      g_sink = shapes.classes.size() + sharp.size();
      // The render stage is priced at the default angles with the glTF up axis: the view choice
      // (view=auto, up=auto) is not part of it.
      engine::ViewParams view = options.view;
      view.auto_azimuth = view.auto_elevation = false;
      if (!view.resolved()) view.up = engine::UpAxis::kY;
      auto cam = engine::makeCamera(view, *model, static_cast<int>(internal), static_cast<int>(internal));
      if (!cam) return std::fprintf(stderr, "no camera for %s\n", argv[mi]), 1;
      t0 = StageClock::now();
      engine::RaySceneOptions so;
      so.threads = resolved;
      so.quality = engine::resolveBuildQuality(options.render.build_quality,
                                               size_t{internal} * internal, model->triangles.size());
      auto scene = engine::RayScene::build(*model, so, engine::Deadline::never());
      if (!scene) return std::fprintf(stderr, "no ray scene for %s\n", argv[mi]), 1;
      engine::RenderOptions ro = options.render;
      ro.threads = resolved;
      auto buffers = engine::renderBuffers(*scene, *cam, ro, engine::Deadline::never());
      s[4] = stageMsSince(t0);
      if (!buffers) return std::fprintf(stderr, "render failed for %s\n", argv[mi]), 1;
      double best = std::numeric_limits<double>::infinity();
      for (RTCBuildQuality q : {RTC_BUILD_QUALITY_LOW, RTC_BUILD_QUALITY_MEDIUM}) {
        const auto tq = StageClock::now();
        buildAndTrace(*model, *cam, q, resolved);
        best = std::min(best, stageMsSince(tq));
      }
      f[4] = best;
      triangles = model->triangles.size(), components = model->components.size();
      if (r == 0) continue;  // warm-up
      for (int k = 0; k < 5; ++k) stage[k].push_back(s[k]), floor[k].push_back(f[k]);
    }
    std::string name = argv[mi];
    if (const auto slash = name.find_last_of('/'); slash != std::string::npos) name = name.substr(slash + 1);
    std::printf("| %s | %zu | %zu |", name.c_str(), triangles, components);
    double worst = 0;
    const char* worst_name = "";
    for (int k = 0; k < 5; ++k) {
      const double sm = median(stage[k]), fm = std::max(median(floor[k]), 1e-3);
      std::printf(" %.2f | %.2f | %.1f |", sm, fm, sm / fm);
      if (sm / fm > worst) worst = sm / fm, worst_name = names[k];
    }
    std::printf(" %s %.1f |\n", worst_name, worst);
    std::fflush(stdout);
  }
  return 0;
}

// FNV-1a over raw bytes.
struct Fnv {
  uint64_t h = 0xCBF29CE484222325ull;
  void add(const void* data, size_t n) {
    const auto* b = static_cast<const uint8_t*>(data);
    for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 0x100000001B3ull;
  }
  template <class T>
  void pod(const T& v) {
    add(&v, sizeof v);
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    pod(v.size());
    if (!v.empty()) add(v.data(), v.size() * sizeof(T));
  }
};

int cmdDigest(int argc, char** argv) {
  // --threads N: the weld's and the congruence frames' threads (default 1); the digest must not
  // depend on it.
  unsigned threads = 1;
  if (argc > 3 && std::string(argv[2]) == "--threads") {
    threads = static_cast<unsigned>(std::max(0, std::atoi(argv[3])));
    argv += 2, argc -= 2;
  }
  if (argc < 3) return usage();
  auto params = api::parseRenderParams({{"size", "256"}, {"format", "png"}});
  engine::AnalysisOptions options = api::analysisOptions(*params);
  options.model.threads = threads;
  options.congruence.threads = threads;
  engine::Limits limits;
  for (int mi = 2; mi < argc; ++mi) {
    auto files = api::readModelFiles(argv[mi], limits.max_input_bytes);
    if (!files) return std::fprintf(stderr, "cannot read %s\n", argv[mi]), 1;
    auto soup = engine::loadModel(files->input(), options.load, limits);
    if (!soup) return std::fprintf(stderr, "cannot load %s\n", argv[mi]), 1;
    Fnv soup_hash;
    soup_hash.vec(soup->positions);
    auto model = engine::buildModel(*soup, options.model, engine::Deadline::never());
    if (!model) return std::fprintf(stderr, "cannot build %s\n", argv[mi]), 1;
    Fnv model_hash;
    model_hash.vec(model->vertices);
    model_hash.vec(model->triangles);
    model_hash.vec(model->triangle_component);
    model_hash.vec(model->triangle_source);
    for (const auto& c : model->components) {
      model_hash.vec(c.triangles);
      model_hash.vec(c.vertices);
      model_hash.pod(c.area);
      model_hash.pod(c.obb);
      model_hash.pod(c.instance);
      model_hash.pod(c.mesh);
    }
    const auto shapes = engine::findCongruentComponents(*model, options.congruence, engine::Deadline::never());
    Fnv shape_hash;
    shape_hash.vec(shapes.component_class);
    for (const auto& c : shapes.classes) shape_hash.vec(c);
    shape_hash.vec(shapes.edges);
    for (uint64_t v : {shapes.shape_tests, shapes.candidate_pairs, shapes.instanced, shapes.mirror_images,
                       shapes.without_partner})
      shape_hash.pod(v);
    std::string name = argv[mi];
    if (const auto slash = name.find_last_of('/'); slash != std::string::npos) name = name.substr(slash + 1);
    std::printf("%s soup %zu %016llx model %zu v %zu t %zu c %016llx shapes %zu classes %zu edges %016llx\n",
                name.c_str(), soup->positions.size(), static_cast<unsigned long long>(soup_hash.h),
                model->vertices.size(), model->triangles.size(), model->components.size(),
                static_cast<unsigned long long>(model_hash.h), shapes.classes.size(), shapes.edges.size(),
                static_cast<unsigned long long>(shape_hash.h));
  }
  return 0;
}

int cmdPrepared(int argc, char** argv) {
  if (argc != 6) return usage();
  const int size = std::atoi(argv[3]);
  const auto threads = static_cast<unsigned>(std::max(0, std::atoi(argv[4])));
  const int repeats = std::max(1, std::atoi(argv[5]));
  engine::Limits limits;
  auto files = api::readModelFiles(argv[2], limits.max_input_bytes);
  if (!files) return std::fprintf(stderr, "cannot read %s\n", argv[2]), 1;
  auto first = api::parseRenderParams({{"size", std::to_string(size)}, {"format", "png"}});
  auto other_size = api::parseRenderParams({{"size", "64"}, {"format", "png"}});
  auto other_view = api::parseRenderParams({{"size", std::to_string(size)}, {"format", "png"}, {"azimuth", "120"}});
  if (!first || !other_size || !other_view) return std::fprintf(stderr, "bad size %s\n", argv[3]), 1;
  std::vector<double> cold, sized, viewed;
  for (int r = 0; r <= repeats; ++r) {
    api::PreparedCache cache(size_t{1} << 30);
    api::JobOptions options;
    options.threads = threads;
    options.cache = &cache;
    options.model_hash = "bench";
    double ms[3];
    const api::RenderParams* params[3] = {&*first, &*other_size, &*other_view};
    for (int k = 0; k < 3; ++k) {
      const auto t0 = Clock::now();
      auto job = api::runJob(files->input(), *params[k], options, limits, engine::Deadline::never());
      if (!job) return std::fprintf(stderr, "job failed: %s\n", job.error().public_message.c_str()), 1;
      ms[k] = msSince(t0);
      if (k > 0 && !job->prepared_from_cache) return std::fprintf(stderr, "the cache missed\n"), 1;
    }
    if (r == 0) continue;
    cold.push_back(ms[0]);
    sized.push_back(ms[1]);
    viewed.push_back(ms[2]);
  }
  std::printf("{\"cold_ms\": %.3f, \"other_size_ms\": %.3f, \"other_view_ms\": %.3f}\n", median(cold),
              median(sized), median(viewed));
  return 0;
}

int cmdAgree(int argc, char** argv) {
  if (argc != 4) return usage();
  cv::Mat a = cv::imread(argv[2], cv::IMREAD_GRAYSCALE), b = cv::imread(argv[3], cv::IMREAD_GRAYSCALE);
  if (a.empty() || b.empty() || a.size() != b.size())
    return std::fprintf(stderr, "images missing or of different sizes\n"), 1;
  const double equal = static_cast<double>(a.total() - cv::countNonZero(a != b));
  std::printf("%.6f\n", equal / static_cast<double>(a.total()));
  return 0;
}

int cmdDogSvg(int argc, char** argv) {
  if (argc != 5) return usage();
  cv::Mat normals = cv::imread(argv[2], cv::IMREAD_COLOR);
  const int size = std::atoi(argv[3]);
  if (normals.empty() || size < 8) return std::fprintf(stderr, "bad normal map or size\n"), 1;
  const double f = static_cast<double>(size) / std::max(normals.cols, normals.rows);
  cv::Mat small;
  if (f != 1.0) cv::resize(normals, small, cv::Size(), f, f, cv::INTER_AREA);
  else small = normals;
  // DoG per channel (sigma 1 and 1.6, the usual Marr-Hildreth ratio), edge strength = max channel.
  cv::Mat fl, g1, g2;
  small.convertTo(fl, CV_32FC3, 1.0 / 255);
  cv::GaussianBlur(fl, g1, cv::Size(0, 0), 1.0);
  cv::GaussianBlur(fl, g2, cv::Size(0, 0), 1.6);
  cv::Mat dog = cv::abs(g1 - g2);
  std::vector<cv::Mat> ch;
  cv::split(dog, ch);
  cv::Mat edge = cv::max(cv::max(ch[0], ch[1]), ch[2]);
  cv::Mat mask = edge > 0.02f;
  potrace_bitmap_t bm;
  constexpr int kBits = static_cast<int>(sizeof(potrace_word) * 8);
  bm.w = mask.cols, bm.h = mask.rows, bm.dy = (mask.cols + kBits - 1) / kBits;
  std::vector<potrace_word> words(static_cast<size_t>(bm.dy) * bm.h, 0);
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x)
      if (mask.at<uint8_t>(y, x))
        words[static_cast<size_t>(y) * bm.dy + x / kBits] |= potrace_word{1} << (kBits - 1 - x % kBits);
  bm.map = words.data();
  potrace_param_t* param = potrace_param_default();
  potrace_state_t* st = potrace_trace(param, &bm);
  if (!st || st->status != POTRACE_STATUS_OK) return std::fprintf(stderr, "potrace failed\n"), 1;
  uint64_t anchors = 0, paths = 0;
  std::string d;
  char buf[160];
  for (const potrace_path_t* p = st->plist; p; p = p->next) {
    const potrace_curve_t& c = p->curve;
    if (c.n <= 0) continue;
    ++paths;
    std::snprintf(buf, sizeof buf, "M%.2f %.2f", c.c[c.n - 1][2].x, c.c[c.n - 1][2].y);
    d += buf;
    for (int i = 0; i < c.n; ++i) {
      if (c.tag[i] == POTRACE_CORNER) {
        std::snprintf(buf, sizeof buf, "L%.2f %.2f %.2f %.2f", c.c[i][1].x, c.c[i][1].y, c.c[i][2].x,
                      c.c[i][2].y);
        anchors += 2;
      } else {
        std::snprintf(buf, sizeof buf, "C%.2f %.2f %.2f %.2f %.2f %.2f", c.c[i][0].x, c.c[i][0].y,
                      c.c[i][1].x, c.c[i][1].y, c.c[i][2].x, c.c[i][2].y);
        anchors += 1;
      }
      d += buf;
    }
    d += 'z';
  }
  potrace_state_free(st);
  potrace_param_free(param);
  const std::string svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(mask.cols) +
                          "\" height=\"" + std::to_string(mask.rows) + "\"><path fill-rule=\"evenodd\" d=\"" +
                          d + "\"/></svg>\n";
  std::ofstream(argv[4], std::ios::binary) << svg;
  std::printf("{\"anchors\": %llu, \"paths\": %llu, \"bytes\": %zu}\n",
              static_cast<unsigned long long>(anchors), static_cast<unsigned long long>(paths), svg.size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  bwthumb::api::tuneAllocator();  // as the CLI and the server run
  if (argc < 2) return usage();
  const std::string cmd = argv[1];
  if (cmd == "floor") return cmdFloor(argc, argv);
  if (cmd == "pipeline") return cmdPipeline(argc, argv);
  if (cmd == "stages") return cmdStages(argc, argv);
  if (cmd == "quality") return bwthumb::bench::cmdQuality(argc, argv);
  if (cmd == "why") return bwthumb::bench::cmdWhy(argc, argv);
  if (cmd == "montage") return bwthumb::bench::cmdMontage(argc, argv);
  if (cmd == "agree") return cmdAgree(argc, argv);
  if (cmd == "digest") return cmdDigest(argc, argv);
  if (cmd == "prepared") return cmdPrepared(argc, argv);
  if (cmd == "dog-svg") return cmdDogSvg(argc, argv);
  return usage();
}
