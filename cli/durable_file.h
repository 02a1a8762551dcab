// SPDX-License-Identifier: GPL-3.0-or-later
// Files that are complete after a crash of the process or of the node, and SHA-256 digests.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace bwthumb::cli {

// Writes `bytes` to `path` so that once it returns true the whole file is on stable storage and
// `path` names it: the bytes go to a unique PATH.part.<pid>.<n> (so concurrent writers of one path
// never share a temporary), which is fsync'ed, renamed over `path`, and the folder is fsync'ed
// (and so is the parent of every folder it had to create). Readers see the old file or the new
// one, never a truncated one. On failure returns false with `*error` naming the path and the
// system error; `path` is unchanged and the temporary is removed. Thread-safe.
bool writeFileDurably(const std::filesystem::path& path, std::string_view bytes, std::string* error);

// The whole file, or nullopt when it cannot be read.
std::optional<std::string> readWholeFile(const std::filesystem::path& path);

// Incremental SHA-256 (OpenSSL). Not thread-safe; one object per digest.
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void update(std::string_view bytes);
  // Feeds the length (8 bytes, little-endian) and then the bytes: a sequence of fields hashed this
  // way cannot be re-cut into another sequence with the same digest.
  void updateField(std::string_view bytes);
  std::string hexDigest();  // 64 lower-case hex digits; the object is spent afterwards

 private:
  void* ctx_;  // EVP_MD_CTX
};

std::string sha256Hex(std::string_view bytes);

}  // namespace bwthumb::cli
