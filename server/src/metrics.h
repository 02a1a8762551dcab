// SPDX-License-Identifier: GPL-3.0-or-later
// Prometheus metrics (text exposition format 0.0.4). Thread-safe.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace bwthumb::server {

class Histogram {
 public:
  explicit Histogram(std::vector<double> bounds);
  void observe(double v);
  // Appends the _bucket/_sum/_count series for `name` with `labels` (e.g. route="x").
  void render(std::string* out, const std::string& name, const std::string& labels) const;

 private:
  std::vector<double> bounds_;
  std::vector<uint64_t> counts_;  // per bucket (non-cumulative), last = +Inf
  double sum_ = 0;
  uint64_t count_ = 0;
};

class Metrics {
 public:
  void request(const std::string& route, int status, double seconds);
  void stage(const std::string& stage, double seconds);
  void rejection(const std::string& reason);
  void cacheHit() { cache_hits_++; }
  void cacheMiss() { cache_misses_++; }

  // Gauges are sampled by the caller when rendering.
  std::string render(size_t queue_depth, size_t inflight, size_t workers, size_t cache_bytes,
                     size_t cache_entries, bool ready) const;

 private:
  mutable std::mutex mu_;
  std::map<std::pair<std::string, int>, uint64_t> requests_;
  std::map<std::string, Histogram> latency_;
  std::map<std::string, Histogram> stages_;
  std::map<std::string, uint64_t> rejections_;
  std::atomic<uint64_t> cache_hits_{0}, cache_misses_{0};
};

}  // namespace bwthumb::server
