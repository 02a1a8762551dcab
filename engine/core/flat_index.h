// SPDX-License-Identifier: GPL-3.0-or-later
// Open-addressing map from keys to dense uint32 indices (linear probing, load <= 1/2). Welding,
// edge matching and region adjacency insert up to millions of keys per job; a node-based map spends
// most of its time allocating. Not thread-safe.
#pragma once

#include <cassert>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace bwthumb::engine {

// splitmix64 finaliser: every input bit affects every output bit.
inline uint64_t mix64(uint64_t x) {
  x ^= x >> 30;
  x *= 0xBF58476D1CE4E5B9ull;
  x ^= x >> 27;
  x *= 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Key: equality-comparable and copyable; Hash: a functor Key -> uint64_t with well-mixed bits.
// Values must be below kEmpty (UINT32_MAX), which marks free slots.
template <class Key, class Hash>
class FlatIndex {
 public:
  explicit FlatIndex(size_t expected = 0) {
    size_t capacity = 64;
    while (capacity < 2 * expected) capacity *= 2;
    slots_.assign(capacity, Slot{});
  }

  // Returns the index stored for `key`, inserting `next` when absent (then *inserted = true).
  uint32_t findOrInsert(const Key& key, uint32_t next, bool* inserted) {
    assert(next != kEmpty);
    if (2 * (size_ + 1) > slots_.size()) grow();
    const size_t mask = slots_.size() - 1;
    for (size_t i = Hash{}(key) & mask;; i = (i + 1) & mask) {
      Slot& s = slots_[i];
      if (s.value == kEmpty) {
        s = {key, next};
        ++size_;
        *inserted = true;
        return next;
      }
      if (s.key == key) {
        *inserted = false;
        return s.value;
      }
    }
  }

  // The index stored for `key`, or nullptr. The pointer is valid until the next insertion.
  uint32_t* find(const Key& key) {
    const size_t mask = slots_.size() - 1;
    for (size_t i = Hash{}(key) & mask;; i = (i + 1) & mask) {
      Slot& s = slots_[i];
      if (s.value == kEmpty) return nullptr;
      if (s.key == key) return &s.value;
    }
  }

  size_t size() const { return size_; }

 private:
  static constexpr uint32_t kEmpty = ~0u;
  struct Slot {
    Key key{};
    uint32_t value = kEmpty;
  };
  void grow() {
    std::vector<Slot> old(slots_.size() * 2, Slot{});
    old.swap(slots_);
    const size_t mask = slots_.size() - 1;
    for (const Slot& e : old) {
      if (e.value == kEmpty) continue;
      size_t i = Hash{}(e.key) & mask;
      while (slots_[i].value != kEmpty) i = (i + 1) & mask;
      slots_[i] = e;
    }
  }
  std::vector<Slot> slots_;
  size_t size_ = 0;
};

struct U64Hash {
  uint64_t operator()(uint64_t k) const { return mix64(k); }
};

}  // namespace bwthumb::engine
