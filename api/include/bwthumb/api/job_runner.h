// SPDX-License-Identifier: GPL-3.0-or-later
// One job, as the server (synchronous route, asynchronous jobs, model URLs) and the CLI (render,
// batch) run it: prepare the model, or take the Prepared from a cache, then render the request's
// style. One `threads` setting drives every stage.
#pragma once

#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "bwthumb/api/params.h"
#include "bwthumb/engine.h"

namespace bwthumb::api {

// Recent Prepared models by key, least recently used first out, bounded by
// Prepared::memoryBytes. Thread-safe. A second request for another size, view or style of one
// upload then skips load, weld, congruence and sharp edges (and the BVH build of a quality it has).
class PreparedCache {
 public:
  explicit PreparedCache(size_t max_bytes) : max_bytes_(max_bytes) {}
  std::shared_ptr<const engine::Prepared> get(const std::string& key);
  // Keeps `prepared` when it is complete (its shape analysis finished) and fits the budget.
  void put(const std::string& key, std::shared_ptr<const engine::Prepared> prepared);
  // The fill style's stylized model (and its thumbnail preparation, may be null) under the key of
  // fillKey (D-fill-17), in the same budget and LRU order as the Prepared models.
  struct Stylized {
    std::shared_ptr<const engine::fill::Stylized> stylized;
    std::shared_ptr<const engine::Prepared> thumbnail_model;
  };
  Stylized getStylized(const std::string& key);
  void putStylized(const std::string& key, Stylized entry);
  struct Stats {
    uint64_t hits = 0, misses = 0, entries = 0, bytes = 0;
  };
  Stats stats() const;

 private:
  struct Entry {
    std::string key;
    std::shared_ptr<const engine::Prepared> prepared;
    Stylized stylized;
    size_t bytes = 0;
  };
  void insert(Entry entry);
  mutable std::mutex mutex_;
  size_t max_bytes_;
  size_t bytes_ = 0;
  uint64_t hits_ = 0, misses_ = 0;
  std::list<Entry> lru_;  // front: most recent
  std::unordered_map<std::string, std::list<Entry>::iterator> index_;
};

// The cache key of a model: its content address and the canonical text of every parameter that
// prepare reads (the scene index), under the engine version.
std::string preparedKey(std::string_view model_hash, const RenderParams& params);
// The cache key of a stylized model: the Prepared model's key and the canonical text of every
// fill-only parameter (the stylization reads nothing else; view, sizes and formats are not in it).
std::string fillKey(const std::string& prepared_key, const RenderParams& params);

struct JobOptions {
  unsigned threads = 1;            // every stage of the job; 0: all cores
  bool debug_normals = false;      // fill the render's normals (CLI debug images)
  bool render_outputs = true;      // false: prepare and analyse only (CLI --debug-buffers alone)
  PreparedCache* cache = nullptr;  // with model_hash: reuse and keep Prepared models
  std::string model_hash;
  // What the upload's media type or file name says (LoadOptions::format_hint); part of the
  // Prepared cache key when known.
  engine::ModelFormat format_hint = engine::ModelFormat::kUnknown;
};

struct JobResult {
  std::shared_ptr<const engine::Prepared> prepared;
  bool prepared_from_cache = false;
  engine::StyleResult result;
  std::vector<engine::StageTime> timings;  // every stage run for this job, in order
  engine::ViewChoice view;  // the view used (angles, up axis; view=auto's scores)
};

// Runs `params` over `input`. Fails with the engine's errors.
engine::Result<JobResult> runJob(const engine::ModelInput& input, const RenderParams& params,
                                 const JobOptions& options, const engine::Limits& limits,
                                 const engine::Deadline& deadline);

// The loader's warnings of a job.
const std::vector<std::string>& jobWarnings(const JobResult& job);
// Outputs of the job, in request order.
size_t outputCount(const JobResult& job);
engine::Format outputFormat(const JobResult& job, size_t i);
// The box and format of output i (bw and fill; null for the exoskeleton, whose outputs have their own
// request type).
const engine::OutputRequest* outputRequest(const JobResult& job, size_t i);
// The body of output i: the encoded bytes, or for json the JSON document (`json_indent` as
// nlohmann::json::dump: -1 compact).
std::string outputBody(const JobResult& job, size_t i, int json_indent);

}  // namespace bwthumb::api
