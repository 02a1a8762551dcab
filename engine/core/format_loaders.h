// SPDX-License-Identifier: GPL-3.0-or-later
// Private to the engine: the non-glTF loaders behind loadModel (load_model.h). Each gets the model
// bytes (already within Limits::max_input_bytes) and the sniffed format, and keeps loadModel's
// contract.
#pragma once

#include "bwthumb/core/load_model.h"

namespace bwthumb::engine::formats {

// kStlBinary or kStlAscii (D-format-2, D-format-3).
Result<MeshSoup> loadStl(ByteView bytes, ModelFormat format, const LoadOptions& options, const Limits& limits);
// tinyobjloader behind a bounded pre-scan (D-format-4).
Result<MeshSoup> loadObj(ByteView bytes, const LoadOptions& options, const Limits& limits);
// kPlyAscii or kPlyBinary (D-format-5).
Result<MeshSoup> loadPly(ByteView bytes, const LoadOptions& options, const Limits& limits);
// ASCII OFF and its C/N/ST prefixed variants (D-format-6).
Result<MeshSoup> loadOff(ByteView bytes, const LoadOptions& options, const Limits& limits);
// lib3mf 1.8 in an isolated child process (D-format-7).
Result<MeshSoup> load3mf(ByteView bytes, const LoadOptions& options, const Limits& limits);

}  // namespace bwthumb::engine::formats
