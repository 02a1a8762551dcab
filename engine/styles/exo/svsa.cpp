// SPDX-License-Identifier: GPL-3.0-or-later
// Structure-aware variational shape approximation (S-VSA, §4.3, Algorithm 1) on one region.
#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <tuple>
#include <unordered_map>

#include "bwthumb/styles/exo/network.h"

namespace bwthumb::engine::exo {
namespace {

uint64_t edgeKey(uint32_t a, uint32_t b) {
  if (a > b) std::swap(a, b);
  return (uint64_t{a} << 32) | b;
}

struct Patch {
  Vec3 normal;
  uint32_t seed = kNone;
  int prior = -1;
  double distortion = 0;  // Eq. 2/3 over its triangles
  double l21 = 0;         // plain L2,1 over its triangles
  double area = 0;
};

class Solver {
 public:
  Solver(const Model& model, const MeshTopology& topo, const SvsaRegion& region,
         const SvsaOptions& options)
      : region_(region), options_(options) {
    const size_t n = region.triangles.size();
    nb_.assign(n, {kNone, kNone, kNone});
    normal_.resize(n);
    area_.resize(n);
    for (size_t t = 0; t < n; ++t) {
      const uint32_t g = region.triangles[t];
      normal_[t] = topo.normal[g];
      area_[t] = topo.area[g];
      for (int k = 0; k < 3; ++k) nb_[t][k] = local(topo.neighbour[g][k]);
    }
    // Boundary vertices and, per prior, the triangles incident to its edges.
    std::vector<uint8_t> boundary_vertex(region.vertices.size(), 0);
    for (uint32_t v : region.boundary)
      if (uint32_t l = localVertex(v); l != kNone) boundary_vertex[l] = 1;
    touches_boundary_.assign(n, 0);
    std::unordered_map<uint64_t, uint32_t> open_edges;
    for (size_t t = 0; t < n; ++t) {
      const auto& tri = model.triangles[region.triangles[t]];
      for (int k = 0; k < 3; ++k) {
        if (boundary_vertex[localVertex(tri[k])]) touches_boundary_[t] = 1;
        if (nb_[t][k] == kNone) open_edges.emplace(edgeKey(tri[k], tri[(k + 1) % 3]), static_cast<uint32_t>(t));
      }
    }
    const size_t np = region.priors.size();
    prior_triangles_.resize(np);
    hmax_.assign(np, std::vector<float>(n, 0.0f));
    hmean_.assign(np, std::vector<float>(n, 0.0f));
    for (size_t i = 0; i < np; ++i) {
      for (const auto& e : region.priors[i].edges)
        if (auto it = open_edges.find(edgeKey(e[0], e[1])); it != open_edges.end())
          prior_triangles_[i].push_back(it->second);
      std::sort(prior_triangles_[i].begin(), prior_triangles_[i].end());
      prior_triangles_[i].erase(std::unique(prior_triangles_[i].begin(), prior_triangles_[i].end()),
                                prior_triangles_[i].end());
      const auto& h = region.fields[i];
      for (size_t t = 0; t < n; ++t) {
        const auto& tri = model.triangles[region.triangles[t]];
        double mx = -1e300, sum = 0;
        for (int k = 0; k < 3; ++k) {
          const double v = h[localVertex(tri[k])];
          mx = std::max(mx, v);
          sum += v;
        }
        hmax_[i][t] = static_cast<float>(mx);
        hmean_[i][t] = static_cast<float>(sum / 3.0);
      }
    }
  }

  SvsaResult run(const std::vector<uint32_t>& initial_seeds, bool insert, bool record_tags) {
    const size_t n = region_.triangles.size();
    SvsaResult result;
    label_.assign(n, kNone);
    tag_.assign(n, kNone);
    if (n == 0) return result;
    for (size_t i = 0; i < region_.priors.size(); ++i) {
      if (prior_triangles_[i].empty()) continue;
      const auto p = static_cast<uint32_t>(patches_.size());
      patches_.push_back(Patch{.prior = static_cast<int>(i)});
      for (uint32_t t : prior_triangles_[i])
        if (label_[t] == kNone) label_[t] = p;
    }
    for (uint32_t s : initial_seeds) {
      if (s >= n || label_[s] != kNone) continue;
      label_[s] = static_cast<uint32_t>(patches_.size());
      patches_.push_back(Patch{});
    }
    if (patches_.empty()) {
      label_[0] = 0;
      patches_.push_back(Patch{});
    }
    // Rounds before an insertion relax at most kRoundIterations times; a full run follows the
    // last insertion (D-exo-5).
    constexpr int kRoundIterations = 4;
    for (;;) {
      lloyd(&result, record_tags, insert ? std::min(kRoundIterations, options_.max_iterations) : options_.max_iterations);
      if (!insert || static_cast<int>(patches_.size()) >= options_.max_patches) break;
      double l21 = 0, area = 0;
      for (const auto& p : patches_) {
        l21 += p.l21;
        area += p.area;
      }
      if (area <= 0 || l21 / area <= options_.insert_error) break;
      // Several insertions per round (into distinct patches, worst first): the patch count at
      // most doubles per round, so 1 -> 6 patches takes 3 rounds instead of 5 (D-exo-5).
      const int room = options_.max_patches - static_cast<int>(patches_.size());
      const int batch = std::clamp(static_cast<int>(patches_.size()), 1, room);
      int inserted = 0;
      std::vector<uint8_t> used(patches_.size(), 0);
      for (int k = 0; k < batch; ++k) {
        if (!insertPatch(&used)) break;
        ++inserted;
      }
      if (inserted == 0) break;
      result.insertions += inserted;
    }
    if (insert) lloyd(&result, record_tags, options_.max_iterations);
    result.label = label_;
    for (const auto& p : patches_)
      result.patches.push_back(SvsaPatch{.normal = p.normal, .seed = p.seed, .prior = p.prior,
                                         .distortion = p.distortion, .area = p.area});
    return result;
  }

