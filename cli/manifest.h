// SPDX-License-Identifier: GPL-3.0-or-later
// The manifest of one model's output set (OUT/<base>.manifest.json): what the outputs were made
// from, so that a resumed or repeated batch redoes exactly what is missing or changed, and why a
// model failed.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "bwthumb/api/model_files.h"

namespace bwthumb::cli {

// Changes whenever the rendering may change (the project version; see CMakeLists.txt).
inline constexpr const char* kEngineVersion = "bwthumb/" BWTHUMB_VERSION;

struct OutputRecord {
  std::string file;    // file name, in the manifest's folder
  std::string sha256;  // of the file's bytes
  uint64_t bytes = 0;
};

struct ModelManifest {
  std::string model;         // the model path as listed
  std::string input_sha256;  // inputSha256 of the model and its resources ("" when unreadable)
  std::string options;       // api::canonicalParams of the run's parameters
  std::string engine;        // kEngineVersion
  bool ok = false;           // "status": "ok" | "failed"
  std::string error_code;    // failed: engine::errorCodeName
  std::string error;         // failed: the one-line reason
  std::vector<OutputRecord> outputs;  // ok: one per output, in request order
};

// OUTDIR/<path>/<stem> -> OUTDIR/<path>/<stem>.manifest.json
std::filesystem::path manifestPath(const std::filesystem::path& base);

// nullopt when the file is absent or is not a manifest (then the set counts as not done).
std::optional<ModelManifest> readManifest(const std::filesystem::path& path);

// Durably (writeFileDurably), after the outputs it lists. False with `*error` on failure.
bool writeManifest(const std::filesystem::path& path, const ModelManifest& m, std::string* error);

// SHA-256 over the model bytes and each resource (name and bytes, in name order), every field
// length-prefixed: a change to the model file, a .bin or a texture changes it.
std::string inputSha256(const api::ModelFiles& files);

// True when `recorded` is an ok manifest made from the same input, options and engine as
// `wanted`, for the same output files, and each of those files exists with the recorded SHA-256
// (so a 0-byte or replaced output is not current).
bool isCurrent(const ModelManifest& recorded, const ModelManifest& wanted,
               const std::vector<std::filesystem::path>& outputs);

}  // namespace bwthumb::cli
