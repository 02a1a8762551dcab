// SPDX-License-Identifier: GPL-3.0-or-later
// The cost of view=auto and up=auto against a 256-px thumbnail of the same model, measured side by
// side in one loop (issue #14: at most 25%; docs/perf/view.md). Per iteration: the whole 256-px
// 1-bit job from the model's bytes with the fixed view (api::runJob: load, weld, shape analysis,
// BVH, render, patches, layout, PNG), then resolveView with view=auto and up=auto on that job's
// Prepared, whose ray scene of the render's quality is already built (view=auto casts through
// it: the only extra work is the casts, the scoring and the upright frame). Models: the corpus
// (one variant per model, BWTHUMB_CORPUS or ../shared/corpus) and two synthetic grids.
//
//   bwthumb_bench --benchmark_filter=ViewCost --benchmark_min_time=1x   (one iteration is enough)
#include <benchmark/benchmark.h>

#include <chrono>
#include <map>

#include "bwthumb/api/job_runner.h"
#include "bwthumb/api/model_files.h"
#include "bwthumb/api/params.h"
#include "bwthumb/engine.h"
#include "scenes.h"
#include "synthetic_gltf.h"
#include "test_paths.h"

namespace bwthumb::engine {
namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void viewCost(benchmark::State& state, const ModelInput& input) {
  auto params = api::parseRenderParams({{"size", "256"}, {"format", "png"}});
  if (!params) std::abort();
  ViewParams view_only = api::analysisOptions(*params).view;  // up=format
  view_only.auto_azimuth = view_only.auto_elevation = true;
  ViewParams automatic = view_only;
  automatic.up = UpAxis::kAuto;
  const Limits limits;
  double thumb_ms = 0, view_ms = 0, both_ms = 0;
  size_t triangles = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    auto job = api::runJob(input, *params, {}, limits, Deadline::never());
    if (!job) {
      state.SkipWithError(job.error().internal_message.c_str());
      return;
    }
    thumb_ms += msSince(t0);
    triangles = job->prepared->model.triangles.size();
    const BuildQuality quality =
        Engine::sceneQuality(*job->prepared, bw::Request::from(api::analysisOptions(*params)));
    auto t1 = std::chrono::steady_clock::now();
    auto view = Engine::resolveView(*job->prepared, view_only, quality, Deadline::never());
    if (!view) std::abort();
    view_ms += msSince(t1);
    t1 = std::chrono::steady_clock::now();
    auto both = Engine::resolveView(*job->prepared, automatic, quality, Deadline::never());
    if (!both) std::abort();
    both_ms += msSince(t1);
    benchmark::DoNotOptimize(view->azimuth_deg);
    benchmark::DoNotOptimize(both->azimuth_deg);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["tris"] = static_cast<double>(triangles);
  state.counters["thumb_ms"] = thumb_ms / n;
  state.counters["view_ms"] = view_ms / n;
  state.counters["view_up_ms"] = both_ms / n;
  state.counters["view_pct"] = 100 * view_ms / thumb_ms;
  state.counters["view_up_pct"] = 100 * both_ms / thumb_ms;
}

struct Models {
  std::map<std::string, api::ModelFiles> corpus;
  std::map<std::string, test::GltfFile> synthetic;
};

Models& models() {
  static Models m;
  return m;
}

test::SceneDesc cylinderGrid(int side) {
  test::SceneDesc scene;
  scene.meshes.push_back(test::cylinderMesh("c", 0.4, 1.5, 64));
  for (int i = 0; i < side; ++i)
    for (int j = 0; j < side; ++j)
      scene.nodes.push_back({"c", 0, test::translation({double(i), 0.3 * ((i + j) % 3), double(j)}) *
                                         test::rotationZ(((i * 7 + j * 3) % 5) * 9.0)});
  return scene;
}

const bool kRegistered = [] {
  Models& m = models();
  for (int side : {8, 40}) {
    const std::string name = "ViewCost/grid" + std::to_string(side);
    const auto& f = m.synthetic.emplace(name, test::writeGltf(cylinderGrid(side), {})).first->second;
    benchmark::RegisterBenchmark(name.c_str(), [&f](benchmark::State& s) { viewCost(s, f.input()); })
        ->Unit(benchmark::kMillisecond);
  }
  if (auto corpus = test::corpusDir())
    for (const auto& path : api::pickModelVariants(*corpus / "valid")) {
      auto files = api::readModelFiles(path, Limits{}.max_input_bytes);
      if (!files) continue;
      const std::string name = "ViewCost/" + path.parent_path().parent_path().filename().string();
      const auto& f = m.corpus.emplace(name, std::move(files).value()).first->second;
      benchmark::RegisterBenchmark(name.c_str(), [&f](benchmark::State& s) { viewCost(s, f.input()); })
          ->Unit(benchmark::kMillisecond);
    }
  return true;
}();

}  // namespace
}  // namespace bwthumb::engine