 private:
  uint32_t local(uint32_t global) const {
    if (global == kNone) return kNone;
    auto it = std::lower_bound(region_.triangles.begin(), region_.triangles.end(), global);
    if (it == region_.triangles.end() || *it != global) return kNone;
    return static_cast<uint32_t>(it - region_.triangles.begin());
  }
  uint32_t localVertex(uint32_t v) const {
    auto it = std::lower_bound(region_.vertices.begin(), region_.vertices.end(), v);
    return static_cast<uint32_t>(it - region_.vertices.begin());
  }
  double h(const Patch& p, uint32_t t) const {
    return p.prior >= 0 ? static_cast<double>(hmax_[static_cast<size_t>(p.prior)][t]) : 0.0;
  }
  // Eq. 2 plus Eq. 3's α term (per unit area, D-exo-5).
  double distortion(uint32_t t, uint32_t p) const {
    const Patch& patch = patches_[p];
    const Vec3 d = normal_[t] - patch.normal;
    const double w = 1.0 - h(patch, t);
    return w * dot(d, d) * area_[t] + options_.alpha * w * area_[t];
  }

  // Fitting step: N_P = normalised area-weighted mean normal (the L2,1 optimum).
  void fit() {
    std::vector<Vec3> sum(patches_.size());
    std::vector<double> area(patches_.size(), 0.0);
    for (size_t t = 0; t < label_.size(); ++t) {
      if (label_[t] == kNone) continue;
      sum[label_[t]] += normal_[t] * area_[t];
      area[label_[t]] += area_[t];
    }
    for (size_t p = 0; p < patches_.size(); ++p) {
      patches_[p].area = area[p];
      const double len = length(sum[p]);
      if (len > 1e-12 * std::max(area[p], 1e-300)) patches_[p].normal = sum[p] / len;
      // else: keep the previous normal (a closed ring's mean normal vanishes)
    }
    for (auto& p : patches_) p.distortion = p.l21 = 0;
    for (size_t t = 0; t < label_.size(); ++t) {
      if (label_[t] == kNone) continue;
      Patch& p = patches_[label_[t]];
      const Vec3 d = normal_[t] - p.normal;
      p.l21 += dot(d, d) * area_[t];
      p.distortion += distortion(static_cast<uint32_t>(t), label_[t]);
    }
  }

