// SPDX-License-Identifier: GPL-3.0-or-later
#include "durable_file.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <vector>

namespace bwthumb::cli {

namespace fs = std::filesystem;

namespace {

std::atomic<uint64_t> g_temp_counter{0};

bool fsyncPath(const fs::path& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return false;
  const bool ok = ::fsync(fd) == 0;
  ::close(fd);
  return ok;
}

bool fsyncDir(const fs::path& dir) { return fsyncPath(dir.empty() ? fs::path(".") : dir, O_RDONLY | O_DIRECTORY); }

std::string sysError(const std::string& what, const fs::path& path) {
  return what + " " + path.string() + ": " + std::strerror(errno);
}

// Creates the missing folders of `dir` and makes their entries durable (fsync of each new
// folder's parent, deepest last).
bool makeDirsDurably(const fs::path& dir, std::string* error) {
  if (dir.empty()) return true;
  std::vector<fs::path> missing;
  std::error_code ec;
  for (fs::path p = dir; !p.empty() && !fs::exists(p, ec); p = p.parent_path()) {
    missing.push_back(p);
    if (p == p.parent_path()) break;
  }
  if (missing.empty()) return true;
  fs::create_directories(dir, ec);
  if (ec && !fs::is_directory(dir)) {
    *error = "cannot create " + dir.string() + ": " + ec.message();
    return false;
  }
  for (auto it = missing.rbegin(); it != missing.rend(); ++it)
    if (!fsyncDir(it->parent_path())) {
      *error = sysError("cannot fsync", it->parent_path());
      return false;
    }
  return true;
}

}  // namespace

bool writeFileDurably(const fs::path& path, std::string_view bytes, std::string* error) {
  const fs::path dir = path.parent_path();
  if (!makeDirsDurably(dir, error)) return false;
  fs::path tmp = path;
  tmp += ".part." + std::to_string(::getpid()) + "." + std::to_string(g_temp_counter.fetch_add(1));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    *error = sysError("cannot create", tmp);
    return false;
  }
  size_t off = 0;
  bool ok = true;
  while (ok && off < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) ok = false;
    else off += static_cast<size_t>(n);
  }
  if (!ok) *error = sysError("cannot write", tmp);
  if (ok && ::fsync(fd) != 0) {
    *error = sysError("cannot fsync", tmp);
    ok = false;
  }
  if (::close(fd) != 0 && ok) {
    *error = sysError("cannot close", tmp);
    ok = false;
  }
  if (ok && ::rename(tmp.c_str(), path.c_str()) != 0) {
    *error = sysError("cannot rename onto", path);
    ok = false;
  }
  if (!ok) {
    ::unlink(tmp.c_str());
    return false;
  }
  if (!fsyncDir(dir)) {  // the rename itself must survive a crash of the node
    *error = sysError("cannot fsync", dir);
    return false;
  }
  return true;
}

std::optional<std::string> readWholeFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return std::nullopt;
  return bytes;
}

Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) { EVP_DigestInit_ex(static_cast<EVP_MD_CTX*>(ctx_), EVP_sha256(), nullptr); }

Sha256::~Sha256() { EVP_MD_CTX_free(static_cast<EVP_MD_CTX*>(ctx_)); }

void Sha256::update(std::string_view bytes) { EVP_DigestUpdate(static_cast<EVP_MD_CTX*>(ctx_), bytes.data(), bytes.size()); }

void Sha256::updateField(std::string_view bytes) {
  unsigned char len[8];
  uint64_t n = bytes.size();
  for (unsigned char& b : len) {
    b = static_cast<unsigned char>(n & 0xff);
    n >>= 8;
  }
  EVP_DigestUpdate(static_cast<EVP_MD_CTX*>(ctx_), len, sizeof len);
  update(bytes);
}

std::string Sha256::hexDigest() {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(static_cast<EVP_MD_CTX*>(ctx_), digest, &len);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned i = 0; i < len; ++i) {
    out += kHex[digest[i] >> 4];
    out += kHex[digest[i] & 15];
  }
  return out;
}

std::string sha256Hex(std::string_view bytes) {
  Sha256 h;
  h.update(bytes);
  return h.hexDigest();
}

}  // namespace bwthumb::cli
