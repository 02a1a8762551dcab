// SPDX-License-Identifier: GPL-3.0-or-later
// Framing shared by the glTF fuzz target and the seed generator: one fuzz input carries a model
// and the external resources it names.
//
//   raw bytes                 -> the model alone (.glb or .gltf JSON), no resources
//   "BWFZ" u8 scene record*   -> scene: 0xff = file default, else that index;
//                                record = u32le name length, name, u32le byte length, bytes;
//                                the first record is the model (its name is ignored).
// A truncated record ends the list (the fuzzer mutates lengths freely).
#pragma once

#include <cstdint>
#include <cstring>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace bwthumb::fuzz {

struct FramedInput {
  std::string model;
  std::map<std::string, std::string> resources;
  std::optional<int> scene;
};

inline void appendU32(std::string* out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

inline std::string frame(const std::string& model, const std::map<std::string, std::string>& resources,
                         std::optional<int> scene = std::nullopt) {
  std::string out = "BWFZ";
  out.push_back(static_cast<char>(scene ? *scene & 0x7f : 0xff));
  auto record = [&](const std::string& name, const std::string& bytes) {
    appendU32(&out, static_cast<uint32_t>(name.size()));
    out += name;
    appendU32(&out, static_cast<uint32_t>(bytes.size()));
    out += bytes;
  };
  record("", model);
  for (const auto& [name, bytes] : resources) record(name, bytes);
  return out;
}

inline FramedInput unframe(const uint8_t* data, size_t size) {
  FramedInput in;
  if (size < 5 || std::memcmp(data, "BWFZ", 4) != 0) {
    in.model.assign(reinterpret_cast<const char*>(data), size);
    return in;
  }
  if (data[4] != 0xff) in.scene = data[4];
  size_t at = 5;
  auto u32 = [&](uint32_t* v) {
    if (size - at < 4) return false;
    *v = static_cast<uint32_t>(data[at]) | static_cast<uint32_t>(data[at + 1]) << 8 |
         static_cast<uint32_t>(data[at + 2]) << 16 | static_cast<uint32_t>(data[at + 3]) << 24;
    at += 4;
    return true;
  };
  for (bool first = true;; first = false) {
    uint32_t n = 0, len = 0;
    if (!u32(&n) || n > size - at) break;
    std::string name(reinterpret_cast<const char*>(data + at), n);
    at += n;
    if (!u32(&len) || len > size - at) break;
    std::string bytes(reinterpret_cast<const char*>(data + at), len);
    at += len;
    if (first)
      in.model = std::move(bytes);
    else
      in.resources[name] = std::move(bytes);
  }
  return in;
}

}  // namespace bwthumb::fuzz
