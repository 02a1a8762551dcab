// SPDX-License-Identifier: GPL-3.0-or-later
// Resource limits and deadlines. Every limit is configuration (config/bwthumb.json, BWTHUMB_* env,
// flags); these defaults are the embedded ones. Limits are checked before the allocation they bound.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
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
  // The fill style's generated model (styles/fill/fill.h): grid voxels along the longest side,
  // triangles of the stylized model, bytes of its GLB.
  uint32_t max_fill_voxels = 384;
  uint64_t max_fill_triangles = 3'000'000;
  uint64_t max_fill_bytes = 128ull << 20;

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
  bool expired() const {
    return (cancelled_ && cancelled_->load(std::memory_order_relaxed)) ||
           (at_ != Clock::time_point::max() && Clock::now() >= at_);
  }
  Clock::time_point at() const { return at_; }

  // The same deadline, also expired once `*cancelled` is true (an asynchronous job's DELETE): the
  // pipeline then stops at its next check with kDeadlineExceeded. The flag is shared with the owner.
  Deadline withCancel(std::shared_ptr<const std::atomic<bool>> cancelled) const {
    Deadline d = *this;
    d.cancelled_ = std::move(cancelled);
    return d;
  }
  // The same deadline with an observer told the name of each pipeline stage as it completes
  // (progress of an asynchronous job). Called on the job's thread; must be thread-safe and cheap.
  using StageObserver = std::function<void(const char* stage)>;
  Deadline withObserver(std::shared_ptr<const StageObserver> observer) const {
    Deadline d = *this;
    d.observer_ = std::move(observer);
    return d;
  }
  void completed(const char* stage) const {
    if (observer_) (*observer_)(stage);
  }

 private:
  Clock::time_point at_;
  std::shared_ptr<const std::atomic<bool>> cancelled_;
  std::shared_ptr<const StageObserver> observer_;
};

}  // namespace bwthumb::engine
