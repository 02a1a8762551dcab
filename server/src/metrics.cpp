// SPDX-License-Identifier: GPL-3.0-or-later
#include "metrics.h"

#include <cstdio>

namespace bwthumb::server {

namespace {
const std::vector<double> kLatencyBounds{0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30};
const std::vector<double> kStageBounds{0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 5};

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}
}  // namespace

Histogram::Histogram(std::vector<double> bounds) : bounds_(std::move(bounds)), counts_(bounds_.size() + 1, 0) {}

void Histogram::observe(double v) {
  size_t i = 0;
  while (i < bounds_.size() && v > bounds_[i]) ++i;
  counts_[i]++;
  sum_ += v;
  count_++;
}

void Histogram::render(std::string* out, const std::string& name, const std::string& labels) const {
  uint64_t cum = 0;
  const std::string sep = labels.empty() ? "" : ",";
  for (size_t i = 0; i <= bounds_.size(); ++i) {
    cum += counts_[i];
    *out += name + "_bucket{" + labels + sep + "le=\"" + (i < bounds_.size() ? fmt(bounds_[i]) : "+Inf") +
            "\"} " + std::to_string(cum) + "\n";
  }
  const std::string l = labels.empty() ? "" : "{" + labels + "}";
  *out += name + "_sum" + l + " " + fmt(sum_) + "\n";
  *out += name + "_count" + l + " " + std::to_string(count_) + "\n";
}

void Metrics::request(const std::string& route, int status, double seconds) {
  std::lock_guard<std::mutex> lock(mu_);
  requests_[{route, status}]++;
  latency_.try_emplace(route, kLatencyBounds).first->second.observe(seconds);
}

void Metrics::stage(const std::string& stage, double seconds) {
  std::lock_guard<std::mutex> lock(mu_);
  stages_.try_emplace(stage, kStageBounds).first->second.observe(seconds);
}

void Metrics::rejection(const std::string& reason) {
  std::lock_guard<std::mutex> lock(mu_);
  rejections_[reason]++;
}

std::string Metrics::render(size_t queue_depth, size_t inflight, size_t workers, size_t cache_bytes,
                            size_t cache_entries, bool ready) const {
  std::lock_guard<std::mutex> lock(mu_);
  std::string out;
  out += "# HELP bwthumb_requests_total HTTP requests by route and status.\n# TYPE bwthumb_requests_total counter\n";
  for (const auto& [k, v] : requests_)
    out += "bwthumb_requests_total{route=\"" + k.first + "\",status=\"" + std::to_string(k.second) + "\"} " +
           std::to_string(v) + "\n";
  out += "# HELP bwthumb_request_duration_seconds Request latency by route.\n"
         "# TYPE bwthumb_request_duration_seconds histogram\n";
  for (const auto& [route, h] : latency_) h.render(&out, "bwthumb_request_duration_seconds", "route=\"" + route + "\"");
  out += "# HELP bwthumb_stage_duration_seconds Engine stage time.\n# TYPE bwthumb_stage_duration_seconds histogram\n";
  for (const auto& [stage, h] : stages_) h.render(&out, "bwthumb_stage_duration_seconds", "stage=\"" + stage + "\"");
  out += "# HELP bwthumb_rejections_total Requests refused before rendering, by reason.\n"
         "# TYPE bwthumb_rejections_total counter\n";
  for (const auto& [reason, v] : rejections_)
    out += "bwthumb_rejections_total{reason=\"" + reason + "\"} " + std::to_string(v) + "\n";
  out += "# HELP bwthumb_queue_depth Jobs waiting for a worker.\n# TYPE bwthumb_queue_depth gauge\n";
  out += "bwthumb_queue_depth " + std::to_string(queue_depth) + "\n";
  out += "# HELP bwthumb_inflight_jobs Jobs being rendered.\n# TYPE bwthumb_inflight_jobs gauge\n";
  out += "bwthumb_inflight_jobs " + std::to_string(inflight) + "\n";
  out += "# HELP bwthumb_workers Render workers.\n# TYPE bwthumb_workers gauge\n";
  out += "bwthumb_workers " + std::to_string(workers) + "\n";
  out += "# HELP bwthumb_cache_hits_total Result cache hits.\n# TYPE bwthumb_cache_hits_total counter\n";
  out += "bwthumb_cache_hits_total " + std::to_string(cache_hits_.load()) + "\n";
  out += "# HELP bwthumb_cache_misses_total Result cache misses.\n# TYPE bwthumb_cache_misses_total counter\n";
  out += "bwthumb_cache_misses_total " + std::to_string(cache_misses_.load()) + "\n";
  out += "# HELP bwthumb_cache_bytes Bytes held by the result cache.\n# TYPE bwthumb_cache_bytes gauge\n";
  out += "bwthumb_cache_bytes " + std::to_string(cache_bytes) + "\n";
  out += "# HELP bwthumb_cache_entries Entries in the result cache.\n# TYPE bwthumb_cache_entries gauge\n";
  out += "bwthumb_cache_entries " + std::to_string(cache_entries) + "\n";
  out += "# HELP bwthumb_ready 1 when ready to take work.\n# TYPE bwthumb_ready gauge\n";
  out += std::string("bwthumb_ready ") + (ready ? "1" : "0") + "\n";
  return out;
}

}  // namespace bwthumb::server
