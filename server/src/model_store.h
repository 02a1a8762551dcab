// SPDX-License-Identifier: GPL-3.0-or-later
// Content-addressed models (PUT /v1/models/{sha256}): held in memory (LRU, bounded in bytes) or,
// with a folder, one file per model written atomically (fsync, rename). Thread-safe.
#pragma once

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
  ModelStore(std::string dir, uint64_t capacity_bytes);
  // Stores `up` under `sha` (the caller verified it). True when it was not there before.
  engine::Result<bool> put(const std::string& sha, const Upload& up);
  std::shared_ptr<const Upload> get(const std::string& sha);
  uint64_t bytes() const;
  size_t entries() const;

 private:
  std::string pathFor(const std::string& sha) const;
  mutable std::mutex mu_;
  std::string dir_;
  uint64_t capacity_;
  uint64_t bytes_ = 0;
  std::list<std::pair<std::string, std::shared_ptr<const Upload>>> lru_;  // front = newest
  std::unordered_map<std::string, decltype(lru_)::iterator> index_;
};

}  // namespace bwthumb::server
