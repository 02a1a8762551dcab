// SPDX-License-Identifier: GPL-3.0-or-later
// One model in, its thumbnails out: shared by `render` and `batch`.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "bwthumb/api/model_files.h"
#include "bwthumb/api/params.h"
#include "bwthumb/engine.h"

namespace bwthumb::cli {

// What --timings reports about one job.
struct JobStats {
  std::vector<engine::StageTime> timings;
  size_t triangles = 0, patches = 0;
  int internal_width = 0, internal_height = 0;
};

struct Job {
  std::filesystem::path model;
  std::vector<engine::OutputRequest> requests;
  std::vector<std::filesystem::path> outputs;  // one per request
};

// Analyses `files` (read from job.model) and writes every output of the job durably
// (writeFileDurably), and the debug images into `debug_dir` when it is not empty. Warnings go to
// stderr as "bwthumb: warning: MODEL: text". `render_threads` 0 = all cores. On success
// `*output_sha256` (if given) holds the SHA-256 of each output written, in request order.
// Returns the model's error otherwise (kInternal when a file cannot be written).
engine::Status runJob(const Job& job, const api::ModelFiles& files, const api::RenderParams& params,
                      unsigned render_threads, const std::string& debug_dir, JobStats* stats,
                      std::vector<std::string>* output_sha256 = nullptr);

// `base` itself when there is one request; otherwise BASE-<box><ext of the request's format>
// (a format extension on `base` is replaced).
std::filesystem::path numberedOutput(const std::filesystem::path& base, const engine::OutputRequest& r, bool several);

}  // namespace bwthumb::cli
