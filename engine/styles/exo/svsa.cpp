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

// The elements S-VSA partitions: the region's triangles, or clusters of them (the coarse stage of
// a large region, D-exo-16). An element's distortion against a proxy N is exact for its triangles:
// Σ A_t |N_t - N|² = A |n - N|² + spread with n = Σ A_t N_t / A and spread = Σ A_t |N_t|² - A |n|²
// (0 for a triangle).
struct Elements {
  std::vector<std::array<uint32_t, 3>> nb;   // triangles: edge neighbours in the region
  std::vector<std::vector<uint32_t>> links;  // clusters: adjacent clusters (used when nb is empty)
  std::vector<Vec3> normal;
  std::vector<double> area, spread;
  std::vector<uint8_t> touches_boundary;
  std::vector<std::vector<uint32_t>> prior_elements;  // per prior: the elements on its arc
  std::vector<std::vector<float>> hmax, hmean;        // per prior and element
  size_t size() const { return area.size(); }
};

Elements triangleElements(const Model& model, const MeshTopology& topo, const SvsaRegion& region) {
  Elements el;
  const size_t n = region.triangles.size();
  auto local = [&](uint32_t global) {
    if (global == kNone) return kNone;
    auto it = std::lower_bound(region.triangles.begin(), region.triangles.end(), global);
    if (it == region.triangles.end() || *it != global) return kNone;
    return static_cast<uint32_t>(it - region.triangles.begin());
  };
  auto localVertex = [&](uint32_t v) {
    auto it = std::lower_bound(region.vertices.begin(), region.vertices.end(), v);
    return static_cast<uint32_t>(it - region.vertices.begin());
  };
  el.nb.assign(n, {kNone, kNone, kNone});
  el.normal.resize(n);
  el.area.resize(n);
  el.spread.assign(n, 0.0);
  for (size_t t = 0; t < n; ++t) {
    const uint32_t g = region.triangles[t];
    el.normal[t] = topo.normal[g];
    el.area[t] = topo.area[g];
    for (int k = 0; k < 3; ++k) el.nb[t][k] = local(topo.neighbour[g][k]);
  }
  // Boundary vertices and, per prior, the triangles incident to its edges.
  std::vector<uint8_t> boundary_vertex(region.vertices.size(), 0);
  for (uint32_t v : region.boundary)
    if (uint32_t l = localVertex(v); l < region.vertices.size() && region.vertices[l] == v) boundary_vertex[l] = 1;
  el.touches_boundary.assign(n, 0);
  std::unordered_map<uint64_t, uint32_t> open_edges;
  for (size_t t = 0; t < n; ++t) {
    const auto& tri = model.triangles[region.triangles[t]];
    for (int k = 0; k < 3; ++k) {
      if (boundary_vertex[localVertex(tri[k])]) el.touches_boundary[t] = 1;
      if (el.nb[t][k] == kNone) open_edges.emplace(edgeKey(tri[k], tri[(k + 1) % 3]), static_cast<uint32_t>(t));
    }
  }
  const size_t np = region.priors.size();
  el.prior_elements.resize(np);
  el.hmax.assign(np, std::vector<float>(n, 0.0f));
  el.hmean.assign(np, std::vector<float>(n, 0.0f));
  for (size_t i = 0; i < np; ++i) {
    for (const auto& e : region.priors[i].edges)
      if (auto it = open_edges.find(edgeKey(e[0], e[1])); it != open_edges.end())
        el.prior_elements[i].push_back(it->second);
    std::sort(el.prior_elements[i].begin(), el.prior_elements[i].end());
    el.prior_elements[i].erase(std::unique(el.prior_elements[i].begin(), el.prior_elements[i].end()),
                               el.prior_elements[i].end());
    const auto& h = region.fields[i];
    for (size_t t = 0; t < n; ++t) {
      const auto& tri = model.triangles[region.triangles[t]];
      double mx = -1e300, sum = 0;
      for (int k = 0; k < 3; ++k) {
        const double v = h[localVertex(tri[k])];
        mx = std::max(mx, v);
        sum += v;
      }
      el.hmax[i][t] = static_cast<float>(mx);
      el.hmean[i][t] = static_cast<float>(sum / 3.0);
    }
  }
  return el;
}

