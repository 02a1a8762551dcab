// SPDX-License-Identifier: GPL-3.0-or-later
#include "job.h"

#include <cstdio>

#include "args.h"
#include "bwthumb/api/job_runner.h"
#include "bwthumb/api/json_view.h"
#include "bwthumb/styles/bw/debug_images.h"
#include "durable_file.h"

namespace bwthumb::cli {

namespace fs = std::filesystem;

namespace {

engine::Status writeOutput(const fs::path& path, std::string_view bytes) {
  std::string error;
  if (!writeFileDurably(path, bytes, &error)) return engine::makeError(engine::ErrorCode::kInternal, error);
  return engine::Ok{};
}

}  // namespace

engine::Status runJob(const Job& job, const api::ModelFiles& files, const api::RenderParams& params,
                      unsigned render_threads, const std::string& debug_dir, JobStats* stats,
                      std::vector<std::string>* output_sha256) {
  api::JobOptions options;
  options.threads = render_threads;
  options.debug_normals = !debug_dir.empty();  // the normal and shaded debug images
  options.render_outputs = !job.requests.empty();
  options.format_hint = files.format_hint;
  api::RenderParams job_params = params;
  auto ran = api::runJob(files.input(), job_params, options, engine::Limits{}, engine::Deadline::never());
  if (!ran) return std::move(ran).error();
  for (const auto& w : api::jobWarnings(*ran))
    std::fprintf(stderr, "bwthumb: warning: %s: %s\n", job.model.string().c_str(), w.c_str());
  if (ran->view.auto_view || ran->view.auto_up)
    std::fprintf(stderr, "bwthumb: view: %s: %s\n", job.model.string().c_str(),
                 api::viewHeader(ran->view).c_str());
  const auto* bw = std::get_if<engine::bw::Rendered>(&ran->result);
  if (!debug_dir.empty() && bw) {
    const fs::path dir(debug_dir);
    const std::string stem = job.model.stem().string();
    const auto& b = bw->analysis.buffers;
    const std::pair<const char*, std::vector<uint8_t>> images[] = {
        {"-triangles.png", engine::triangleIdPng(b)}, {"-components.png", engine::componentIdPng(b)},
        {"-depth.png", engine::depthPng(b)},          {"-normals.png", engine::normalPng(b)},
        {"-shaded.png", engine::shadedPng(b, bw->analysis.camera)}, {"-patches.png", engine::patchPng(bw->analysis.graph)},
    };
    for (const auto& [suffix, png] : images)
      if (auto ok = writeOutput(dir / (stem + suffix), std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
          !ok)
        return ok;
  }
  if (job.requests.empty()) return engine::Ok{};
  if (api::outputCount(*ran) != job.outputs.size())
    return engine::makeError(engine::ErrorCode::kInternal, "internal error", "runJob: output count mismatch");
  if (stats) {
    stats->timings = ran->timings;
    stats->triangles = ran->prepared->model.triangles.size();
    if (bw) {
      stats->patches = bw->analysis.graph.patches.size();
      stats->internal_width = bw->analysis.buffers.width;
      stats->internal_height = bw->analysis.buffers.height;
    }
  }
  if (output_sha256) output_sha256->clear();
  for (size_t i = 0; i < job.outputs.size(); ++i) {
    std::string bytes = api::outputBody(*ran, i, 1);
    if (api::outputFormat(*ran, i) == engine::Format::kJson) bytes += "\n";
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
