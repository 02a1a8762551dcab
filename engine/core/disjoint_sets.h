// SPDX-License-Identifier: GPL-3.0-or-later
// Union-find over dense uint32 ids with path halving. The root of a set is always its smallest
// member, so roots come out in index (e.g. raster) order. Not thread-safe.
#pragma once

#include <cstdint>
#include <numeric>
#include <vector>

namespace bwthumb::engine {

class DisjointSets {
 public:
  explicit DisjointSets(size_t n = 0) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0u); }
  // Adds a singleton set and returns its id.
  uint32_t add() {
    parent_.push_back(static_cast<uint32_t>(parent_.size()));
    return parent_.back();
  }
  uint32_t find(uint32_t a) {
    while (parent_[a] != a) {
      parent_[a] = parent_[parent_[a]];
      a = parent_[a];
    }
    return a;
  }
  // Joins the sets of a and b; false when they were already one set.
  bool unite(uint32_t a, uint32_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return false;
    if (a < b) parent_[b] = a;
    else parent_[a] = b;
    return true;
  }
  size_t size() const { return parent_.size(); }

 private:
  std::vector<uint32_t> parent_;
};

}  // namespace bwthumb::engine
