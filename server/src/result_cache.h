// SPDX-License-Identifier: GPL-3.0-or-later
// LRU cache of finished responses keyed by ETag, bounded in bytes. Thread-safe.
#pragma once

#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

namespace bwthumb::server {

struct CachedResponse {
  std::string content_type;
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;  // extra headers (warnings)
};

class ResultCache {
 public:
  explicit ResultCache(uint64_t capacity_bytes) : capacity_(capacity_bytes) {}
  std::shared_ptr<const CachedResponse> get(const std::string& key);
  void put(const std::string& key, std::shared_ptr<const CachedResponse> value);
  uint64_t bytes() const;
  size_t entries() const;

 private:
  static uint64_t cost(const std::string& key, const CachedResponse& r);
  mutable std::mutex mu_;
  uint64_t capacity_;
  uint64_t bytes_ = 0;
  std::list<std::pair<std::string, std::shared_ptr<const CachedResponse>>> lru_;  // front = newest
  std::unordered_map<std::string, decltype(lru_)::iterator> index_;
};

}  // namespace bwthumb::server
