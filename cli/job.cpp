// SPDX-License-Identifier: GPL-3.0-or-later
#include "job.h"

#include <cstdio>

#include "args.h"
#include "bwthumb/api/json_view.h"
#include "bwthumb/styles/bw/debug_images.h"
#include "durable_file.h"

namespace bwthumb::cli {

namespace fs = std::filesystem;

namespace {

std::string outputBytes(const engine::Analysis& analysis, const engine::Output& out) {
  if (out.request.format == engine::Format::kJson) return api::layoutJson(analysis, out).dump(1) + "\n";
  return std::string(out.bytes.begin(), out.bytes.end());
}

engine::Status writeOutput(const fs::path& path, std::string_view bytes) {
  std::string error;
  if (!writeFileDurably(path, bytes, &error)) return engine::makeError(engine::ErrorCode::kInternal, error);
  return engine::Ok{};
}

}  // namespace

engine::Status runJob(const Job& job, const api::ModelFiles& files, const api::RenderParams& params,
                      unsigned render_threads, const std::string& debug_dir, JobStats* stats,
                      std::vector<std::string>* output_sha256) {
  engine::Limits limits;
  engine::AnalysisOptions options = api::analysisOptions(params);
  options.render.threads = render_threads;
  options.patches.threads = render_threads;
  options.render.normals = !debug_dir.empty();  // the normal and shaded debug images
  auto analysis = engine::Engine::analyse(files.input(), options, limits, engine::Deadline::never());
  if (!analysis) return std::move(analysis).error();
  for (const auto& w : analysis->report.warnings)
    std::fprintf(stderr, "bwthumb: warning: %s: %s\n", job.model.string().c_str(), w.c_str());
  if (!debug_dir.empty()) {
    const fs::path dir(debug_dir);
    const std::string stem = job.model.stem().string();
    const auto& b = analysis->buffers;
    const std::pair<const char*, std::vector<uint8_t>> images[] = {
        {"-triangles.png", engine::triangleIdPng(b)}, {"-components.png", engine::componentIdPng(b)},
        {"-depth.png", engine::depthPng(b)},          {"-normals.png", engine::normalPng(b)},
        {"-shaded.png", engine::shadedPng(b, analysis->camera)}, {"-patches.png", engine::patchPng(analysis->graph)},
    };
    for (const auto& [suffix, png] : images)
      if (auto ok = writeOutput(dir / (stem + suffix), std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
          !ok)
        return ok;
  }
  if (job.requests.empty()) return engine::Ok{};
  auto outputs = engine::Engine::renderAll(*analysis, job.requests, limits, engine::Deadline::never());
  if (!outputs) return std::move(outputs).error();
  if (stats) {
    stats->timings = analysis->timings;
    for (const auto& o : *outputs) stats->timings.insert(stats->timings.end(), o.timings.begin(), o.timings.end());
    stats->triangles = analysis->model.triangles.size();
    stats->patches = analysis->graph.patches.size();
    stats->internal_width = analysis->buffers.width;
    stats->internal_height = analysis->buffers.height;
  }
  if (output_sha256) output_sha256->clear();
  for (size_t i = 0; i < outputs->size(); ++i) {
    const std::string bytes = outputBytes(*analysis, (*outputs)[i]);
    if (auto ok = writeOutput(job.outputs[i], bytes); !ok) return ok;
    if (output_sha256) output_sha256->push_back(sha256Hex(bytes));
  }
  return engine::Ok{};
}

fs::path numberedOutput(const fs::path& base, const engine::OutputRequest& r, bool several) {
  if (!several) return base;
  std::string stem = base.string();
  if (auto f = formatFromPath(stem)) {
    std::string ext = api::formatExtension(*f);
    stem = stem.substr(0, stem.size() - ext.size());
  }
  std::string box = r.width == r.height ? std::to_string(r.width)
                                        : std::to_string(r.width) + "x" + std::to_string(r.height);
  return fs::path(stem + "-" + box + api::formatExtension(r.format));
}

}  // namespace bwthumb::cli
