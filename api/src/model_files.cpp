// SPDX-License-Identifier: GPL-3.0-or-later
#include "bwthumb/api/model_files.h"

#include <algorithm>
#include <fstream>

namespace bwthumb::api {

using engine::ErrorCode;
using engine::makeError;

namespace {

std::string percentDecode(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
        std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
      out += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

bool readFile(const std::filesystem::path& p, uint64_t max_bytes, std::vector<uint8_t>* out, bool* too_big) {
  std::error_code ec;
  auto size = std::filesystem::file_size(p, ec);
  if (ec) return false;
  if (size > max_bytes) {
    *too_big = true;
    return false;
  }
  std::ifstream in(p, std::ios::binary);
  if (!in) return false;
  out->resize(size);
  in.read(reinterpret_cast<char*>(out->data()), static_cast<std::streamsize>(size));
  return static_cast<uint64_t>(in.gcount()) == size;
}

}  // namespace

engine::ModelInput ModelFiles::input() const {
  engine::ModelInput in;
  in.model = engine::ByteView(model.data(), model.size());
  for (const auto& [uri, bytes] : resources) in.resources[uri] = engine::ByteView(bytes.data(), bytes.size());
  return in;
}

engine::Result<ModelFiles> readModelFiles(const std::filesystem::path& path, uint64_t max_bytes) {
  ModelFiles f;
  bool too_big = false;
  if (!readFile(path, max_bytes, &f.model, &too_big)) {
    if (too_big) return makeError(ErrorCode::kInputTooLarge, "the model file is larger than the input limit");
    return makeError(ErrorCode::kMissingResource, "cannot read " + path.string());
  }
  f.total_bytes = f.model.size();
  f.format_hint = engine::modelFormatFromFileName(path.filename().string());
  // Only glTF names external buffers; the other formats are one file (load_model.h).
  const auto format = engine::sniffModelFormat(engine::ByteView(f.model.data(), f.model.size()), f.format_hint);
  if (format != engine::ModelFormat::kGltf && format != engine::ModelFormat::kGlb) return f;
  auto uris = engine::externalBufferUris(engine::ByteView(f.model.data(), f.model.size()));
  if (!uris) return std::move(uris).error();
  std::error_code ec;
  const auto folder = std::filesystem::weakly_canonical(std::filesystem::absolute(path).parent_path(), ec);
  for (const std::string& uri : *uris) {
    const std::string decoded = percentDecode(uri);
    const std::filesystem::path rel(decoded);
    // Only plain relative names inside the model's folder; the loader reports anything else.
    if (decoded.empty() || rel.is_absolute() || decoded.find("..") != std::string::npos ||
        decoded.find(':') != std::string::npos || decoded.find('\\') != std::string::npos)
      continue;
    const auto full = std::filesystem::weakly_canonical(folder / rel, ec);
    if (ec) continue;
    auto [end, unused] = std::mismatch(folder.begin(), folder.end(), full.begin(), full.end());
    if (end != folder.end()) continue;  // resolved (through a link) outside the folder
    std::vector<uint8_t> bytes;
    if (!readFile(full, max_bytes - std::min(max_bytes, f.total_bytes), &bytes, &too_big)) {
      if (too_big) return makeError(ErrorCode::kInputTooLarge, "the model's buffers exceed the input limit");
      continue;
    }
    f.total_bytes += bytes.size();
    f.resources[uri] = std::move(bytes);
  }
  return f;
}

// One file per model: the first variant found in this order of preference.
std::vector<std::filesystem::path> pickModelVariants(const std::filesystem::path& root) {
  static const std::vector<std::string> kPreference{"glTF-Binary", "glTF", "glTF-Embedded", "glTF-Draco",
                                                    "glTF-Quantized"};
  std::map<std::string, std::pair<size_t, std::filesystem::path>> best;  // model name -> (rank, file)
  std::error_code ec;
  for (auto it = std::filesystem::recursive_directory_iterator(root, ec); !ec && it != std::filesystem::recursive_directory_iterator();
       it.increment(ec)) {
    const auto ext = it->path().extension();
    if (!it->is_regular_file() || (ext != ".glb" && ext != ".gltf")) continue;
    const std::string variant = it->path().parent_path().filename().string();
    const std::string model = it->path().parent_path().parent_path().filename().string();
    auto rank = static_cast<size_t>(std::find(kPreference.begin(), kPreference.end(), variant) - kPreference.begin());
    auto found = best.find(model);
    if (found == best.end() || rank < found->second.first) best[model] = {rank, it->path()};
  }
  std::vector<std::filesystem::path> out;
  for (const auto& [name, v] : best) out.push_back(v.second);
  return out;
}

}  // namespace bwthumb::api
