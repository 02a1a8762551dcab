// SPDX-License-Identifier: GPL-3.0-or-later
// Reads a model file and exactly the external buffers it names, never outside its folder.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "bwthumb/core/gltf_loader.h"

namespace bwthumb::api {

struct ModelFiles {
  std::vector<uint8_t> model;
  std::map<std::string, std::vector<uint8_t>> resources;  // by URI as written in the model
  uint64_t total_bytes = 0;
  engine::ModelFormat format_hint = engine::ModelFormat::kUnknown;  // from the file name's extension

  engine::ModelInput input() const;  // views into this object; keep it alive
};

// Fails with kMalformedModel (unparseable), kInputTooLarge (over max_bytes), or a message for an
// unreadable model file (kMissingResource). Buffers that are missing on disk are simply not
// supplied, so that the loader names them.
engine::Result<ModelFiles> readModelFiles(const std::filesystem::path& path, uint64_t max_bytes);

// One model file per model folder under `root` (Khronos layout MODEL/VARIANT/file), preferring
// glTF-Binary, glTF, glTF-Embedded, glTF-Draco, glTF-Quantized, then any other; sorted by model name.
std::vector<std::filesystem::path> pickModelVariants(const std::filesystem::path& root);

}  // namespace bwthumb::api
