// SPDX-License-Identifier: GPL-3.0-or-later
// Small pieces shared by the engine's glTF writers (styles/fill/glb.cpp, styles/exo/simplify.cpp).
// Private to engine/: tinygltf types do not leave it.
#pragma once

#include <tiny_gltf.h>

#include <cstddef>

namespace bwthumb::engine {

// Appends `bytes` bytes at `data` to `buffer` (the model's buffer 0), zero-padded to a multiple of
// 4 so that the next view is aligned for any component type (glTF 2.0 §3.6.2.4), and records them
// as a new buffer view with `target` (TINYGLTF_TARGET_*). Returns the view's index in
// gltf->bufferViews.
inline int appendBufferView(tinygltf::Model* gltf, tinygltf::Buffer* buffer, const void* data, size_t bytes,
                            int target) {
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = buffer->data.size();
  view.byteLength = bytes;
  view.target = target;
  const auto* p = static_cast<const unsigned char*>(data);
  buffer->data.insert(buffer->data.end(), p, p + bytes);
  while (buffer->data.size() % 4 != 0) buffer->data.push_back(0);
  gltf->bufferViews.push_back(view);
  return static_cast<int>(gltf->bufferViews.size() - 1);
}

}  // namespace bwthumb::engine
