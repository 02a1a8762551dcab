// SPDX-License-Identifier: GPL-3.0-or-later
#include "bwthumb/api/job_runner.h"

#include "bwthumb/api/exo_json.h"
#include "bwthumb/api/fill_json.h"

#include <sstream>
#include <type_traits>

#include "bwthumb/api/json_view.h"
#include "bwthumb/api/param_table.h"

namespace bwthumb::api {

namespace {

// One overload per style: std::visit over a StyleResult fails to compile until a new style has one.
template <class... F>
struct PerStyle : F... {
  using F::operator()...;
};
template <class... F>
PerStyle(F...) -> PerStyle<F...>;

}  // namespace

std::shared_ptr<const engine::Prepared> PreparedCache::get(const std::string& key) {
  std::lock_guard lock(mutex_);
  auto it = index_.find(key);
  if (it == index_.end()) {
    ++misses_;
    return nullptr;
  }
  ++hits_;
  lru_.splice(lru_.begin(), lru_, it->second);
  return it->second->prepared;
}

void PreparedCache::put(const std::string& key, std::shared_ptr<const engine::Prepared> prepared) {
  if (!prepared || !prepared->complete() || max_bytes_ == 0) return;
  const size_t bytes = prepared->memoryBytes() + key.size() + sizeof(Entry);
  insert(Entry{key, std::move(prepared), {}, bytes});
}

PreparedCache::Stylized PreparedCache::getStylized(const std::string& key) {
  std::lock_guard lock(mutex_);
  auto it = index_.find(key);
  if (it == index_.end() || !it->second->stylized.stylized) {
    ++misses_;
    return {};
  }
  ++hits_;
  lru_.splice(lru_.begin(), lru_, it->second);
  return it->second->stylized;
}

void PreparedCache::putStylized(const std::string& key, Stylized entry) {
  if (!entry.stylized || max_bytes_ == 0) return;
  size_t bytes = key.size() + sizeof(Entry) + sizeof(engine::fill::Stylized);
  auto meshBytes = [](const engine::fill::Mesh& m) {
    return m.vertices.size() * sizeof(m.vertices[0]) + m.triangles.size() * sizeof(m.triangles[0]);
  };
  bytes += meshBytes(entry.stylized->combined);
  for (const auto& seg : entry.stylized->segments)
    bytes += sizeof(seg) + meshBytes(seg.mesh) + seg.piece_of_triangle.size() * sizeof(uint32_t) +
             seg.components.size() * sizeof(uint32_t) + seg.evidence.primitives.size() * sizeof(engine::fill::DetectedPrimitive);
  if (entry.thumbnail_model) {
    if (!entry.thumbnail_model->complete()) entry.thumbnail_model = nullptr;  // analysis still running
    else bytes += entry.thumbnail_model->memoryBytes();
  }
  insert(Entry{key, nullptr, std::move(entry), bytes});
}

void PreparedCache::insert(Entry entry) {
  if (entry.bytes > max_bytes_) return;
  std::lock_guard lock(mutex_);
  if (auto it = index_.find(entry.key); it != index_.end()) {
    bytes_ -= it->second->bytes;
    lru_.erase(it->second);
    index_.erase(it);
  }
  while (bytes_ + entry.bytes > max_bytes_ && !lru_.empty()) {
    bytes_ -= lru_.back().bytes;
    index_.erase(lru_.back().key);
    lru_.pop_back();
  }
  bytes_ += entry.bytes;
  lru_.push_front(std::move(entry));
  index_[lru_.front().key] = lru_.begin();
}

PreparedCache::Stats PreparedCache::stats() const {
  std::lock_guard lock(mutex_);
  return Stats{hits_, misses_, lru_.size(), bytes_};
}

std::string preparedKey(std::string_view model_hash, const RenderParams& params) {
  return "prepared;" + std::string(model_hash) + ";scene=" +
         std::to_string(params.scene ? *params.scene : -1);
}

std::string fillKey(const std::string& prepared_key, const RenderParams& params) {
  std::ostringstream os;
  os.precision(17);
  os << prepared_key << ";fill";
  for (const auto& spec : paramTable()) {
    if (spec.styles != styleBit(Style::kFill)) continue;
    os << ';' << spec.name << '=';
    spec.canonical(params, os);
  }
  return os.str();
}

engine::Result<JobResult> runJob(const engine::ModelInput& input, const RenderParams& params,
                                 const JobOptions& options, const engine::Limits& limits,
                                 const engine::Deadline& deadline) {
  JobResult job;
  engine::AnalysisOptions analysis = analysisOptions(params);
  analysis.load.format_hint = options.format_hint;
  const bool cacheable = options.cache && !options.model_hash.empty();
  std::string key = cacheable ? preparedKey(options.model_hash, params) : std::string();
  if (cacheable && options.format_hint != engine::ModelFormat::kUnknown)
    key += std::string(";hint=") + engine::modelFormatName(options.format_hint);
  if (cacheable) job.prepared = options.cache->get(key);
  if (job.prepared) {
    job.prepared_from_cache = true;
  } else {
    engine::PrepareOptions prepare = analysis.prepareOptions();
    prepare.threads = options.threads;
    auto prepared = engine::Engine::prepare(input, prepare, limits, deadline);
    if (!prepared) return std::move(prepared).error();
    job.prepared = std::move(prepared).value();
  }

  // view=auto / up=auto / up=format, resolved once for every output through the ray scene the
  // style renders with (no second BVH).
  {
    engine::bw::Request probe;
    probe.internal_long_side = analysis.internal_long_side;
    probe.aspect = analysis.aspect;
    probe.render = analysis.render;
    const engine::BuildQuality quality =
        params.style == Style::kBw
            ? engine::Engine::sceneQuality(*job.prepared, probe)
            : engine::Engine::sceneQuality(*job.prepared, engine::exo::Request{});
    auto resolved = engine::Engine::resolveView(*job.prepared, analysis.view, quality, deadline, &job.view);
    if (!resolved) return std::move(resolved).error();
    analysis.view = *resolved;
  }

  // The request of the params' style (one alternative per engine::StyleRequest).
  engine::StyleRequest request = [&]() -> engine::StyleRequest {
    switch (params.style) {
      case Style::kBw: {
        auto outputs = options.render_outputs ? outputRequests(params, analysis.internal_long_side)
                                              : std::vector<engine::OutputRequest>{};
        engine::bw::Request r = engine::bw::Request::from(analysis, std::move(outputs));
        r.render.threads = 0;  // the Prepared's: one setting for the job
        r.patches.threads = 0;
        r.render.normals = options.debug_normals;
        return r;
      }
      case Style::kExoskeleton: {
        // Same output boxes and formats as the B&W style; min_feature (when given) is the drawing's
        // minimum curve length in output pixels (D-exo-9).
        engine::exo::Request r;
        r.network.order = params.exo.order;
        r.network.svsa.max_patches = static_cast<int>(params.exo.part_patches);
        r.network.patch_budget = params.exo.patch_budget;
        r.network.max_curves = params.exo.network_curves;
        if (options.render_outputs)
          for (const auto& o : outputRequests(params, analysis.internal_long_side)) {
            engine::exo::OutputRequest e;
            e.format = o.format;
            e.width = o.width;
            e.height = o.height;
            e.view = analysis.view;
            if (params.min_feature_given) e.draw.min_feature = params.min_feature;
            e.draw.hidden = params.exo.hidden;
            e.draw.max_curves = params.exo.max_curves;
            r.outputs.push_back(e);
          }
        return r;
      }
      case Style::kFill: {
        // The stylized model is view-independent; its thumbnails take the B&W request's view,
        // boxes and Width policy.
        engine::fill::Request r;
        r.options = params.fill;
        if (cacheable) {  // D-fill-17: the stylized model of an earlier request of this model
          auto hit = options.cache->getStylized(fillKey(key, params));
          r.stylized = std::move(hit.stylized);
          r.thumbnail_model = std::move(hit.thumbnail_model);
        }
        r.view = engine::bw::Request::from(analysis);
        r.view.render.threads = 0;
        r.view.patches.threads = 0;
        if (options.render_outputs) r.outputs = outputRequests(params, analysis.internal_long_side);
        return r;
      }
    }
    return engine::bw::Request{};
  }();

  if (const auto* bw = std::get_if<engine::bw::Request>(&request); bw && bw->outputs.empty()) {
    auto analysed = engine::Engine::analyseView(job.prepared, *bw, limits, deadline);
    if (!analysed) return std::move(analysed).error();
    job.timings = analysed->timings;
    job.result = engine::bw::Rendered{std::move(analysed).value(), {}};
  } else {
    auto rendered = engine::Engine::render(job.prepared, request, limits, deadline);
    if (!rendered) return std::move(rendered).error();
    job.result = std::move(rendered).value();
    std::visit(PerStyle{
                   [&](const engine::bw::Rendered& r) {
                     job.timings = r.analysis.timings;
                     for (const auto& o : r.outputs)
                       job.timings.insert(job.timings.end(), o.timings.begin(), o.timings.end());
                   },
                   [&](const engine::exo::Rendered& r) {
                     job.timings = job.prepared->timings;
                     for (const auto& t : r.network->timings)
                       job.timings.push_back({"exo_" + t.name, t.ms});
                     for (const auto& o : r.outputs)
                       for (const auto& t : o.drawing.timings)
                         job.timings.push_back({"exo_draw_" + t.name, t.ms});
                   },
                   [&](const engine::fill::Rendered& r) {
                     job.timings = job.prepared->timings;
                     job.timings.insert(job.timings.end(), r.timings.begin(), r.timings.end());
                     const auto* asked = std::get_if<engine::fill::Request>(&request);
                     const bool had = asked && asked->stylized &&
                                      (asked->thumbnail_model || !r.thumbnail_model);
                     if (cacheable && !had)
                       options.cache->putStylized(fillKey(key, params), {r.stylized, r.thumbnail_model});
                   },
               },
               job.result);
  }
  if (job.view.auto_view || job.view.auto_up) job.timings.push_back({"view_choice", job.view.ms});
  if (job.prepared_from_cache) {
    // The prepared model's own stages did not run for this job.
    std::erase_if(job.timings, [](const engine::StageTime& t) {
      return t.name == "load" || t.name == "weld" || t.name == "congruence" || t.name == "sharp_edges";
    });
  }
  if (cacheable && !job.prepared_from_cache) options.cache->put(key, job.prepared);
  return job;
}

const std::vector<std::string>& jobWarnings(const JobResult& job) { return job.prepared->report.warnings; }

size_t outputCount(const JobResult& job) {
  return std::visit([](const auto& r) { return r.outputs.size(); }, job.result);
}

engine::Format outputFormat(const JobResult& job, size_t i) {
  return std::visit([i](const auto& r) { return r.outputs[i].request.format; }, job.result);
}

const engine::OutputRequest* outputRequest(const JobResult& job, size_t i) {
  return std::visit(PerStyle{
                        [i](const engine::bw::Rendered& r) -> const engine::OutputRequest* {
                          return &r.outputs[i].request;
                        },
                        [](const engine::exo::Rendered&) -> const engine::OutputRequest* {
                          return nullptr;
                        },
                        [i](const engine::fill::Rendered& r) -> const engine::OutputRequest* {
                          return &r.outputs[i].request;
                        },
                    },
                    job.result);
}

std::string outputBody(const JobResult& job, size_t i, int json_indent) {
  auto dump = [json_indent](const nlohmann::json& j) {
    return j.dump(json_indent, ' ', false, nlohmann::json::error_handler_t::replace);
  };
  auto bytes = [](const std::vector<uint8_t>& b) { return std::string(b.begin(), b.end()); };
  return std::visit(
      PerStyle{
          [&](const engine::bw::Rendered& r) -> std::string {
            const auto& out = r.outputs[i];
            if (out.request.format == engine::Format::kJson) {
              nlohmann::json j = layoutJson(r.analysis, out);
              j["view"] = viewChoiceJson(job.view);
              return dump(j);
            }
            return bytes(out.bytes);
          },
          [&](const engine::exo::Rendered& r) -> std::string {
            const auto& out = r.outputs[i];
            if (out.request.format == engine::Format::kJson) {
              nlohmann::json j = exoJson(job.prepared->model, *r.network, &out.drawing);
              j["view"] = viewChoiceJson(job.view);
              return dump(j);
            }
            return bytes(out.bytes);
          },
          [&](const engine::fill::Rendered& r) -> std::string {
            const auto& out = r.outputs[i];
            if (out.request.format == engine::Format::kJson)
              return dump(fillJson(job.prepared->model, *r.stylized));
            return bytes(out.bytes);
          },
      },
      job.result);
}

}  // namespace bwthumb::api