  void lloyd(SvsaResult* result, bool record_tags, int max_iterations) {
    const size_t n = label_.size();
    for (int it = 0; it < max_iterations; ++it) {
      fit();
      // Seeding: the triangle of each patch that best fits its proxy.
      std::vector<double> best(patches_.size(), 1e300);
      for (auto& p : patches_) p.seed = kNone;
      for (size_t t = 0; t < n; ++t) {
        const uint32_t p = label_[t];
        if (p == kNone) continue;
        const double e = distortion(static_cast<uint32_t>(t), p);
        if (e < best[p]) {
          best[p] = e;
          patches_[p].seed = static_cast<uint32_t>(t);
        }
      }
      // Attachment step (§4.3): tag t with i when t ∈ P_i and max h_i(t) >= mean h_i(s_i).
      std::fill(tag_.begin(), tag_.end(), kNone);
      for (size_t t = 0; t < n; ++t) {
        const uint32_t p = label_[t];
        if (p == kNone || patches_[p].prior < 0 || patches_[p].seed == kNone) continue;
        const auto i = static_cast<size_t>(patches_[p].prior);
        if (hmax_[i][t] >= hmean_[i][patches_[p].seed]) tag_[t] = p;
      }
      if (record_tags) {
        std::vector<std::array<uint32_t, 2>> tags;
        for (size_t t = 0; t < n; ++t)
          if (tag_[t] != kNone) tags.push_back({static_cast<uint32_t>(t), tag_[t]});
        result->tagged.push_back(std::move(tags));
        result->before.push_back(label_);
      }
      // Modified flooding: seeds and tagged triangles first (D-exo-5), then the priority queue.
      std::vector<uint32_t> next(n, kNone);
      using Item = std::tuple<double, uint32_t, uint32_t>;  // distortion, triangle, patch
      std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
      for (size_t p = 0; p < patches_.size(); ++p)
        if (patches_[p].seed != kNone) next[patches_[p].seed] = static_cast<uint32_t>(p);
      for (size_t t = 0; t < n; ++t)
        if (tag_[t] != kNone) next[t] = tag_[t];
      // Only an entry that would pop before every pending entry of the same triangle can win (the
      // tagged triangles that could refuse an entry are assigned up front), so worse duplicates
      // are not pushed: the same partition with a third of the queue traffic.
      std::vector<double> pending_e(n, std::numeric_limits<double>::infinity());
      std::vector<uint32_t> pending_p(n, kNone);
      auto pushNeighbours = [&](uint32_t t) {
        const uint32_t p = next[t];
        for (uint32_t nb : nb_[t]) {
          if (nb == kNone || next[nb] != kNone) continue;
          const double e = distortion(nb, p);
          if (e > pending_e[nb] || (e == pending_e[nb] && p >= pending_p[nb])) continue;
          pending_e[nb] = e;
          pending_p[nb] = p;
          queue.emplace(e, nb, p);
        }
      };
      for (size_t t = 0; t < n; ++t)
        if (next[t] != kNone) pushNeighbours(static_cast<uint32_t>(t));
      size_t scan = 0;
      for (;;) {
        while (!queue.empty()) {
          const auto [e, t, p] = queue.top();
          queue.pop();
          if (next[t] != kNone) continue;               // (1) already assigned
          if (tag_[t] != kNone && tag_[t] != p) continue;  // (2) tagged for another patch
          next[t] = p;
          pushNeighbours(t);
        }
        // A triangle no flood reached (a region in several pieces): a patch of its own.
        while (scan < n && next[scan] != kNone) ++scan;
        if (scan == n) break;
        next[scan] = static_cast<uint32_t>(patches_.size());
        patches_.push_back(Patch{.normal = normal_[scan], .seed = static_cast<uint32_t>(scan)});
        pushNeighbours(static_cast<uint32_t>(scan));
      }
      size_t changed = 0;
      for (size_t t = 0; t < n; ++t) changed += next[t] != label_[t];
      const bool converged =
          changed == 0 || static_cast<double>(changed) <= options_.convergence_share * static_cast<double>(n);
      label_ = std::move(next);
      ++result->iterations;
      fit();
      double energy = 0;
      for (const auto& p : patches_) energy += p.distortion;
      // Also converged when the energy stalls (relative change below 1e-4): the greedy flooding
      // can swap a few tied triangles back and forth forever (D-exo-5).
      const bool stalled = options_.convergence_share > 0 && it > 0 && !result->energy.empty() &&
                           std::abs(result->energy.back() - energy) <= 1e-4 * std::max(result->energy.back(), 1e-300);
      result->energy.push_back(energy);
      if (converged || stalled) break;
    }
  }

  // Farthest-point insertion (§4.3): the worst triangle, not touching ∂R, of the patch with the
  // largest distortion (next patches in order when that one has none).
  bool insertPatch(std::vector<uint8_t>* used) {
    std::vector<uint32_t> order(used->size());
    for (size_t p = 0; p < order.size(); ++p) order[p] = static_cast<uint32_t>(p);
    std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
      return patches_[a].distortion > patches_[b].distortion;
    });
    for (uint32_t p : order) {
      if ((*used)[p]) continue;
      if (patches_[p].distortion <= 0) return false;
      (*used)[p] = 1;
      uint32_t worst = kNone;
      double worst_e = -1;
      for (size_t t = 0; t < label_.size(); ++t) {
        if (label_[t] != p || touches_boundary_[t] || tag_[t] != kNone) continue;
        const double e = distortion(static_cast<uint32_t>(t), p);
        if (e > worst_e) {
          worst_e = e;
          worst = static_cast<uint32_t>(t);
        }
      }
      if (worst == kNone || worst_e <= 0) continue;
      label_[worst] = static_cast<uint32_t>(patches_.size());
      patches_.push_back(Patch{.normal = normal_[worst]});
      return true;
    }
    return false;
  }

  const SvsaRegion& region_;
  const SvsaOptions& options_;
  std::vector<std::array<uint32_t, 3>> nb_;
  std::vector<Vec3> normal_;
  std::vector<double> area_;
  std::vector<uint8_t> touches_boundary_;
  std::vector<std::vector<uint32_t>> prior_triangles_;
  std::vector<std::vector<float>> hmax_, hmean_;
  std::vector<Patch> patches_;
  std::vector<uint32_t> label_, tag_;
};

}  // namespace

SvsaResult runSvsa(const Model& model, const MeshTopology& topology, const SvsaRegion& region,
                   const SvsaOptions& options, const std::vector<uint32_t>& initial_seeds,
                   bool insert, bool record_tags) {
  Solver solver(model, topology, region, options);
  return solver.run(initial_seeds, insert, record_tags);
}

}  // namespace bwthumb::engine::exo
