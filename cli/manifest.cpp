// SPDX-License-Identifier: GPL-3.0-or-later
#include "manifest.h"

#include <nlohmann/json.hpp>

#include "durable_file.h"

namespace bwthumb::cli {

namespace fs = std::filesystem;

fs::path manifestPath(const fs::path& base) {
  fs::path p = base;
  p += ".manifest.json";
  return p;
}

std::optional<ModelManifest> readManifest(const fs::path& path) {
  auto text = readWholeFile(path);
  if (!text) return std::nullopt;
  try {
    const auto j = nlohmann::json::parse(*text);
    ModelManifest m;
    m.model = j.at("model").get<std::string>();
    m.input_sha256 = j.at("input_sha256").get<std::string>();
    m.options = j.at("options").get<std::string>();
    m.engine = j.at("engine").get<std::string>();
    m.ok = j.at("status").get<std::string>() == "ok";
    m.error_code = j.value("error_code", "");
    m.error = j.value("error", "");
    for (const auto& o : j.value("outputs", nlohmann::json::array()))
      m.outputs.push_back({o.at("file").get<std::string>(), o.at("sha256").get<std::string>(), o.at("bytes").get<uint64_t>()});
    return m;
  } catch (const nlohmann::json::exception&) {
    return std::nullopt;
  }
}

bool writeManifest(const fs::path& path, const ModelManifest& m, std::string* error) {
  nlohmann::json j = {{"model", m.model}, {"input_sha256", m.input_sha256}, {"options", m.options},
                      {"engine", m.engine}, {"status", m.ok ? "ok" : "failed"}};
  if (!m.ok) {
    j["error_code"] = m.error_code;
    j["error"] = m.error;
  }
  j["outputs"] = nlohmann::json::array();
  for (const auto& o : m.outputs) j["outputs"].push_back({{"file", o.file}, {"sha256", o.sha256}, {"bytes", o.bytes}});
  return writeFileDurably(path, j.dump(1) + "\n", error);
}

std::string inputSha256(const api::ModelFiles& files) {
  Sha256 h;
  h.updateField(std::string_view(reinterpret_cast<const char*>(files.model.data()), files.model.size()));
  for (const auto& [name, bytes] : files.resources) {  // std::map: name order
    h.updateField(name);
    h.updateField(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  }
  return h.hexDigest();
}

bool isCurrent(const ModelManifest& recorded, const ModelManifest& wanted, const std::vector<fs::path>& outputs) {
  if (!recorded.ok || recorded.input_sha256 != wanted.input_sha256 || recorded.options != wanted.options ||
      recorded.engine != wanted.engine || recorded.outputs.size() != outputs.size())
    return false;
  for (size_t i = 0; i < outputs.size(); ++i) {
    if (recorded.outputs[i].file != outputs[i].filename().string()) return false;
    auto bytes = readWholeFile(outputs[i]);
    if (!bytes || bytes->size() != recorded.outputs[i].bytes || sha256Hex(*bytes) != recorded.outputs[i].sha256)
      return false;
  }
  return true;
}

}  // namespace bwthumb::cli
