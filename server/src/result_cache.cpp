// SPDX-License-Identifier: GPL-3.0-or-later
#include "result_cache.h"

#include "shared_store.h"

namespace bwthumb::server {

namespace {

constexpr char kMagic[] = "BWRESP1";

void putField(std::string* out, const std::string& s) {
  const auto n = static_cast<uint32_t>(s.size());
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((n >> (8 * i)) & 0xff));
  *out += s;
}

bool getField(const std::string& in, size_t* at, std::string* s) {
  if (in.size() - *at < 4) return false;
  uint32_t n = 0;
  for (int i = 0; i < 4; ++i) n |= static_cast<uint32_t>(static_cast<unsigned char>(in[*at + i])) << (8 * i);
  *at += 4;
  if (in.size() - *at < n) return false;
  *s = in.substr(*at, n);
  *at += n;
  return true;
}

}  // namespace

std::string serializeResponse(const CachedResponse& r) {
  std::string out(kMagic, sizeof kMagic - 1);
  putField(&out, r.content_type);
  putField(&out, std::to_string(r.headers.size()));
  for (const auto& [k, v] : r.headers) {
    putField(&out, k);
    putField(&out, v);
  }
  putField(&out, r.body);
  return out;
}

std::optional<CachedResponse> parseCachedResponse(const std::string& in) {
  if (in.compare(0, sizeof kMagic - 1, kMagic) != 0) return std::nullopt;
  size_t at = sizeof kMagic - 1;
  CachedResponse r;
  std::string count;
  if (!getField(in, &at, &r.content_type) || !getField(in, &at, &count)) return std::nullopt;
  if (count.empty() || count.size() > 4 || count.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
  const int n = std::stoi(count);
  for (int i = 0; i < n; ++i) {
    std::string k, v;
    if (!getField(in, &at, &k) || !getField(in, &at, &v)) return std::nullopt;
    r.headers.emplace_back(std::move(k), std::move(v));
  }
  if (!getField(in, &at, &r.body) || at != in.size()) return std::nullopt;
  return r;
}

const char* cacheLevelName(CacheLevel level) {
  switch (level) {
    case CacheLevel::kMiss: return "miss";
    case CacheLevel::kLocal: return "local";
    case CacheLevel::kShared: return "shared";
  }
  return "miss";
}

uint64_t ResultCache::cost(const std::string& key, const CachedResponse& r) {
  uint64_t c = key.size() + r.content_type.size() + r.body.size() + 128;
  for (const auto& [k, v] : r.headers) c += k.size() + v.size();
  return c;
}

std::shared_ptr<const CachedResponse> ResultCache::get(const std::string& key, CacheLevel* level) {
  if (level) *level = CacheLevel::kMiss;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = index_.find(key);
    if (it != index_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second);
      if (level) *level = CacheLevel::kLocal;
      return it->second->second;
    }
  }
  if (!shared_) return nullptr;
  if (!shared_->up()) {
    shared_unavailable_++;
    return nullptr;
  }
  auto bytes = shared_->get(shared_->key("result:" + key));
  if (!bytes) {
    (shared_->up() ? shared_misses_ : shared_unavailable_)++;
    return nullptr;
  }
  auto parsed = parseCachedResponse(*bytes);
  if (!parsed) {
    shared_misses_++;
    return nullptr;
  }
  shared_hits_++;
  auto value = std::make_shared<const CachedResponse>(std::move(*parsed));
  putLocal(key, value);
  if (level) *level = CacheLevel::kShared;
  return value;
}

void ResultCache::put(const std::string& key, std::shared_ptr<const CachedResponse> value) {
  if (!value) return;
  putLocal(key, value);
  if (!shared_) return;
  if (cost(key, *value) > shared_options_.max_entry_bytes) {
    shared_too_large_++;
    return;
  }
  if (shared_->set(shared_->key("result:" + key), serializeResponse(*value), shared_options_.ttl)) shared_stored_++;
  else shared_unavailable_++;
}

void ResultCache::putLocal(const std::string& key, std::shared_ptr<const CachedResponse> value) {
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

std::string ResultCache::metricsText() const {
  if (!shared_) return {};
  std::string out =
      "# HELP bwthumb_shared_cache_total Lookups and writes of the shared result cache (Redis) after a local miss: "
      "hit, miss, stored, too_large (above redis_cache_max_entry_bytes: local only), unavailable (store down).\n"
      "# TYPE bwthumb_shared_cache_total counter\n";
  auto line = [&](const char* r, uint64_t v) {
    out += std::string("bwthumb_shared_cache_total{result=\"") + r + "\"} " + std::to_string(v) + "\n";
  };
  line("hit", shared_hits_.load());
  line("miss", shared_misses_.load());
  line("stored", shared_stored_.load());
  line("too_large", shared_too_large_.load());
  line("unavailable", shared_unavailable_.load());
  return out;
}

}  // namespace bwthumb::server
