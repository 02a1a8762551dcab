// SPDX-License-Identifier: GPL-3.0-or-later
// The pipeline, written out once: prepare (load, weld, congruence || sharp edges, ray scenes on
// demand), then per style its steps. Each step runs through Steps (steps.h): timed, followed by a
// deadline check and a progress report.
#include "bwthumb/engine.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <system_error>
#include <thread>
#include <type_traits>

#include "bwthumb/core/load_model.h"
#include "bwthumb/styles/bw/masses.h"
#include "core/bands.h"
#include "steps.h"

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

 private:
  using Clock = std::chrono::steady_clock;
  std::vector<StageTime>* out_;
  Clock::time_point start_;
};

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Below a few thousand triangles the shape analysis takes well under a millisecond (corpus: Duck
// 4,212 triangles, 0.7 ms), less than starting and joining a thread is worth.
constexpr size_t kSideBySideMinTriangles = 4096;

size_t qualityIndex(BuildQuality q) {
  switch (q) {
    case BuildQuality::kLow:
      return 0;
    case BuildQuality::kMedium:
      return 1;
    case BuildQuality::kHigh:
      return 2;
    case BuildQuality::kAuto:
      break;
  }
  assert(false && "Prepared::rayScene needs a resolved quality");
  return 1;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Prepared

struct Prepared::State {
  std::mutex mutex;
  std::condition_variable finished;
  bool done = false;  // guarded by mutex
  bool ok = false;    // guarded by mutex; read without it once `complete` is true
  std::atomic<bool> complete{false};
  ShapeAnalysis shape;  // written by the worker before `done`, then immutable

  std::mutex scene_mutex;          // one build at a time per Prepared
  std::array<RayScene, 3> scenes;  // by qualityIndex; empty until built
  std::jthread worker;             // the shape analysis when it runs beside the caller
};

Prepared::Prepared() : state_(std::make_unique<State>()) {}
Prepared::~Prepared() = default;  // ~State joins the worker before `model` is destroyed

Result<const ShapeAnalysis*> Prepared::shapeAnalysis() const {
  std::unique_lock lock(state_->mutex);
  state_->finished.wait(lock, [this] { return state_->done; });
  if (!state_->ok) return deadlineError("congruence");
  return &state_->shape;
}

bool Prepared::complete() const {
  return state_->complete.load(std::memory_order_acquire);
}

Result<RayScene> Prepared::rayScene(BuildQuality quality, const Deadline& deadline) const {
  std::lock_guard lock(state_->scene_mutex);
  RayScene& slot = state_->scenes[qualityIndex(quality)];
  if (!slot.empty()) return slot;
  RaySceneOptions options;
  options.threads = threads;
  options.quality = quality;
  auto scene = RayScene::build(model, options, deadline);
  if (!scene) return std::move(scene).error();
  slot = *scene;
  return slot;
}

size_t Prepared::memoryBytes() const {
  size_t bytes = model.vertices.size() * sizeof(Vec3f) +
                 model.triangles.size() * (sizeof(model.triangles[0]) + 2 * sizeof(uint32_t));
  for (const auto& c : model.components)
    bytes += sizeof(c) + (c.triangles.size() + c.vertices.size()) * sizeof(uint32_t);
  if (complete())
    bytes += (state_->shape.sharp_edges.size() + state_->shape.bevel_edges.size()) *
             sizeof(SharpEdge);
  std::lock_guard lock(state_->scene_mutex);
  for (const auto& scene : state_->scenes)
    if (!scene.empty())
      bytes += model.vertices.size() * 12 + model.triangles.size() * 64;  // BVH estimate
  return bytes;
}

PrepareOptions AnalysisOptions::prepareOptions() const {
  PrepareOptions p;
  p.load = load;
  p.model = model;
  p.congruence = congruence;
  p.sharp_edges = sharp_edges;
  p.threads = render.threads;
  return p;
}

Result<std::shared_ptr<const Prepared>> Engine::prepare(const ModelInput& input,
                                                        const PrepareOptions& options,
                                                        const Limits& limits,
                                                        const Deadline& deadline) {
  auto prepared = std::make_shared<Prepared>();
  Prepared& p = *prepared;
  Steps steps(deadline, &p.timings);
  p.threads = resolveThreads(options.threads);

  std::optional<MeshSoup> soup;
  if (auto ok = steps.run("load",
                          [&]() -> Status {
                            LoadOptions load = options.load;
                            load.deadline = deadline;
                            auto loaded = loadModel(input, load, limits);
                            if (!loaded) return std::move(loaded).error();
                            // D-quality-3: inward-facing shells around the scene (sky boxes) are
                            // not drawn.
                            if (const auto shells = enclosingShells(*loaded);
                                !shells.empty() && shells.size() < loaded->instances.size()) {
                              removeInstanceTriangles(&*loaded, shells);
                              for (uint32_t i : shells)
                                loaded->report.warnings.push_back(
                                    "mesh instance " + std::to_string(i) +
                                    " is an inward-facing shell around the scene; not drawn");
                            }
                            p.report = loaded->report;
                            soup = std::move(loaded).value();
                            return Ok{};
                          });
      !ok)
    return std::move(ok).error();

  return finishPrepare(std::move(prepared), std::move(*soup), options, deadline);
}

Result<std::shared_ptr<const Prepared>> Engine::prepareSoup(MeshSoup soup,
                                                            const PrepareOptions& options,
                                                            const Deadline& deadline) {
  auto prepared = std::make_shared<Prepared>();
  prepared->threads = resolveThreads(options.threads);
  prepared->report = soup.report;
  return finishPrepare(std::move(prepared), std::move(soup), options, deadline);
}

// Weld and shape analysis of a loaded soup (prepare and prepareSoup).
Result<std::shared_ptr<const Prepared>> Engine::finishPrepare(std::shared_ptr<Prepared> prepared,
                                                              MeshSoup soup_in,
                                                              const PrepareOptions& options,
                                                              const Deadline& deadline) {
  Prepared& p = *prepared;
  Steps steps(deadline, &p.timings);
  std::optional<MeshSoup> soup(std::move(soup_in));
  if (auto ok = steps.run("weld",
                          [&]() -> Status {
                            ModelOptions model_options = options.model;
                            model_options.threads = p.threads;
                            auto model = buildModel(*soup, model_options, deadline);
                            if (!model) return std::move(model).error();
                            soup.reset();  // free the soup early
                            p.model = std::move(model).value();
                            return Ok{};
                          });
      !ok)
    return std::move(ok).error();

  // The shape analysis needs only the model. With more than one thread and a model of some size
  // it runs on a worker beside the caller (whose view work, e.g. the B&W render and patches, needs
  // only the model and the view); the results are the same. The worker reads only p.model, which
  // nothing writes after this point.
  Prepared::State& state = *p.state_;
  auto shapeWork = [&p, &state, options, deadline] {
    const auto t0 = std::chrono::steady_clock::now();
    ShapeAnalysis shape;
    CongruenceOptions congruence = options.congruence;
    congruence.threads = p.threads;
    shape.shapes = findCongruentComponents(p.model, congruence, deadline);
    const auto t1 = std::chrono::steady_clock::now();
    if (shape.shapes.complete && !deadline.expired()) {
      shape.sharp_edges = findSharpEdges(p.model, options.sharp_edges);
      shape.bevel_edges = findBevelEdges(p.model, options.sharp_edges);  // D-sharp-3
    }
    shape.congruence_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    shape.sharp_edges_ms = msSince(t1);
    const bool ok = shape.shapes.complete && !deadline.expired();
    {
      std::lock_guard lock(state.mutex);
      state.shape = std::move(shape);
      state.ok = ok;
      state.done = true;
    }
    state.complete.store(ok, std::memory_order_release);
    state.finished.notify_all();
  };
  if (p.threads > 1 && p.model.triangles.size() >= kSideBySideMinTriangles) {
    try {
      state.worker = std::jthread(shapeWork);
      return std::shared_ptr<const Prepared>(std::move(prepared));
    } catch (const std::system_error&) {  // no thread: run it here below
    }
  }
  shapeWork();
  auto shape = p.shapeAnalysis();
  p.timings.push_back({"congruence", state.shape.congruence_ms});
  p.timings.push_back({"sharp_edges", state.shape.sharp_edges_ms});
  if (!shape) return std::move(shape).error();
  deadline.completed("congruence");
  return std::shared_ptr<const Prepared>(std::move(prepared));
}

// ---------------------------------------------------------------------------------------------
// The B&W style

bw::Request bw::Request::from(const AnalysisOptions& options, std::vector<OutputRequest> outputs) {
  Request r;
  r.view = options.view;
  r.render = options.render;
  r.patches = options.patches;
  r.internal_long_side = options.internal_long_side;
  r.aspect = options.aspect;
  r.outputs = std::move(outputs);
  return r;
}

namespace {

// The analysis resolution and output aspect of a B&W view request.
Status checkViewSize(uint32_t internal_long_side, double aspect, const Limits& limits) {
  if (internal_long_side < 16 || internal_long_side > limits.max_internal_side)
    return makeError(ErrorCode::kTooManyPixels,
                     "the analysis resolution is outside the allowed range");
  if (!(aspect >= 1.0 / 64 && aspect <= 64))
    return makeError(ErrorCode::kInvalidParameter, "the output aspect ratio is outside [1/64, 64]");
  return Ok{};
}

// The analysis image size of a B&W request (long side and aspect of the output box).
std::pair<int, int> viewSize(const bw::Request& request) {
  const uint32_t long_side = request.internal_long_side;
  if (request.aspect >= 1)
    return {static_cast<int>(long_side),
            std::max(1, static_cast<int>(std::lround(long_side / request.aspect)))};
  return {std::max(1, static_cast<int>(std::lround(long_side * request.aspect))),
          static_cast<int>(long_side)};
}

}  // namespace

BuildQuality Engine::sceneQuality(const Prepared& prepared, const StyleRequest& request) {
  if (const auto* bw = std::get_if<bw::Request>(&request)) {
    const auto [width, height] = viewSize(*bw);
    return resolveBuildQuality(bw->render.build_quality, static_cast<size_t>(width) * height,
                               prepared.model.triangles.size());
  }
  return BuildQuality::kMedium;
}

Result<ViewParams> Engine::resolveView(const Prepared& prepared, const ViewParams& view,
                                       BuildQuality quality, const Deadline& deadline,
                                       ViewChoice* choice, const ViewChoiceOptions& options) {
  RayScene scene;
  if (view.auto_azimuth || view.auto_elevation) {
    auto built = prepared.rayScene(quality, deadline);
    if (!built) return std::move(built).error();
    scene = *built;
  }
  return engine::resolveView(prepared.model, prepared.report.format, scene, view, options,
                             deadline, choice);
}

Result<Analysis> Engine::analyseView(std::shared_ptr<const Prepared> prepared,
                                     const bw::Request& request, const Limits& limits,
                                     const Deadline& deadline) {
  if (auto ok = checkViewSize(request.internal_long_side, request.aspect, limits); !ok)
    return std::move(ok).error();

  Analysis a;
  a.prepared = std::move(prepared);
  const Prepared& p = *a.prepared;
  a.timings = p.timings;
  a.threads = p.threads;
  Steps steps(deadline, &a.timings);

  if (auto ok = steps.run(
          "render",
          [&]() -> Status {
            const auto [width, height] = viewSize(request);
            const BuildQuality quality = sceneQuality(p, request);
            a.view = request.view;
            if (!a.view.resolved()) {
              auto resolved = resolveView(p, request.view, quality, deadline);
              if (!resolved) return std::move(resolved).error();
              a.view = *resolved;
            }
            auto camera = makeCamera(a.view, p.model, width, height);
            if (!camera) return std::move(camera).error();
            a.camera = *camera;
            auto scene = p.rayScene(quality, deadline);
            if (!scene) return std::move(scene).error();
            RenderOptions render = request.render;
            if (render.threads == 0) render.threads = p.threads;
            auto buffers = renderBuffers(*scene, a.camera, render, deadline);
            if (!buffers) return std::move(buffers).error();
            a.buffers = std::move(buffers).value();
            a.buffers.build_seconds = scene->buildSeconds();
            return Ok{};
          });
      !ok)
    return std::move(ok).error();
  if (a.buffers.hit_pixels == 0)
    return makeError(ErrorCode::kEmptyScene, "the model is not visible from this view");

  if (auto ok = steps.run("patches",
                          [&]() -> Status {
                            PatchOptions patches = request.patches;
                            if (patches.threads == 0) patches.threads = p.threads;
                            auto graph = buildPatchGraph(p.model, a.buffers, patches, deadline);
                            if (!graph) return std::move(graph).error();
                            a.graph = std::move(graph).value();
                            return Ok{};
                          });
      !ok)
    return std::move(ok).error();

  // The shape analysis ran beside the steps above when prepare started a worker for it.
  const bool waited = !p.complete();
  auto shape = p.shapeAnalysis();
  if (!shape) return std::move(shape).error();
  a.shape = *shape;
  if (waited || std::none_of(p.timings.begin(), p.timings.end(),
                             [](const StageTime& t) { return t.name == "congruence"; })) {
    a.timings.push_back({"congruence", a.shape->congruence_ms});
    a.timings.push_back({"sharp_edges", a.shape->sharp_edges_ms});
  }
  if (deadline.expired()) return deadlineError("congruence");
  if (waited) deadline.completed("congruence");
  return a;
}

Result<Analysis> Engine::analyse(const ModelInput& input, const AnalysisOptions& options,
                                 const Limits& limits, const Deadline& deadline) {
  // Checked before prepare too, so a bad request costs no load.
  if (auto ok = checkViewSize(options.internal_long_side, options.aspect, limits); !ok)
    return std::move(ok).error();
  auto prepared = prepare(input, options.prepareOptions(), limits, deadline);
  if (!prepared) return std::move(prepared).error();
  return analyseView(std::move(prepared).value(), bw::Request::from(options), limits, deadline);
}

namespace {

struct Realised {
  Labels labels;
  std::vector<FeatureLine> lines;
  LayoutImage image;
  std::shared_ptr<const PatchGraph> graph;  // masses formed (D-quality-20); null: Analysis::graph
};

// Feature lines traced for one request, reused by later requests with the same tracing options:
// only FeatureLine::kept depends on Width (keepFeatureLines).
struct TracedLines {
  bool valid = false;
  double depth_tolerance_px = 0;
  int boundary_clearance_px = 0;
  int chain_gap_px = 0;
  bool non_manifold_edges = false;
  double bevel_px = 0;
  std::vector<FeatureLine> lines;
};

// The sharp edges traced for a request: §6.1's, and with FeatureLineOptions::bevel_px the bevels
// (D-sharp-3; traceFeatureLines keeps those narrower than bevel_px at their depth).
std::vector<SharpEdge> tracedEdges(const Analysis& a, const FeatureLineOptions& flo) {
  std::vector<SharpEdge> edges = a.sharpEdges();
  if (flo.bevel_px > 0) edges.insert(edges.end(), a.bevelEdges().begin(), a.bevelEdges().end());
  return edges;
}

Result<Realised> realise(const Analysis& a, const OutputRequest& req, TracedLines* traced,
                         std::vector<StageTime>* timings, const Deadline& deadline) {
  Steps steps(deadline, timings);
  Realised r;
  LayoutOptions lo = req.layout;
  lo.width_px = req.width_px;
  lo.fixed = req.fixed;
  if (req.separate_bases) {
    // World up: the view's upright frame (the up axis or up=auto's frame).
    for (uint32_t c : findBases(a.model(), a.graph, a.camera.world_up)) lo.fixed.emplace(c, kWhite);
  }
  if (req.masses) {  // D-quality-20
    if (auto ok = steps.run("masses",
                            [&]() -> Status {
                              std::vector<uint8_t> fixed(a.model().components.size(), 0);
                              for (const auto& kv : lo.fixed)
                                if (kv.first < fixed.size()) fixed[kv.first] = 1;
                              MassOptions mo;
                              mo.width_px = req.width_px;
                              PatchOptions po;
                              po.threads = a.threads;
                              auto masses = formMasses(
                                  a.graph, a.buffers, fixed, a.shapes().component_class,
                                  static_cast<uint32_t>(a.model().components.size()), mo, po,
                                  deadline);
                              if (!masses) return std::move(masses).error();
                              if (*masses)
                                r.graph = std::make_shared<const PatchGraph>(
                                    std::move((*masses)->graph));
                              return Ok{};
                            });
        !ok)
      return std::move(ok).error();
  }
  const PatchGraph& graph = r.graph ? *r.graph : a.graph;
  if (auto ok = steps.run("optimise",
                          [&]() -> Status {
                            r.labels = optimizeLayout(graph, a.shapes(), lo);
                            return Ok{};
                          });
      !ok)
    return std::move(ok).error();
  auto realised = steps.run("realise", [&]() -> Status {
    FeatureLineOptions flo = req.feature_lines;
    flo.threads = a.threads;
    if (r.graph) {
      // Traced on the regrouped graph; no line is drawn inside a mass (its members are below
      // Width, D-quality-20).
      r.lines = traceFeatureLines(a.model(), a.camera, a.buffers, graph, tracedEdges(a, flo),
                                  req.width_px, flo);
      std::erase_if(r.lines, [&](const FeatureLine& l) { return graph.patches[l.patch].mass; });
      if (flo.alike_congruent) keepFeatureLines(graph, req.width_px, flo, &r.lines, &a.shapes());
    } else if (traced->valid && traced->depth_tolerance_px == flo.depth_tolerance_px &&
               traced->boundary_clearance_px == flo.boundary_clearance_px &&
               traced->chain_gap_px == flo.chain_gap_px &&
               traced->non_manifold_edges == flo.non_manifold_edges &&
               traced->bevel_px == flo.bevel_px) {
      r.lines = traced->lines;
      keepFeatureLines(a.graph, req.width_px, flo, &r.lines, &a.shapes());
    } else {
      r.lines = traceFeatureLines(a.model(), a.camera, a.buffers, a.graph, tracedEdges(a, flo),
                                  req.width_px, flo);
      *traced = {true,          flo.depth_tolerance_px, flo.boundary_clearance_px, flo.chain_gap_px,
                 flo.non_manifold_edges, flo.bevel_px, r.lines};
      if (flo.alike_congruent) keepFeatureLines(a.graph, req.width_px, flo, &r.lines, &a.shapes());
    }
    if (req.alike_halo_tolerance > 0)  // D-quality-10
      sideCongruentHalos(graph, a.shapes(), req.width_px, req.alike_halo_tolerance, &r.labels);
    r.image = realiseLayout(graph, r.labels, r.lines,
                            RealiseOptions{.width_px = req.width_px, .outline_px = req.outline_px});
    return Ok{};
  });
  if (!realised) return std::move(realised).error();
  return r;
}

// D-quality-12: the component shown at each analysis pixel (EncodeOptions::member), -1 on the
// background.
std::vector<int32_t> pixelComponents(const PatchGraph& g) {
  std::vector<int32_t> member(g.labels.size(), -1);
  for (size_t i = 0; i < g.labels.size(); ++i) {
    const int32_t l = g.labels[i];
    if (l != kBackground)
      member[i] = static_cast<int32_t>(g.patches[static_cast<size_t>(l)].component);
  }
  return member;
}

// D-quality-13: per component, 1 when most of its visible analysis pixels lie in black patches.
std::vector<uint8_t> componentColors(const PatchGraph& g, const Labels& labels, size_t components) {
  std::vector<std::array<uint32_t, 2>> count(components, {0, 0});
  for (const int32_t l : g.labels) {
    if (l == kBackground) continue;
    const size_t p = static_cast<size_t>(l);
    const uint32_t c = g.patches[p].component;
    if (c < components && p < labels.color.size()) ++count[c][labels.color[p] == kBlack];
  }
  std::vector<uint8_t> color(components, 0);
  for (size_t c = 0; c < components; ++c) color[c] = count[c][1] >= count[c][0] && count[c][1] > 0;
  return color;
}

Status encodeInto(const Analysis& a, const LayoutImage& image, const OutputRequest& req,
                  Output* out, std::vector<StageTime>* timings) {
  StageClock clock(timings);
  EncodeOptions eo;
  std::vector<int32_t> member;
  std::vector<uint8_t> member_color;
  eo.clean_keep_parts = req.clean_keep_parts;
  const bool keep = req.clean_keep_parts && req.clean_stroke_px >= 2;
  const bool equalise = req.alike_pixels_tolerance > 0;
  if (req.format == Format::kPng && (keep || equalise) && req.background == Background::kWhite &&
      image.width == a.graph.width && image.height == a.graph.height) {
    member = pixelComponents(a.graph);
    eo.member = &member;
    eo.member_class = &a.shapes().component_class;
    if (equalise) {
      member_color = componentColors(a.graph, out->labels, a.shapes().component_class.size());
      eo.member_color = &member_color;
      eo.equalise_classes = true;
      eo.alike_tolerance = req.alike_pixels_tolerance;
    }
  }
  eo.width = req.width;
  eo.height = req.height;
  eo.background = req.background;
  eo.invert = req.invert;
  eo.width_px = req.width_px;
  eo.clean_stroke_px = req.clean_stroke_px;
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
  if (req.width < 1 || req.height < 1 ||
      static_cast<uint32_t>(req.width) > limits.max_output_side ||
      static_cast<uint32_t>(req.height) > limits.max_output_side)
    return makeError(ErrorCode::kTooManyPixels, "output size must be between 1 and " +
                                                    std::to_string(limits.max_output_side) + " px");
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
    return makeError(
        ErrorCode::kInvalidParameter,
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
          requests[j].separate_bases != requests[i].separate_bases ||
          requests[j].alike_halo_tolerance != requests[i].alike_halo_tolerance ||
          requests[j].masses != requests[i].masses || requests[j].fixed != requests[i].fixed)
        continue;
      Output& out = outputs[j];
      out.request = requests[j];
      out.labels = realised->labels;
      out.feature_lines = realised->lines;
      out.graph = realised->graph;
      out.halos_drawn = realised->image.halos_drawn;
      out.lines_drawn = realised->image.lines_drawn;
      if (j == i) out.timings = shared_timings;
      auto ok = encodeInto(analysis, realised->image, requests[j], &out, &out.timings);
      if (!ok) return std::move(ok).error();
      done[j] = true;
    }
    if (deadline.expired()) return deadlineError("encode");
    deadline.completed("encode");
  }
  return outputs;
}

// ---------------------------------------------------------------------------------------------
// The fill style

namespace {

bool isThumbnail(Format f) { return f == Format::kPng || f == Format::kGray || f == Format::kSvg; }

uint64_t stylizedTriangles(const fill::Stylized& s) {
  uint64_t n = s.combined.triangles.size();
  for (const auto& seg : s.segments) n += seg.mesh.triangles.size();
  return n;
}

void appendPrefixed(const std::vector<StageTime>& from, const char* prefix,
                    std::vector<StageTime>* to) {
  for (const auto& t : from) to->push_back({prefix + t.name, t.ms});
}

// fill::stylize over the Prepared model and its congruence classes (D-fill-4), then the outputs:
// the GLB written once, the thumbnails from one preparation and one view analysis of the stylized
// model (prepareSoup: no GLB is parsed back).
Result<fill::Rendered> renderFill(const std::shared_ptr<const Prepared>& prepared,
                                  const fill::Request& r, const Limits& limits,
                                  const Deadline& deadline) {
  if (r.options.resolution > limits.max_fill_voxels)
    return makeError(ErrorCode::kTooManyPixels,
                     "the fill grid of " + std::to_string(r.options.resolution) +
                         " voxels exceeds the limit max_fill_voxels = " +
                         std::to_string(limits.max_fill_voxels));
  if (r.outputs.empty() || r.outputs.size() > limits.max_outputs)
    return makeError(
        ErrorCode::kInvalidParameter,
        "between 1 and " + std::to_string(limits.max_outputs) + " outputs may be requested");
  std::vector<OutputRequest> thumbnails;
  for (const auto& o : r.outputs)
    if (isThumbnail(o.format)) thumbnails.push_back(o);
  if (!thumbnails.empty())  // before the expensive part, so a bad box costs nothing
    if (auto ok = checkViewSize(r.view.internal_long_side, r.view.aspect, limits); !ok)
      return std::move(ok).error();
  for (const auto& o : thumbnails)
    if (auto ok = checkRequest(o, limits); !ok) return std::move(ok).error();

  fill::Rendered out;
  if (r.stylized) {
    out.stylized = r.stylized;  // made by an earlier request (D-fill-17)
  } else {
    auto shape = prepared->shapeAnalysis();
    if (!shape) return std::move(shape).error();
    fill::FillOptions options = r.options;
    options.threads = prepared->threads;  // the job's threads (one setting for every stage)
    auto stylized = fill::stylize(prepared->model, (*shape)->shapes, options, deadline);
    if (!stylized) return std::move(stylized).error();
    for (const auto& t : stylized->timings) {  // stage names as tokens (Server-Timing metric names)
      std::string name = "fill_" + t.stage;
      std::replace(name.begin(), name.end(), ' ', '_');
      out.timings.push_back({std::move(name), t.ms});
    }
    out.stylized = std::make_shared<const fill::Stylized>(std::move(stylized).value());
  }
  const uint64_t triangles = stylizedTriangles(*out.stylized);
  if (triangles > limits.max_fill_triangles)
    return makeError(ErrorCode::kTooManyTriangles,
                     "the stylized model has " + std::to_string(triangles) +
                         " triangles, more than the limit max_fill_triangles = " +
                         std::to_string(limits.max_fill_triangles));
  if (deadline.expired()) return deadlineError("fill");
  deadline.completed("fill");

  Steps steps(deadline, &out.timings);
  std::vector<uint8_t> glb;
  if (std::any_of(r.outputs.begin(), r.outputs.end(),
                  [](const OutputRequest& o) { return o.format == Format::kGlb; }))
    if (auto ok = steps.run("fill_glb",
                            [&]() -> Status {
                              auto bytes = fill::writeGlb(*out.stylized, r.glb);
                              if (!bytes) return std::move(bytes).error();
                              if (bytes->size() > limits.max_fill_bytes)
                                return makeError(ErrorCode::kDecodedTooLarge,
                                                 "the stylized model's GLB has " +
                                                     std::to_string(bytes->size()) +
                                                     " bytes, more than the limit max_fill_bytes = " +
                                                     std::to_string(limits.max_fill_bytes));
                              glb = std::move(bytes).value();
                              return Ok{};
                            });
        !ok)
      return std::move(ok).error();

  std::vector<Output> drawn;
  if (!thumbnails.empty()) {
    if (r.stylized && r.thumbnail_model) {
      out.thumbnail_model = r.thumbnail_model;
    } else {
      PrepareOptions po;
      po.threads = prepared->threads;
      auto model = Engine::prepareSoup(fill::toSoup(*out.stylized), po, deadline);
      if (!model) return std::move(model).error();
      out.thumbnail_model = std::move(model).value();
    }
    bw::Request view = r.view;
    view.outputs = thumbnails;
    auto analysis = Engine::analyseView(out.thumbnail_model, view, limits, deadline);
    if (!analysis) return std::move(analysis).error();
    appendPrefixed(analysis->timings, "thumb_", &out.timings);
    auto outputs = Engine::renderAll(*analysis, thumbnails, limits, deadline);
    if (!outputs) return std::move(outputs).error();
    drawn = std::move(outputs).value();
    for (const auto& o : drawn) appendPrefixed(o.timings, "thumb_", &out.timings);
  }
  size_t next_thumbnail = 0;
  for (const auto& o : r.outputs) {
    fill::Output result;
    result.request = o;
    result.media_type = std::string(mediaType(o.format));
    switch (o.format) {
      case Format::kGlb:
        result.bytes = glb;
        break;
      case Format::kJson:
        break;
      case Format::kPng:
      case Format::kGray:
      case Format::kSvg:
        result.bytes = std::move(drawn[next_thumbnail++].bytes);
        break;
    }
    out.outputs.push_back(std::move(result));
  }
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Dispatch over the styles

// GCC 12 reports -Wmaybe-uninitialized on the exo::Rendered alternative's members while it
// destroys the temporary StyleResult built from a bw::Rendered (a false positive of its variant
// analysis at -O2; clang and the sanitizer builds see nothing). Scoped to this function.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
Result<StyleResult> Engine::render(std::shared_ptr<const Prepared> prepared,
                                   const StyleRequest& request, const Limits& limits,
                                   const Deadline& deadline) {
  struct Visitor {
    std::shared_ptr<const Prepared>& prepared;
    const Limits& limits;
    const Deadline& deadline;

    Result<StyleResult> operator()(const bw::Request& r) const {
      auto analysis = Engine::analyseView(std::move(prepared), r, limits, deadline);
      if (!analysis) return std::move(analysis).error();
      auto outputs = Engine::renderAll(*analysis, r.outputs, limits, deadline);
      if (!outputs) return std::move(outputs).error();
      return StyleResult{bw::Rendered{std::move(analysis).value(), std::move(outputs).value()}};
    }
    // The exoskeleton (styles/exo/): the shared ray scene at MEDIUM quality (shape-diameter,
    // visibility and silhouette rays: many per triangle), the shape analysis, one network.
    Result<StyleResult> operator()(const exo::Request& request) const {
      auto shape = prepared->shapeAnalysis();
      if (!shape) return std::move(shape).error();
      const BuildQuality quality = Engine::sceneQuality(*prepared, request);
      auto scene = prepared->rayScene(quality, deadline);
      if (!scene) return std::move(scene).error();
      exo::Request r = request;
      for (auto& out : r.outputs)
        if (!out.view.resolved()) {
          auto resolved = Engine::resolveView(*prepared, out.view, quality, deadline);
          if (!resolved) return std::move(resolved).error();
          out.view = *resolved;
        }
      auto rendered = exo::renderRequest(prepared->model, (*shape)->shapes, (*shape)->sharp_edges,
                                         *scene, r, deadline);
      if (!rendered) return std::move(rendered).error();
      return StyleResult{std::move(rendered).value()};
    }
    Result<StyleResult> operator()(const fill::Request& r) const {
      auto rendered = renderFill(prepared, r, limits, deadline);
      if (!rendered) return std::move(rendered).error();
      return StyleResult{std::move(rendered).value()};
    }
  };
  return std::visit(Visitor{prepared, limits, deadline}, request);
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

}  // namespace bwthumb::engine
