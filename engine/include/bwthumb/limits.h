// SPDX-License-Identifier: GPL-3.0-or-later
// Resource limits and deadlines. Every limit is configuration (config/bwthumb.json, BWTHUMB_* env,
// flags); these defaults are the embedded ones. Limits are checked before the allocation they bound.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace bwthumb::engine {

struct Limits {
  uint64_t max_input_bytes = 64ull << 20;     // bytes: model plus all resources handed in
  uint64_t max_triangles = 4'000'000;         // triangles after instancing
  uint64_t max_nodes = 100'000;               // node instances visited (after instancing)
  uint64_t max_decoded_bytes = 1ull << 30;    // bytes produced by decoding (Draco, meshopt, soup)
  uint32_t max_internal_side = 4096;          // px: the analysis resolution's long side
  uint32_t max_output_side = 4096;            // px: an output's width or height
  uint32_t max_outputs = 16;                  // outputs (sizes x formats) in one request

  // Returns an empty string when valid, else a message naming the bad field.
  std::string validate() const;
};

// A point in time after which a job is abandoned. Checked between pipeline stages (and inside long
// stages at coarse intervals). Copyable; thread-safe to read.
class Deadline {
 public:
  using Clock = std::chrono::steady_clock;
  Deadline() : at_(Clock::time_point::max()) {}
  explicit Deadline(Clock::time_point at) : at_(at) {}
  static Deadline after(std::chrono::milliseconds ms) { return Deadline(Clock::now() + ms); }
  static Deadline never() { return Deadline(); }
  bool expired() const { return at_ != Clock::time_point::max() && Clock::now() >= at_; }
  Clock::time_point at() const { return at_; }

 private:
  Clock::time_point at_;
};

}  // namespace bwthumb::engine