// Clusters of about `size` edge-connected triangles grown breadth first in index order; a
// triangle on a prior arc joins only triangles on the same first prior (so that an arc's
// elements are its own). Returns the cluster per triangle and the cluster count.
std::vector<uint32_t> growClusters(const Elements& fine, size_t size, uint32_t* count) {
  const size_t n = fine.size();
  std::vector<int> prior_of(n, -1);
  for (size_t i = fine.prior_elements.size(); i-- > 0;)
    for (uint32_t t : fine.prior_elements[i]) prior_of[t] = static_cast<int>(i);
  std::vector<uint32_t> cluster(n, kNone);
  uint32_t next = 0;
  std::vector<uint32_t> queue;
  for (uint32_t s = 0; s < n; ++s) {
    if (cluster[s] != kNone) continue;
    queue.assign(1, s);
    cluster[s] = next;
    for (size_t head = 0; head < queue.size() && queue.size() < size; ++head)
      for (uint32_t nb : fine.nb[queue[head]]) {
        if (nb == kNone || cluster[nb] != kNone || prior_of[nb] != prior_of[s] || queue.size() >= size) continue;
        cluster[nb] = next;
        queue.push_back(nb);
      }
    ++next;
  }
  *count = next;
  return cluster;
}

Elements clusterElements(const Elements& fine, const std::vector<uint32_t>& cluster, uint32_t count) {
  Elements el;
  const size_t np = fine.prior_elements.size();
  el.links.resize(count);
  el.normal.assign(count, Vec3{});
  el.area.assign(count, 0.0);
  el.spread.assign(count, 0.0);
  el.touches_boundary.assign(count, 0);
  el.prior_elements.resize(np);
  el.hmax.assign(np, std::vector<float>(count, -1e30f));
  el.hmean.assign(np, std::vector<float>(count, 0.0f));
  std::vector<uint32_t> members(count, 0);
  std::vector<double> q(count, 0.0);
  for (size_t t = 0; t < fine.size(); ++t) {
    const uint32_t c = cluster[t];
    el.normal[c] += fine.normal[t] * fine.area[t];  // Σ A_t N_t, divided below
    el.area[c] += fine.area[t];
    q[c] += fine.area[t] * dot(fine.normal[t], fine.normal[t]);
    el.touches_boundary[c] |= fine.touches_boundary[t];
    ++members[c];
    for (size_t i = 0; i < np; ++i) {
      el.hmax[i][c] = std::max(el.hmax[i][c], fine.hmax[i][t]);
      el.hmean[i][c] += fine.hmean[i][t];
    }
    for (uint32_t nb : fine.nb[t])
      if (nb != kNone && cluster[nb] != c) el.links[c].push_back(cluster[nb]);
  }
  for (uint32_t c = 0; c < count; ++c) {
    std::sort(el.links[c].begin(), el.links[c].end());
    el.links[c].erase(std::unique(el.links[c].begin(), el.links[c].end()), el.links[c].end());
    const Vec3 sum = el.normal[c];
    if (el.area[c] > 0) {
      el.normal[c] = sum / el.area[c];
      el.spread[c] = std::max(0.0, q[c] - dot(sum, sum) / el.area[c]);
    }
    for (size_t i = 0; i < np; ++i) el.hmean[i][c] /= static_cast<float>(members[c]);
  }
  for (size_t i = 0; i < np; ++i) {
    for (uint32_t t : fine.prior_elements[i]) el.prior_elements[i].push_back(cluster[t]);
    std::sort(el.prior_elements[i].begin(), el.prior_elements[i].end());
    el.prior_elements[i].erase(std::unique(el.prior_elements[i].begin(), el.prior_elements[i].end()),
                               el.prior_elements[i].end());
  }
  return el;
}

class Solver {
 public:
  Solver(const Elements& elements, const SvsaOptions& options) : el_(elements), options_(options) {}

