// SPDX-License-Identifier: GPL-3.0-or-later
// LRU cache of finished responses keyed by ETag, bounded in bytes. Thread-safe.
// With a SharedStore (config redis_url) it is the first of two levels: a local miss asks Redis
// (key PREFIX:result:KEY, each entry with a TTL, entries above a size cap not shared), a shared
// hit is kept locally too, and put() writes both levels.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

namespace bwthumb::server {

class SharedStore;

struct CachedResponse {
  std::string content_type;
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;  // extra headers (warnings)
};

// A response as one byte string ("BWRESP1", u32-length-prefixed content type, header names and
// values, then the body) and back; parseCachedResponse is strict (nullopt on any inconsistency).
std::string serializeResponse(const CachedResponse& r);
std::optional<CachedResponse> parseCachedResponse(const std::string& bytes);

// Where a get() found its answer.
enum class CacheLevel { kMiss, kLocal, kShared };
const char* cacheLevelName(CacheLevel level);  // "miss", "local", "shared"

struct SharedCacheOptions {
  std::chrono::milliseconds ttl{86'400'000};  // redis_cache_ttl_ms
  uint64_t max_entry_bytes = 8ull << 20;       // redis_cache_max_entry_bytes: larger stays local
};

class ResultCache {
 public:
  explicit ResultCache(uint64_t capacity_bytes, SharedStore* shared = nullptr, SharedCacheOptions options = {})
      : capacity_(capacity_bytes), shared_(shared), shared_options_(options) {}
  // The local level first, then the shared one (at most the store's timeout). `level` (optional)
  // says which answered.
  std::shared_ptr<const CachedResponse> get(const std::string& key, CacheLevel* level = nullptr);
  void put(const std::string& key, std::shared_ptr<const CachedResponse> value);
  uint64_t bytes() const;
  size_t entries() const;
  // Prometheus lines of the shared level (bwthumb_shared_cache_total{result}); "" without one.
  std::string metricsText() const;

 private:
  void putLocal(const std::string& key, std::shared_ptr<const CachedResponse> value);
  static uint64_t cost(const std::string& key, const CachedResponse& r);
  mutable std::mutex mu_;
  uint64_t capacity_;
  uint64_t bytes_ = 0;
  std::list<std::pair<std::string, std::shared_ptr<const CachedResponse>>> lru_;  // front = newest
  std::unordered_map<std::string, decltype(lru_)::iterator> index_;
  SharedStore* shared_;  // not owned; null: local only
  SharedCacheOptions shared_options_;
  std::atomic<uint64_t> shared_hits_{0}, shared_misses_{0}, shared_stored_{0}, shared_too_large_{0}, shared_unavailable_{0};
};

}  // namespace bwthumb::server
