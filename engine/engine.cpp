// SPDX-License-Identifier: GPL-3.0-or-later
// The pipeline, written out once. Each stage is timed and followed by a deadline check.
#include "bwthumb/engine.h"

#include "bwthumb/core/load_model.h"
#include "core/bands.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <system_error>
#include <thread>

namespace bwthumb::engine {

namespace {

class StageClock {
 public:
  explicit StageClock(std::vector<StageTime>* out) : out_(out), start_(Clock::now()) {}
  void lap(const char* name) {
    auto now = Clock::now();
    out_->push_back({name, std::chrono::duration<double, std::milli>(now - start_).count()});
    start_ = now;
  }
  void restart() { start_ = Clock::now(); }

 private:
  using Clock = std::chrono::steady_clock;
  std::vector<StageTime>* out_;
  Clock::time_point start_;
};

Error deadlineError(const char* after_stage) {
  return makeError(ErrorCode::kDeadlineExceeded, "the thumbnail was not finished within the deadline",
                   std::string("deadline passed after stage ") + after_stage);
}

}  // namespace

Result<Analysis> Engine::analyse(const ModelInput& input, const AnalysisOptions& options,
                                 const Limits& limits, const Deadline& deadline) {
  if (options.internal_long_side < 16 || options.internal_long_side > limits.max_internal_side)
    return makeError(ErrorCode::kTooManyPixels, "the analysis resolution is outside the allowed range");
  if (!(options.aspect >= 1.0 / 64 && options.aspect <= 64))
    return makeError(ErrorCode::kInvalidParameter, "the output aspect ratio is outside [1/64, 64]");

  Analysis a;
  StageClock clock(&a.timings);

  LoadOptions load = options.load;
  load.deadline = deadline;
  auto soup = loadModel(input, load, limits);  // any input format (load_model.h)
  if (!soup) return std::move(soup).error();
  // D-quality-3: inward-facing shells around the scene (sky boxes) are not drawn.
  if (const auto shells = enclosingShells(*soup); !shells.empty() && shells.size() < soup->instances.size()) {
    removeInstanceTriangles(&*soup, shells);
    for (uint32_t i : shells)
      soup->report.warnings.push_back("mesh instance " + std::to_string(i) +
                                      " is an inward-facing shell around the scene; not drawn");
  }
  a.report = soup->report;
  clock.lap("load");
  if (deadline.expired()) return deadlineError("load");
  deadline.completed("load");

  const unsigned threads = resolveThreads(options.render.threads);
  a.threads = threads;
  ModelOptions model_options = options.model;
  model_options.threads = threads;
  auto model = buildModel(*soup, model_options, deadline);
  if (!model) return std::move(model).error();
  soup = makeError(ErrorCode::kInternal, "released");  // free the soup early
  a.model = std::move(model).value();
  clock.lap("weld");
  if (deadline.expired()) return deadlineError("weld");
  deadline.completed("weld");

  // Stage 3 (congruence, sharp edges) needs only the model; stages 4-5 (camera, render, patches)
  // need only the model and the view. With more than one thread (RenderOptions::threads) and a
  // model of some size, stage 3 runs on a helper thread beside 4-5; the results are the same.
  // The helper reads only a.model, which nothing writes meanwhile, and is joined before `a` is
  // used or destroyed, on every path (std::jthread, declared after `a`).
  struct ShapeWork {
    ShapeGraph shapes;
    std::vector<SharpEdge> sharp_edges;
    double congruence_ms = 0, sharp_edges_ms = 0;
  } shape_work;
  auto runShapeWork = [&a, &options, &deadline, &shape_work] {
    const auto t0 = std::chrono::steady_clock::now();
    shape_work.shapes = findCongruentComponents(a.model, options.congruence, deadline);
    const auto t1 = std::chrono::steady_clock::now();
    if (shape_work.shapes.complete && !deadline.expired())
      shape_work.sharp_edges = findSharpEdges(a.model, options.sharp_edges);
    const auto t2 = std::chrono::steady_clock::now();
    shape_work.congruence_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    shape_work.sharp_edges_ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
  };
  // Below a few thousand triangles stage 3 takes well under a millisecond (corpus: Duck 4,212
  // triangles, 0.7 ms), less than starting and joining a thread is worth.
  constexpr size_t kSideBySideMinTriangles = 4096;
  std::jthread helper;
  if (threads > 1 && a.model.triangles.size() >= kSideBySideMinTriangles) {
    try {
      helper = std::jthread(runShapeWork);
    } catch (const std::system_error&) {  // no thread: run it here below
    }
  }
  auto finishShapeWork = [&]() -> Status {
    if (helper.joinable()) helper.join();
    else runShapeWork();
    a.timings.push_back({"congruence", shape_work.congruence_ms});
    a.timings.push_back({"sharp_edges", shape_work.sharp_edges_ms});
    if (deadline.expired() || !shape_work.shapes.complete) return deadlineError("congruence");
    deadline.completed("congruence");
    a.shapes = std::move(shape_work.shapes);
    a.sharp_edges = std::move(shape_work.sharp_edges);
    return Ok{};
  };
  if (!helper.joinable()) {
    if (auto ok = finishShapeWork(); !ok) return std::move(ok).error();
  }
  clock.restart();

  int width, height;
  if (options.aspect >= 1) {
    width = static_cast<int>(options.internal_long_side);
    height = std::max(1, static_cast<int>(std::lround(options.internal_long_side / options.aspect)));
  } else {
    height = static_cast<int>(options.internal_long_side);
    width = std::max(1, static_cast<int>(std::lround(options.internal_long_side * options.aspect)));
  }
  auto camera = makeCamera(options.view, a.model, width, height);
  if (!camera) return std::move(camera).error();
  a.camera = *camera;
  auto buffers = renderBuffers(a.model, a.camera, options.render, deadline);
  if (!buffers) return std::move(buffers).error();
  a.buffers = std::move(buffers).value();
  clock.lap("render");
  if (deadline.expired()) return deadlineError("render");
  deadline.completed("render");
  if (a.buffers.hit_pixels == 0)
    return makeError(ErrorCode::kEmptyScene, "the model is not visible from this view");

  auto graph = buildPatchGraph(a.model, a.buffers, options.patches, deadline);
  if (!graph) return std::move(graph).error();
  a.graph = std::move(graph).value();
  clock.lap("patches");
  if (deadline.expired()) return deadlineError("patches");
  deadline.completed("patches");
  if (helper.joinable()) {
    if (auto ok = finishShapeWork(); !ok) return std::move(ok).error();
  }
  return a;
}

namespace {

struct Realised {
  Labels labels;
  std::vector<FeatureLine> lines;
  LayoutImage image;
};

// Feature lines traced for one request, reused by later requests with the same tracing options:
// only FeatureLine::kept depends on Width (keepFeatureLines).
struct TracedLines {
  bool valid = false;
  double depth_tolerance_px = 0;
  int boundary_clearance_px = 0;
  int chain_gap_px = 0;
  std::vector<FeatureLine> lines;
};

Result<Realised> realise(const Analysis& a, const OutputRequest& req, TracedLines* traced,
                         std::vector<StageTime>* timings, const Deadline& deadline) {
  StageClock clock(timings);
  Realised r;
  LayoutOptions lo = req.layout;
  lo.width_px = req.width_px;
  lo.fixed = req.fixed;
  if (req.separate_bases) {
    // World up: the model axis closest to the image's up direction.
    const Vec3 axes[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    Vec3 up = axes[1];
    double best = -1;
    for (const Vec3& ax : axes) {
      const double d = std::abs(dot(ax, a.camera.up));
      if (d > best) best = d, up = dot(ax, a.camera.up) < 0 ? ax * -1.0 : ax;
    }
    for (uint32_t c : findBases(a.model, a.graph, up)) lo.fixed.emplace(c, kWhite);
  }
  r.labels = optimizeLayout(a.graph, a.shapes, lo);
  clock.lap("optimise");
  if (deadline.expired()) return deadlineError("optimise");
  deadline.completed("optimise");
  FeatureLineOptions flo = req.feature_lines;
  flo.threads = a.threads;
  if (traced->valid && traced->depth_tolerance_px == flo.depth_tolerance_px &&
      traced->boundary_clearance_px == flo.boundary_clearance_px &&
      traced->chain_gap_px == flo.chain_gap_px) {
    r.lines = traced->lines;
    keepFeatureLines(a.graph, req.width_px, flo, &r.lines);
  } else {
    r.lines = traceFeatureLines(a.model, a.camera, a.buffers, a.graph, a.sharp_edges,
                                req.width_px, flo);
    *traced = {true, flo.depth_tolerance_px, flo.boundary_clearance_px, flo.chain_gap_px, r.lines};
  }
  r.image = realiseLayout(a.graph, r.labels, r.lines,
                          RealiseOptions{.width_px = req.width_px, .outline_px = req.outline_px});
  clock.lap("realise");
  if (deadline.expired()) return deadlineError("realise");
  deadline.completed("realise");
  return r;
}

Status encodeInto(const LayoutImage& image, const OutputRequest& req, Output* out,
                  std::vector<StageTime>* timings) {
  StageClock clock(timings);
  EncodeOptions eo;
  eo.width = req.width;
  eo.height = req.height;
  eo.background = req.background;
  eo.invert = req.invert;
  eo.width_px = req.width_px;
  switch (req.format) {
    case Format::kPng: {
      auto bytes = encodePng(image, eo);
      if (!bytes) return std::move(bytes).error();
      out->bytes = std::move(bytes).value();
      out->media_type = "image/png";
      clock.lap("encode_png");
      break;
    }
    case Format::kGray: {
      auto bytes = encodeGray(image, eo);
      if (!bytes) return std::move(bytes).error();
      out->bytes = std::move(bytes).value();
      out->media_type = "image/png";
      clock.lap("encode_gray");
      break;
    }
    case Format::kSvg: {
      auto svg = encodeSvg(image, eo);
      if (!svg) return std::move(svg).error();
      out->bytes.assign(svg->begin(), svg->end());
      out->media_type = "image/svg+xml";
      clock.lap("encode_svg");
      break;
    }
    case Format::kJson:
      out->media_type = "application/json";
      break;
    case Format::kGlb:
      return makeError(ErrorCode::kInvalidParameter, "the bw style has no glb output",
                       "encodeInto: Format::kGlb");
  }
  return Ok{};
}

Status checkRequest(const OutputRequest& req, const Limits& limits) {
  if (req.width < 1 || req.height < 1 || static_cast<uint32_t>(req.width) > limits.max_output_side ||
      static_cast<uint32_t>(req.height) > limits.max_output_side)
    return makeError(ErrorCode::kTooManyPixels,
                     "output size must be between 1 and " + std::to_string(limits.max_output_side) + " px");
  if (!(req.width_px > 0) || !std::isfinite(req.width_px))
    return makeError(ErrorCode::kInvalidParameter, "the minimum feature width must be positive");
  return Ok{};
}

}  // namespace

Result<Output> Engine::renderOutput(const Analysis& analysis, const OutputRequest& request,
                                    const Limits& limits, const Deadline& deadline) {
  auto all = renderAll(analysis, {request}, limits, deadline);
  if (!all) return std::move(all).error();
  return std::move(all->front());
}

Result<std::vector<Output>> Engine::renderAll(const Analysis& analysis,
                                              const std::vector<OutputRequest>& requests,
                                              const Limits& limits, const Deadline& deadline) {
  if (requests.empty() || requests.size() > limits.max_outputs)
    return makeError(ErrorCode::kInvalidParameter,
                     "between 1 and " + std::to_string(limits.max_outputs) + " outputs may be requested");
  for (const auto& r : requests) {
    auto ok = checkRequest(r, limits);
    if (!ok) return std::move(ok).error();
  }
  std::vector<Output> outputs(requests.size());
  std::vector<bool> done(requests.size(), false);
  TracedLines traced;
  for (size_t i = 0; i < requests.size(); ++i) {
    if (done[i]) continue;
    std::vector<StageTime> shared_timings;
    auto realised = realise(analysis, requests[i], &traced, &shared_timings, deadline);
    if (!realised) return std::move(realised).error();
    // Every later request with the same Width and constraints reuses this layout (§6.3: the
    // layout depends on Width, not on the output pixel size).
    for (size_t j = i; j < requests.size(); ++j) {
      if (done[j] || requests[j].width_px != requests[i].width_px ||
          requests[j].outline_px != requests[i].outline_px ||
          requests[j].separate_bases != requests[i].separate_bases || requests[j].fixed != requests[i].fixed)
        continue;
      Output& out = outputs[j];
      out.request = requests[j];
      out.labels = realised->labels;
      out.feature_lines = realised->lines;
      out.halos_drawn = realised->image.halos_drawn;
      out.lines_drawn = realised->image.lines_drawn;
      if (j == i) out.timings = shared_timings;
      auto ok = encodeInto(realised->image, requests[j], &out, &out.timings);
      if (!ok) return std::move(ok).error();
      done[j] = true;
    }
    if (deadline.expired()) return deadlineError("encode");
    deadline.completed("encode");
  }
  return outputs;
}

}  // namespace bwthumb::engine