  SvsaResult run(const std::vector<uint32_t>& initial_seeds, bool insert, bool record_tags) {
    const size_t n = el_.size();
    SvsaResult result;
    label_.assign(n, kNone);
    tag_.assign(n, kNone);
    if (n == 0) return result;
    for (size_t i = 0; i < el_.prior_elements.size(); ++i) {
      if (el_.prior_elements[i].empty()) continue;
      const auto p = static_cast<uint32_t>(patches_.size());
      patches_.push_back(Patch{.prior = static_cast<int>(i)});
      for (uint32_t t : el_.prior_elements[i])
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

  // The fine stage of D-exo-16: Lloyd iterations (no insertion) from a given partition whose
  // patch p has prior `priors[p]` (-1: none); elements on a prior's arc are put in its patch first.
  SvsaResult runFrom(std::vector<uint32_t> label, const std::vector<int>& priors, bool record_tags) {
    SvsaResult result;
    label_ = std::move(label);
    tag_.assign(label_.size(), kNone);
    for (size_t p = 0; p < priors.size(); ++p) patches_.push_back(Patch{.prior = priors[p]});
    for (size_t p = 0; p < priors.size(); ++p)
      if (priors[p] >= 0)
        for (uint32_t t : el_.prior_elements[static_cast<size_t>(priors[p])]) label_[t] = static_cast<uint32_t>(p);
    lloyd(&result, record_tags, options_.max_iterations);
    result.label = label_;
    for (const auto& p : patches_)
      result.patches.push_back(SvsaPatch{.normal = p.normal, .seed = p.seed, .prior = p.prior,
                                         .distortion = p.distortion, .area = p.area});
    return result;
  }

 private:
  double h(const Patch& p, uint32_t t) const {
    return p.prior >= 0 ? static_cast<double>(el_.hmax[static_cast<size_t>(p.prior)][t]) : 0.0;
  }
  // Eq. 2 plus Eq. 3's α term (per unit area, D-exo-5).
  double distortion(uint32_t t, uint32_t p) const {
    const Patch& patch = patches_[p];
    const Vec3 d = el_.normal[t] - patch.normal;
    const double w = 1.0 - h(patch, t);
    return w * (dot(d, d) * el_.area[t] + el_.spread[t]) + options_.alpha * w * el_.area[t];
  }

  // Fitting step: N_P = normalised area-weighted mean normal (the L2,1 optimum).
  void fit() {
    std::vector<Vec3> sum(patches_.size());
    std::vector<double> area(patches_.size(), 0.0);
    for (size_t t = 0; t < label_.size(); ++t) {
      if (label_[t] == kNone) continue;
      sum[label_[t]] += el_.normal[t] * el_.area[t];
      area[label_[t]] += el_.area[t];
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
      const Vec3 d = el_.normal[t] - p.normal;
      p.l21 += dot(d, d) * el_.area[t] + el_.spread[t];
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
        if (el_.hmax[i][t] >= el_.hmean[i][patches_[p].seed]) tag_[t] = p;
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
      auto push = [&](uint32_t nb, uint32_t p) {
        if (nb == kNone || next[nb] != kNone) return;
        const double e = distortion(nb, p);
        if (e > pending_e[nb] || (e == pending_e[nb] && p >= pending_p[nb])) return;
        pending_e[nb] = e;
        pending_p[nb] = p;
        queue.emplace(e, nb, p);
      };
      auto pushNeighbours = [&](uint32_t t) {
        const uint32_t p = next[t];
        if (!el_.nb.empty()) {
          for (uint32_t nb : el_.nb[t]) push(nb, p);
        } else {
          for (uint32_t nb : el_.links[t]) push(nb, p);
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
        patches_.push_back(Patch{.normal = normalize(el_.normal[scan]), .seed = static_cast<uint32_t>(scan)});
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
        if (label_[t] != p || el_.touches_boundary[t] || tag_[t] != kNone) continue;
        const double e = distortion(static_cast<uint32_t>(t), p);
        if (e > worst_e) {
          worst_e = e;
          worst = static_cast<uint32_t>(t);
        }
      }
      if (worst == kNone || worst_e <= 0) continue;
      label_[worst] = static_cast<uint32_t>(patches_.size());
      patches_.push_back(Patch{.normal = normalize(el_.normal[worst])});
      return true;
    }
    return false;
  }

  const Elements& el_;
  const SvsaOptions& options_;
  std::vector<Patch> patches_;
  std::vector<uint32_t> label_, tag_;
};

}  // namespace

SvsaResult runSvsa(const Model& model, const MeshTopology& topology, const SvsaRegion& region,
                   const SvsaOptions& options, const std::vector<uint32_t>& initial_seeds,
                   bool insert, bool record_tags) {
  const Elements fine = triangleElements(model, topology, region);
  const size_t n = fine.size();
  if (options.coarse_triangles == 0 || n < options.coarse_triangles || options.coarse_elements == 0 ||
      !initial_seeds.empty()) {
    Solver solver(fine, options);
    return solver.run(initial_seeds, insert, record_tags);
  }
  // D-exo-16: a large region is partitioned on clusters of its triangles first (seeding,
  // attachment, flooding, insertion and fitting as on triangles, with exact cluster distortions),
  // then refined on its triangles from that partition.
  uint32_t count = 0;
  const std::vector<uint32_t> cluster = growClusters(fine, (n + options.coarse_elements - 1) / options.coarse_elements, &count);
  const Elements coarse = clusterElements(fine, cluster, count);
  Solver coarse_solver(coarse, options);
  const SvsaResult first = coarse_solver.run({}, insert, false);
  std::vector<uint32_t> label(n);
  for (size_t t = 0; t < n; ++t) label[t] = first.label[cluster[t]];
  std::vector<int> priors;
  for (const auto& p : first.patches) priors.push_back(p.prior);
  Solver solver(fine, options);
  SvsaResult result = solver.runFrom(std::move(label), priors, record_tags);
  result.iterations += first.iterations;
  result.insertions = first.insertions;
  return result;
}

}  // namespace bwthumb::engine::exo
