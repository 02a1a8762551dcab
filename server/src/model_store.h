// SPDX-License-Identifier: GPL-3.0-or-later
// Content-addressed models (PUT /v1/models/{sha256}): held in memory (LRU, bounded in bytes) or,
// with a folder, one file per model written atomically (fsync, rename). Thread-safe.
// With a SharedStore (config redis_url), Redis is the index and the bytes every instance sees:
// put() also writes PREFIX:model:SHA (the serialized upload, no TTL: a model stays until deleted
// by an operator), get() falls back to it on a local miss and keeps what it found locally. Redis
// down: local only (docs/decisions/server.md D-server-8).
#pragma once

#include <atomic>
#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>

#include "bwthumb/core/result.h"
#include "upload.h"

namespace bwthumb::server {

class SharedStore;

// True for 64 lower-case hex digits.
bool validSha256(const std::string& s);

// An upload as one byte string ("BWMODEL1", then per part: u32 name length, name, u64 length,
// bytes; the model first, named "model") and back. parseStoredModel is strict: nullopt on any
// inconsistency.
std::string serializeUpload(const Upload& up);
std::optional<Upload> parseStoredModel(const std::string& bytes);

class ModelStore {
 public:
  // `dir` empty: memory only, at most `capacity_bytes` (least recently used dropped first).
  ModelStore(std::string dir, uint64_t capacity_bytes, SharedStore* shared = nullptr);
  // Stores `up` under `sha` (the caller verified it). True when it was not there before.
  engine::Result<bool> put(const std::string& sha, const Upload& up);
  std::shared_ptr<const Upload> get(const std::string& sha);
  // Models found in the shared store after a local miss, and models written to it.
  uint64_t sharedHits() const { return shared_hits_.load(); }
  uint64_t sharedWrites() const { return shared_writes_.load(); }
  uint64_t bytes() const;
  size_t entries() const;

 private:
  std::string pathFor(const std::string& sha) const;
  engine::Result<bool> putLocal(const std::string& sha, const Upload& up);
  std::shared_ptr<const Upload> getLocal(const std::string& sha);
  mutable std::mutex mu_;
  std::string dir_;
  uint64_t capacity_;
  SharedStore* shared_;  // not owned; null: local only
  std::atomic<uint64_t> shared_hits_{0}, shared_writes_{0};
  uint64_t bytes_ = 0;
  std::list<std::pair<std::string, std::shared_ptr<const Upload>>> lru_;  // front = newest
  std::unordered_map<std::string, decltype(lru_)::iterator> index_;
};

}  // namespace bwthumb::server
