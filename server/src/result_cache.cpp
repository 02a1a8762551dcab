// SPDX-License-Identifier: GPL-3.0-or-later
#include "result_cache.h"

namespace bwthumb::server {

uint64_t ResultCache::cost(const std::string& key, const CachedResponse& r) {
  uint64_t c = key.size() + r.content_type.size() + r.body.size() + 128;
  for (const auto& [k, v] : r.headers) c += k.size() + v.size();
  return c;
}

std::shared_ptr<const CachedResponse> ResultCache::get(const std::string& key) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = index_.find(key);
  if (it == index_.end()) return nullptr;
  lru_.splice(lru_.begin(), lru_, it->second);
  return it->second->second;
}

void ResultCache::put(const std::string& key, std::shared_ptr<const CachedResponse> value) {
  if (!value) return;
  const uint64_t c = cost(key, *value);
  std::lock_guard<std::mutex> lock(mu_);
  if (c > capacity_) return;
  if (auto it = index_.find(key); it != index_.end()) {
    bytes_ -= cost(key, *it->second->second);
    lru_.erase(it->second);
    index_.erase(it);
  }
  lru_.emplace_front(key, std::move(value));
  index_[key] = lru_.begin();
  bytes_ += c;
  while (bytes_ > capacity_ && !lru_.empty()) {
    auto& last = lru_.back();
    bytes_ -= cost(last.first, *last.second);
    index_.erase(last.first);
    lru_.pop_back();
  }
}

uint64_t ResultCache::bytes() const {
  std::lock_guard<std::mutex> lock(mu_);
  return bytes_;
}

size_t ResultCache::entries() const {
  std::lock_guard<std::mutex> lock(mu_);
  return lru_.size();
}

}  // namespace bwthumb::server
