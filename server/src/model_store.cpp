// SPDX-License-Identifier: GPL-3.0-or-later
#include "model_store.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <fstream>
#include <sstream>

#include "shared_store.h"

namespace bwthumb::server {

namespace {

constexpr char kMagic[] = "BWMODEL1";

template <typename T>
void putInt(std::string* out, T v) {
  for (size_t i = 0; i < sizeof(T); ++i) out->push_back(static_cast<char>((static_cast<uint64_t>(v) >> (8 * i)) & 0xff));
}

template <typename T>
bool getInt(const std::string& in, size_t* at, T* v) {
  if (in.size() - *at < sizeof(T)) return false;
  uint64_t x = 0;
  for (size_t i = 0; i < sizeof(T); ++i) x |= static_cast<uint64_t>(static_cast<unsigned char>(in[*at + i])) << (8 * i);
  *at += sizeof(T);
  *v = static_cast<T>(x);
  return true;
}

uint64_t costOf(const Upload& up) {
  uint64_t n = up.model.size() + 64;
  for (const auto& [name, bytes] : up.resources) n += name.size() + bytes.size() + 64;
  return n;
}

bool writeFileDurably(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".part";
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return false;
  size_t off = 0;
  while (off < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
    if (n <= 0) {
      ::close(fd);
      ::unlink(tmp.c_str());
      return false;
    }
    off += static_cast<size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  ::close(fd);
  if (!synced || ::rename(tmp.c_str(), path.c_str()) != 0) {
    ::unlink(tmp.c_str());
    return false;
  }
  const std::string dir = path.substr(0, path.rfind('/') == std::string::npos ? 0 : path.rfind('/'));
  int dfd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return true;
}

}  // namespace

bool validSha256(const std::string& s) {
  if (s.size() != 64) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

std::string serializeUpload(const Upload& up) {
  std::string out(kMagic, sizeof kMagic - 1);
  auto part = [&](const std::string& name, const std::string& bytes) {
    putInt<uint32_t>(&out, static_cast<uint32_t>(name.size()));
    out += name;
    putInt<uint64_t>(&out, bytes.size());
    out += bytes;
  };
  part("model", up.model);
  for (const auto& [name, bytes] : up.resources) part(name, bytes);
  return out;
}

std::optional<Upload> parseStoredModel(const std::string& in) {
  if (in.compare(0, sizeof kMagic - 1, kMagic) != 0) return std::nullopt;
  size_t at = sizeof kMagic - 1;
  Upload up;
  bool first = true;
  while (at < in.size()) {
    uint32_t name_len = 0;
    uint64_t len = 0;
    if (!getInt(in, &at, &name_len) || in.size() - at < name_len) return std::nullopt;
    std::string name = in.substr(at, name_len);
    at += name_len;
    if (!getInt(in, &at, &len) || in.size() - at < len) return std::nullopt;
    std::string bytes = in.substr(at, len);
    at += len;
    if (first) {
      if (name != "model") return std::nullopt;
      up.model = std::move(bytes);
      first = false;
    } else if (!up.resources.emplace(std::move(name), std::move(bytes)).second) {
      return std::nullopt;
    }
  }
  if (first) return std::nullopt;
  up.bytes = costOf(up);
  return up;
}

ModelStore::ModelStore(std::string dir, uint64_t capacity_bytes, SharedStore* shared)
    : dir_(std::move(dir)), capacity_(capacity_bytes), shared_(shared) {}

engine::Result<bool> ModelStore::put(const std::string& sha, const Upload& up) {
  auto created = putLocal(sha, up);
  if (!created || !shared_) return created;
  // SET NX: the first writer wins (equal bytes, the key is their hash); best-effort.
  if (shared_->set(shared_->key("model:" + sha), serializeUpload(up), std::chrono::milliseconds(0), true)) shared_writes_++;
  return created;
}

std::shared_ptr<const Upload> ModelStore::get(const std::string& sha) {
  if (auto local = getLocal(sha)) return local;
  if (!shared_ || !shared_->up()) return nullptr;
  auto bytes = shared_->get(shared_->key("model:" + sha));
  if (!bytes) return nullptr;
  auto up = parseStoredModel(*bytes);
  if (!up) return nullptr;
  shared_hits_++;
  auto stored = std::make_shared<const Upload>(std::move(*up));
  (void)putLocal(sha, *stored);  // a local copy (a full memory store just drops older ones)
  return stored;
}

std::string ModelStore::pathFor(const std::string& sha) const { return dir_ + "/" + sha + ".bwmodel"; }

engine::Result<bool> ModelStore::putLocal(const std::string& sha, const Upload& up) {
  if (!dir_.empty()) {
    struct stat st {};
    if (::stat(pathFor(sha).c_str(), &st) == 0) return false;
    if (!writeFileDurably(pathFor(sha), serializeUpload(up)))
      return engine::makeError(engine::ErrorCode::kInternal, "internal error", "cannot write " + pathFor(sha));
    return true;
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (auto it = index_.find(sha); it != index_.end()) {
    lru_.splice(lru_.begin(), lru_, it->second);
    return false;
  }
  const uint64_t cost = costOf(up);
  if (cost > capacity_)
    return engine::makeError(engine::ErrorCode::kInputTooLarge, "the model is larger than the model store");
  auto stored = std::make_shared<Upload>(up);
  lru_.emplace_front(sha, std::move(stored));
  index_[sha] = lru_.begin();
  bytes_ += cost;
  while (bytes_ > capacity_ && !lru_.empty()) {
    bytes_ -= costOf(*lru_.back().second);
    index_.erase(lru_.back().first);
    lru_.pop_back();
  }
  return true;
}

std::shared_ptr<const Upload> ModelStore::getLocal(const std::string& sha) {
  if (!dir_.empty()) {
    std::ifstream f(pathFor(sha), std::ios::binary);
    if (!f) return nullptr;
    std::ostringstream ss;
    ss << f.rdbuf();
    auto up = parseStoredModel(ss.str());
    return up ? std::make_shared<const Upload>(std::move(*up)) : nullptr;
  }
  std::lock_guard<std::mutex> lock(mu_);
  auto it = index_.find(sha);
  if (it == index_.end()) return nullptr;
  lru_.splice(lru_.begin(), lru_, it->second);
  return it->second->second;
}

uint64_t ModelStore::bytes() const {
  std::lock_guard<std::mutex> lock(mu_);
  return bytes_;
}

size_t ModelStore::entries() const {
  std::lock_guard<std::mutex> lock(mu_);
  return index_.size();
}

}  // namespace bwthumb::server
