// SPDX-License-Identifier: GPL-3.0-or-later
// The exoskeleton network: parts (§4.1), select and propagate (§4.2), S-VSA per part with the
// priors its processed neighbours left on its boundary (§4.3), merging (Algorithm 1 lines 13-14)
// and the curves (§5.2).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <queue>
#include <set>
#include <tuple>

#include "curves_internal.h"

namespace bwthumb::engine::exo {
namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

struct UnionFind {
  std::vector<uint32_t> parent;
  explicit UnionFind(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0u); }
  uint32_t find(uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
};

struct MergeStats {
  Vec3 s;         // Σ A_t N_t
  double a = 0;   // Σ A_t
};

// Plain L2,1 error of a patch with the optimal proxy: Σ A_t |N_t - N|² = 2A - 2|Σ A_t N_t|.
double l21(const MergeStats& m) { return std::max(0.0, 2.0 * m.a - 2.0 * length(m.s)); }

// Greedy merging of adjacent patches of one part (§4.3 "Further considerations"): the pair whose
// union raises the plain L2,1 error the least per union area first, while that rise is below
// merge_error or while more than `target` patches are alive (target 0: no budget). Relabels
// `label` (per Model triangle) on the listed triangles; returns the merges.
uint32_t greedyMerge(const MeshTopology& topo, const std::vector<uint32_t>& triangles,
                     const std::vector<uint32_t>& triangle_part, std::vector<uint32_t>* label,
                     std::vector<MergeStats>* stats, size_t live, size_t target,
                     double merge_error) {
  const size_t np = stats->size();
  std::vector<std::set<uint32_t>> adj(np);
  for (uint32_t t : triangles)
    for (uint32_t nb : topo.neighbour[t]) {
      if (nb == kNone || triangle_part[nb] != triangle_part[t]) continue;
      const uint32_t a = (*label)[t], b = (*label)[nb];
      if (a != b && a != kNone && b != kNone) {
        adj[a].insert(b);
        adj[b].insert(a);
      }
    }
  UnionFind uf(np);
  std::vector<uint32_t> version(np, 0);
  using Item = std::tuple<double, uint32_t, uint32_t, uint32_t, uint32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  auto cost = [&](uint32_t i, uint32_t j) {
    const MergeStats &x = (*stats)[i], &y = (*stats)[j];
    MergeStats u{x.s + y.s, x.a + y.a};
    return u.a > 0 ? (l21(u) - l21(x) - l21(y)) / u.a : 0.0;
  };
  for (uint32_t i = 0; i < np; ++i)
    for (uint32_t j : adj[i])
      if (i < j) queue.emplace(cost(i, j), i, j, 0u, 0u);
  uint32_t merges = 0;
  while (!queue.empty()) {
    const auto [c, i, j, vi, vj] = queue.top();
    queue.pop();
    if (uf.find(i) != i || uf.find(j) != j || version[i] != vi || version[j] != vj) continue;
    if (c > merge_error && (target == 0 || live <= target)) break;
    // Merge the smaller adjacency into the larger.
    uint32_t keep = i, gone = j;
    if (adj[keep].size() < adj[gone].size()) std::swap(keep, gone);
    uf.parent[gone] = keep;
    (*stats)[keep].s += (*stats)[gone].s;
    (*stats)[keep].a += (*stats)[gone].a;
    for (uint32_t q : adj[gone]) {
      adj[q].erase(gone);
      if (q != keep) {
        adj[q].insert(keep);
        adj[keep].insert(q);
      }
    }
    adj[keep].erase(gone);
    adj[gone].clear();
    ++version[keep];
    --live;
    ++merges;
    for (uint32_t q : adj[keep]) {
      const uint32_t a = std::min(keep, q), b = std::max(keep, q);
      queue.emplace(cost(a, b), a, b, version[a], version[b]);
    }
  }
  for (uint32_t t : triangles)
    if ((*label)[t] != kNone) (*label)[t] = uf.find((*label)[t]);
  return merges;
}

uint64_t edgeKey(uint32_t a, uint32_t b) {
  if (a > b) std::swap(a, b);
  return (uint64_t{a} << 32) | b;
}

// Processing order of §4.2 over the part graph, per connected piece of it.
std::vector<uint32_t> processingOrder(const std::vector<PartInfo>& parts, Order order) {
  const size_t np = parts.size();
  std::vector<uint32_t> result;
  std::vector<uint8_t> seen(np, 0);
  std::vector<uint32_t> piece(np, kNone);
  std::vector<std::vector<uint32_t>> pieces;
  for (uint32_t p = 0; p < np; ++p) {
    if (piece[p] != kNone) continue;
    pieces.emplace_back();
    std::vector<uint32_t> stack{p};
    piece[p] = static_cast<uint32_t>(pieces.size() - 1);
    while (!stack.empty()) {
      const uint32_t q = stack.back();
      stack.pop_back();
      pieces.back().push_back(q);
      for (uint32_t r : parts[q].neighbours)
        if (piece[r] == kNone) {
          piece[r] = piece[p];
          stack.push_back(r);
        }
    }
    std::sort(pieces.back().begin(), pieces.back().end());
  }
  auto bfs = [&](std::vector<uint32_t> roots) {
    std::queue<uint32_t> queue;
    for (uint32_t r : roots)
      if (!seen[r]) {
        seen[r] = 1;
        queue.push(r);
      }
    while (!queue.empty()) {
      const uint32_t q = queue.front();
      queue.pop();
      result.push_back(q);
      for (uint32_t r : parts[q].neighbours)
        if (!seen[r]) {
          seen[r] = 1;
          queue.push(r);
        }
    }
  };
  auto hops = [&](uint32_t root) {  // eccentricity of root within its piece
    std::map<uint32_t, uint32_t> dist{{root, 0}};
    std::queue<uint32_t> queue;
    queue.push(root);
    uint32_t worst = 0;
    while (!queue.empty()) {
      const uint32_t q = queue.front();
      queue.pop();
      worst = std::max(worst, dist[q]);
      for (uint32_t r : parts[q].neighbours)
        if (dist.emplace(r, dist[q] + 1).second) queue.push(r);
    }
    return worst;
  };
  for (const auto& members : pieces) {
    std::vector<uint32_t> roots;
    if (order == Order::kExtremities) {
      // D-exo-3: extremities are the parts with at most one neighbour; a piece without any (a
      // cube's faces) starts at its smallest-degree, then smallest part.
      for (uint32_t p : members)
        if (parts[p].neighbours.size() <= 1) roots.push_back(p);
      if (roots.empty()) {
        uint32_t best = members[0];
        for (uint32_t p : members)
          if (std::make_tuple(parts[p].neighbours.size(), parts[p].area) <
              std::make_tuple(parts[best].neighbours.size(), parts[best].area))
            best = p;
        roots.push_back(best);
      }
    } else {
      // The core: the part of least eccentricity, the largest among those (pieces of up to 256
      // parts are searched exhaustively, larger ones take the largest part).
      uint32_t best = members[0];
      if (members.size() <= 256) {
        uint32_t best_e = hops(best);
        for (uint32_t p : members) {
          const uint32_t e = hops(p);
          if (e < best_e || (e == best_e && parts[p].area > parts[best].area)) {
            best = p;
            best_e = e;
          }
        }
      } else {
        for (uint32_t p : members)
          if (parts[p].area > parts[best].area) best = p;
      }
      roots.push_back(best);
    }
    bfs(roots);
  }
  return result;
}

// The vertex of the region farthest (edge-length Dijkstra) from `sources`.
uint32_t farthestVertex(const Model& model, const std::vector<uint32_t>& triangles,
                        const std::vector<uint32_t>& vertices, const std::vector<uint32_t>& sources) {
  auto local = [&](uint32_t v) {
    return static_cast<uint32_t>(std::lower_bound(vertices.begin(), vertices.end(), v) - vertices.begin());
  };
  std::vector<std::vector<std::pair<uint32_t, double>>> adj(vertices.size());
  for (uint32_t t : triangles) {
    const auto& tri = model.triangles[t];
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = local(tri[k]), b = local(tri[(k + 1) % 3]);
      const double len = length(model.vertices[tri[k]].toDouble() - model.vertices[tri[(k + 1) % 3]].toDouble());
      adj[a].emplace_back(b, len);
      adj[b].emplace_back(a, len);
    }
  }
  std::vector<double> dist(vertices.size(), 1e300);
  using Item = std::pair<double, uint32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  for (uint32_t s : sources) {
    dist[local(s)] = 0;
    queue.emplace(0.0, local(s));
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[v]) continue;
    for (const auto& [w, len] : adj[v])
      if (d + len < dist[w]) {
        dist[w] = d + len;
        queue.emplace(dist[w], w);
      }
  }
  uint32_t best = kNone;
  double best_d = 0;
  for (uint32_t v = 0; v < vertices.size(); ++v)
    if (dist[v] < 1e300 && dist[v] > best_d) {
      best_d = dist[v];
      best = vertices[v];
    }
  return best;
}

// D-exo-17: how much a curve matters to the abstraction (the drawing's ranking without the view,
// D-exo-9): its length, its mean dihedral angle, perceptual curves twice.
double curveImportance(const Curve& c) {
  return c.length * (0.5 + c.sharpness) * (c.type == CurveType::kPerceptual ? 2.0 : 1.0);
}

// Applies unions of patches (and of parts) to `net`: every triangle takes its patch's root and the
// root of its part; patch ids are compacted in order of first appearance over the triangles, part
// ids in ascending order of their root; patch normals, areas and distortions and part areas and
// neighbours are recomputed. A patch's other fields are its root's; a part's order is the least
// of its members', its priors their sum.
void applyUnions(Network* net, const MeshTopology& topo, UnionFind& patch_uf, UnionFind& part_uf) {
  const size_t n = net->triangle_patch.size();
  std::vector<uint32_t> part_id(net->parts.size(), kNone);
  std::vector<PartInfo> parts;
  for (uint32_t p = 0; p < net->parts.size(); ++p) {
    const uint32_t root = part_uf.find(p);
    if (root != p) continue;
    part_id[p] = static_cast<uint32_t>(parts.size());
    PartInfo info = net->parts[p];
    info.area = 0;
    info.priors = 0;
    info.neighbours.clear();
    parts.push_back(info);
  }
  for (uint32_t p = 0; p < net->parts.size(); ++p) {
    PartInfo& info = parts[part_id[part_uf.find(p)]];
    info.order = std::min(info.order, net->parts[p].order);
    info.priors += net->parts[p].priors;
  }
  std::vector<MergeStats> stats(net->patches.size());
  std::vector<uint32_t> renumber(net->patches.size(), kNone);
  std::vector<PatchInfo> patches;
  for (uint32_t t = 0; t < n; ++t) {
    net->triangle_part[t] = part_id[part_uf.find(net->triangle_part[t])];
    const uint32_t root = patch_uf.find(net->triangle_patch[t]);
    if (renumber[root] == kNone) {
      renumber[root] = static_cast<uint32_t>(patches.size());
      PatchInfo info = net->patches[root];
      info.part = net->triangle_part[t];
      patches.push_back(info);
    }
    const uint32_t p = renumber[root];
    net->triangle_patch[t] = p;
    stats[p].s += topo.normal[t] * topo.area[t];
    stats[p].a += topo.area[t];
    parts[net->triangle_part[t]].area += topo.area[t];
  }
  for (size_t p = 0; p < patches.size(); ++p) {
    patches[p].normal = normalize(stats[p].s);
    patches[p].area = stats[p].a;
    patches[p].distortion = l21(stats[p]);
  }
  std::vector<std::set<uint32_t>> neighbours(parts.size());
  for (uint32_t t = 0; t < n; ++t)
    for (uint32_t nb : topo.neighbour[t])
      if (nb != kNone && net->triangle_part[nb] != net->triangle_part[t])
        neighbours[net->triangle_part[t]].insert(net->triangle_part[nb]);
  for (size_t p = 0; p < parts.size(); ++p) parts[p].neighbours.assign(neighbours[p].begin(), neighbours[p].end());
  net->patches = std::move(patches);
  net->parts = std::move(parts);
}

void unite(UnionFind& uf, uint32_t a, uint32_t b) {
  a = uf.find(a);
  b = uf.find(b);
  if (a != b) uf.parent[std::max(a, b)] = std::min(a, b);
}

// Vertices on an open or non-manifold edge: the mesh's own boundary, part of ∂R (Eq. 1) whether
// the budget keeps its curve or not (D-exo-11, D-exo-18).
std::vector<uint8_t> meshBoundaryVertices(const Model& model, const MeshTopology& topo) {
  std::vector<uint8_t> on(model.vertices.size(), 0);
  for (uint32_t t = 0; t < model.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      if (topo.neighbour[t][k] == kNone && model.triangles[t][k] != model.triangles[t][(k + 1) % 3]) {
        on[model.triangles[t][k]] = 1;
        on[model.triangles[t][(k + 1) % 3]] = 1;
      }
  return on;
}

// D-exo-18: while a normal-based curve ends at a vertex on no perceptual curve, the least important
// normal-based curve ending there is removed by merging its two patches (of one part). One merge per
// patch and round (a junction whose patches changed is looked at again next round). Returns the
// number of merges.
constexpr int kMaxJoinRounds = 64;
uint32_t joinFragments(Network* net, const Model& model, const MeshTopology& topo, const Deadline& deadline) {
  uint32_t merges = 0;
  for (int round = 0; round < kMaxJoinRounds && !deadline.expired(); ++round) {
    const std::vector<Curve> curves =
        extractCurves(model, topo, net->triangle_part, net->triangle_patch, 0.0, /*fit=*/false);
    std::vector<uint8_t> on_perceptual = meshBoundaryVertices(model, topo);
    for (const Curve& c : curves)
      if (c.type == CurveType::kPerceptual)
        for (uint32_t v : c.vertices) on_perceptual[v] = 1;
    std::map<uint32_t, std::vector<uint32_t>> ends;  // vertex -> normal-based curves ending there
    for (uint32_t i = 0; i < curves.size(); ++i) {
      const Curve& c = curves[i];
      if (c.type != CurveType::kNormalBased || c.closed) continue;
      for (uint32_t v : {c.vertices.front(), c.vertices.back()})
        if (!on_perceptual[v]) ends[v].push_back(i);
    }
    if (ends.empty()) break;
    std::vector<std::tuple<double, uint32_t, uint32_t>> junctions;  // (importance, vertex, curve)
    for (const auto& [v, list] : ends) {
      uint32_t best = list.front();
      for (uint32_t i : list)
        if (curveImportance(curves[i]) < curveImportance(curves[best])) best = i;
      junctions.emplace_back(curveImportance(curves[best]), v, best);
    }
    std::sort(junctions.begin(), junctions.end());
    UnionFind patch_uf(net->patches.size()), part_uf(net->parts.size());
    std::vector<uint8_t> touched(net->patches.size(), 0);
    uint32_t round_merges = 0;
    for (const auto& [importance, v, best] : junctions) {
      bool stale = false;
      for (uint32_t i : ends[v])
        for (uint32_t p : curves[i].patches) stale = stale || p == kNone || touched[p];
      if (stale) continue;
      const auto [p, q] = curves[best].patches;
      unite(patch_uf, p, q);
      for (uint32_t i : ends[v])
        for (uint32_t r : curves[i].patches) touched[r] = 1;
      ++round_merges;
    }
    if (round_merges == 0) break;
    merges += round_merges;
    applyUnions(net, topo, patch_uf, part_uf);
  }
  return merges;
}

// D-exo-17: a curve's score is its importance times kComponentDecay^rank, its rank among the
// curves of its component by importance: a large component (a cloth, a base) cannot take the whole
// budget from the others, and within one component the order is the plain importance.
constexpr double kComponentDecay = 0.8;
std::vector<double> curveScores(const std::vector<Curve>& curves) {
  std::vector<double> importance(curves.size());
  std::map<uint32_t, std::vector<uint32_t>> by_component;
  for (uint32_t i = 0; i < curves.size(); ++i) {
    importance[i] = curveImportance(curves[i]);
    by_component[curves[i].component].push_back(i);
  }
  std::vector<double> score(curves.size());
  for (auto& [component, list] : by_component) {
    std::stable_sort(list.begin(), list.end(), [&](uint32_t a, uint32_t b) { return importance[a] > importance[b]; });
    double decay = 1.0;
    for (uint32_t i : list) {
      score[i] = importance[i] * decay;
      decay *= kComponentDecay;
    }
  }
  return score;
}

// A stroke every span of which lies on the surface's boundary (no merge removes it).
bool onBoundaryOnly(const Curve& c) {
  for (const CurveSpan& s : c.spans)
    if (s.patches[0] != kNone && s.patches[1] != kNone) return false;
  return true;
}

// D-exo-24: the boundary strokes to drop so that `curves` has at most `budget` (lowest score first,
// D-exo-17's scores); false when there are not enough of them. `lost` gets their length.
bool boundaryStrokesToDrop(const std::vector<Curve>& curves, uint32_t budget, std::vector<uint8_t>* drop,
                           double* lost) {
  drop->assign(curves.size(), 0);
  *lost = 0;
  if (curves.size() <= budget) return true;
  const std::vector<double> score = curveScores(curves);
  std::vector<uint32_t> open;
  for (uint32_t i = 0; i < curves.size(); ++i)
    if (onBoundaryOnly(curves[i])) open.push_back(i);
  const size_t excess = curves.size() - budget;
  if (open.size() < excess) return false;
  std::stable_sort(open.begin(), open.end(), [&](uint32_t a, uint32_t b) { return score[a] < score[b]; });
  for (size_t k = 0; k < excess; ++k) {
    (*drop)[open[k]] = 1;
    *lost += curves[open[k]].length;
  }
  return true;
}

void dropBoundaryStrokes(std::vector<Curve>* curves, uint32_t budget) {
  std::vector<uint8_t> drop;
  double lost = 0;
  boundaryStrokesToDrop(*curves, budget, &drop, &lost);
  std::vector<Curve> kept;
  for (uint32_t i = 0; i < curves->size(); ++i)
    if (!drop[i]) kept.push_back(std::move((*curves)[i]));
  *curves = std::move(kept);
}

// D-exo-27: the two sides of a crack drawn once. A stroke lying on the surface's boundary whose
// vertices lie, for at least kTwinShare of them, within `eps` of another boundary stroke at least as
// long (samples at most eps / 2 apart along it) is dropped, shortest first; a dropped stroke is no
// twin for the others.
constexpr double kTwinShare = 0.8;
void dropCrackTwins(std::vector<Curve>* curves, const Model& model, double eps) {
  if (eps <= 0) return;
  auto pos = [&](uint32_t v) { return model.vertices[v].toDouble(); };
  auto cell = [&](const Vec3& p) {
    return std::array<int64_t, 3>{static_cast<int64_t>(std::floor(p.x / eps)), static_cast<int64_t>(std::floor(p.y / eps)),
                                  static_cast<int64_t>(std::floor(p.z / eps))};
  };
  struct Sample {
    Vec3 p;
    uint32_t curve;
  };
  std::map<std::array<int64_t, 3>, std::vector<Sample>> grid;
  std::vector<uint32_t> boundary;
  for (uint32_t i = 0; i < curves->size(); ++i) {
    const Curve& c = (*curves)[i];
    if (!onBoundaryOnly(c)) continue;
    boundary.push_back(i);
    for (size_t k = 0; k + 1 < c.vertices.size(); ++k) {
      const Vec3 a = pos(c.vertices[k]), b = pos(c.vertices[k + 1]);
      const int steps = std::min(4096, static_cast<int>(std::ceil(length(b - a) / (0.5 * eps))));
      for (int s = 0; s < std::max(1, steps); ++s) {
        const Vec3 p = a + (b - a) * (static_cast<double>(s) / std::max(1, steps));
        grid[cell(p)].push_back({p, i});
      }
    }
    if (!c.vertices.empty()) grid[cell(pos(c.vertices.back()))].push_back({pos(c.vertices.back()), i});
  }
  if (boundary.size() < 2) return;
  std::stable_sort(boundary.begin(), boundary.end(),
                   [&](uint32_t a, uint32_t b) { return (*curves)[a].length < (*curves)[b].length; });
  std::vector<uint8_t> drop(curves->size(), 0);
  for (uint32_t i : boundary) {
    const Curve& c = (*curves)[i];
    std::map<uint32_t, uint32_t> hits;  // other stroke -> vertices of c near it
    for (uint32_t v : c.vertices) {
      const Vec3 p = pos(v);
      const auto k = cell(p);
      std::set<uint32_t> near;
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            auto it = grid.find({k[0] + dx, k[1] + dy, k[2] + dz});
            if (it == grid.end()) continue;
            for (const Sample& sample : it->second)
              if (sample.curve != i && !drop[sample.curve] && length(sample.p - p) < eps) near.insert(sample.curve);
          }
      for (uint32_t j : near) ++hits[j];
    }
    for (const auto& [j, n] : hits)
      if (static_cast<double>(n) >= kTwinShare * static_cast<double>(c.vertices.size()) &&
          (*curves)[j].length >= c.length) {
        drop[i] = 1;
        break;
      }
  }
  std::vector<Curve> kept;
  for (uint32_t i = 0; i < curves->size(); ++i)
    if (!drop[i]) kept.push_back(std::move((*curves)[i]));
  *curves = std::move(kept);
}

// One step of the merge hierarchy of D-exo-24: patch `gone` joins `keep` (ids of the network
// before the budget, roots at that step); `sharp` is the sharp length of their shared boundary.
struct MergeStep {
  uint32_t keep, gone;
  double sharp;
};

// D-exo-24: the greedy merge order of §4.3 ("simulate a merging of the two regions and compute the
// resulting average error ... merge the pair with the smallest error") over all adjacent patches of
// the model, across parts, with the sharp length of the shared boundary as the first key: pairs with
// no sharp edge between them (smooth boundaries) by the rise of the plain L2,1 error per union area,
// then the pair sharing the least sharp length. To a single patch per piece.
std::vector<MergeStep> mergeSequence(const Network& net, const MeshTopology& topo, const Model& model,
                                     const std::vector<NetEdge>& edges, double crease_rad) {
  const size_t np = net.patches.size();
  std::vector<MergeStats> stats(np);
  for (uint32_t t = 0; t < net.triangle_patch.size(); ++t) {
    stats[net.triangle_patch[t]].s += topo.normal[t] * topo.area[t];
    stats[net.triangle_patch[t]].a += topo.area[t];
  }
  struct Shared {
    double length = 0, sharp = 0;
  };
  std::vector<std::map<uint32_t, Shared>> adj(np);
  for (const NetEdge& e : edges) {
    if (e.p1 == kNone) continue;
    const double len = length(model.vertices[e.a].toDouble() - model.vertices[e.b].toDouble());
    const double sharp = e.angle > crease_rad ? len : 0.0;
    for (auto [p, q] : {std::pair{e.p0, e.p1}, std::pair{e.p1, e.p0}}) {
      Shared& s = adj[p][q];
      s.length += len;
      s.sharp += sharp;
    }
  }
  std::vector<uint32_t> version(np, 0);
  std::vector<uint8_t> alive(np, 1);
  using Item = std::tuple<double, double, uint32_t, uint32_t, uint32_t, uint32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  auto push = [&](uint32_t i, uint32_t j) {
    const MergeStats &x = stats[i], &y = stats[j];
    const MergeStats u{x.s + y.s, x.a + y.a};
    const double rise = u.a > 0 ? (l21(u) - l21(x) - l21(y)) / u.a : 0.0;
    const uint32_t a = std::min(i, j), b = std::max(i, j);
    queue.emplace(adj[a].at(b).sharp, rise, a, b, version[a], version[b]);
  };
  for (uint32_t p = 0; p < np; ++p)
    for (const auto& entry : adj[p])
      if (p < entry.first) push(p, entry.first);
  std::vector<MergeStep> steps;
  while (!queue.empty()) {
    const auto [sharp, rise, i, j, vi, vj] = queue.top();
    queue.pop();
    if (!alive[i] || !alive[j] || version[i] != vi || version[j] != vj) continue;
    uint32_t keep = i, gone = j;
    if (adj[keep].size() < adj[gone].size()) std::swap(keep, gone);
    steps.push_back({keep, gone, sharp});
    alive[gone] = 0;
    stats[keep].s += stats[gone].s;
    stats[keep].a += stats[gone].a;
    adj[keep].erase(gone);
    for (const auto& [r, shared] : adj[gone]) {
      if (r == keep) continue;
      adj[r].erase(gone);
      Shared& s = adj[keep][r];
      s.length += shared.length;
      s.sharp += shared.sharp;
      adj[r][keep] = s;
    }
    adj[gone].clear();
    ++version[keep];
    for (const auto& entry : adj[keep]) push(keep, entry.first);
  }
  return steps;
}

// D-exo-24: the network's scale. The merge hierarchy (mergeSequence) is cut after the fewest steps
// that bring the strokes (D-exo-21) to at most `budget`, smooth boundaries first; when even the
// merges of all smooth boundaries leave too many, the cut lies among the sharp merges, where each
// step loses its shared sharp length and every boundary stroke dropped to fit the budget (lowest
// score first) loses its length: the cut losing the least feature length wins (the smallest
// feasible cut and five more up to the end of the hierarchy are compared). Returns the merges; the
// boundary strokes are dropped after the final extraction (dropBoundaryStrokes).
uint32_t fitCurveBudget(Network* net, const Model& model, const MeshTopology& topo, const NetworkOptions& options,
                        const Deadline& deadline) {
  const uint32_t budget = options.max_curves;
  const std::vector<NetEdge> edges = networkEdges(model, topo, net->triangle_part, net->triangle_patch);
  const double crease = options.parts.crease_angle_deg * 3.14159265358979323846 / 180.0;
  const std::vector<MergeStep> steps = mergeSequence(*net, topo, model, edges, crease);
  const size_t np = net->patches.size(), nparts = net->parts.size();
  std::vector<double> lost_before(steps.size() + 1, 0.0);
  size_t first_sharp = steps.size();
  for (size_t k = 0; k < steps.size(); ++k) {
    lost_before[k + 1] = lost_before[k] + steps[k].sharp;
    if (steps[k].sharp > 0 && first_sharp == steps.size()) first_sharp = k;
  }
  auto unionsUpTo = [&](size_t k, UnionFind* patch_uf, UnionFind* part_uf) {
    for (size_t i = 0; i < k; ++i) {
      unite(*patch_uf, steps[i].keep, steps[i].gone);
      unite(*part_uf, net->patches[steps[i].keep].part, net->patches[steps[i].gone].part);
    }
  };
  struct Cut {
    size_t strokes = 0;
    bool feasible = false;  // at most `budget` once boundary strokes are dropped
    double lost = 0;
  };
  std::map<size_t, Cut> cache;
  auto evaluate = [&](size_t k) {
    if (auto it = cache.find(k); it != cache.end()) return it->second;
    UnionFind patch_uf(np), part_uf(nparts);
    unionsUpTo(k, &patch_uf, &part_uf);
    std::vector<uint32_t> patch_root(np), part_root(nparts);
    for (uint32_t p = 0; p < np; ++p) patch_root[p] = patch_uf.find(p);
    for (uint32_t p = 0; p < nparts; ++p) part_root[p] = part_uf.find(p);
    const std::vector<Curve> strokes =
        linkStrokes(model,
                    chainEdges(model, mergedEdges(edges, patch_root, part_root),
                               options.bezier_tolerance * net->diagonal, true),
                    options.stroke_turn_deg);
    Cut cut;
    cut.strokes = strokes.size();
    std::vector<uint8_t> drop;
    double dropped = 0;
    cut.feasible = boundaryStrokesToDrop(strokes, budget, &drop, &dropped);
    cut.lost = lost_before[k] + dropped;
    cache[k] = cut;
    return cut;
  };
  // Smallest k in (lo, hi] with pred(k), pred(hi) true (the counts fall with k).
  auto smallest = [&](size_t lo, size_t hi, auto pred) {
    while (hi - lo > 1 && !deadline.expired()) {
      const size_t mid = lo + (hi - lo) / 2;
      (pred(evaluate(mid)) ? hi : lo) = mid;
    }
    return hi;
  };
  size_t cut = 0;
  net->full_curves = static_cast<uint32_t>(evaluate(0).strokes);
  if (evaluate(0).strokes <= budget) return 0;
  if (evaluate(first_sharp).strokes <= budget) {
    cut = smallest(0, first_sharp, [&](const Cut& c) { return c.strokes <= budget; });
  } else {
    const size_t end = steps.size();
    size_t lo = first_sharp;
    if (!evaluate(end).feasible) lo = end;  // only boundary strokes: none left to drop
    else if (!evaluate(lo).feasible) lo = smallest(lo, end, [](const Cut& c) { return c.feasible; });
    cut = lo;
    for (int i = 1; i <= 5 && !deadline.expired(); ++i) {
      const size_t k = lo + (end - lo) * static_cast<size_t>(i) / 5;
      const Cut c = evaluate(k);
      if (c.feasible && c.lost < cache[cut].lost) cut = k;
    }
  }
  UnionFind patch_uf(np), part_uf(nparts);
  unionsUpTo(cut, &patch_uf, &part_uf);
  applyUnions(net, topo, patch_uf, part_uf);
  return static_cast<uint32_t>(cut);
}

}  // namespace

Result<Network> buildNetwork(const Model& model, const ShapeGraph& /*shapes*/,
                             const std::vector<SharpEdge>& /*sharp_edges*/, const RayScene& scene,
                             const NetworkOptions& options, const Deadline& deadline) {
  if (model.triangles.empty()) return makeError(ErrorCode::kEmptyScene, "the model has no triangles");
  const size_t n = model.triangles.size();
  Network net;
  Aabb box;
  for (const auto& v : model.vertices) box.extend(v.toDouble());
  net.diagonal = box.diagonal();
  auto t0 = Clock::now();
  const MeshTopology topo = buildTopology(model);
  net.timings.push_back({"topology", msSince(t0)});
  t0 = Clock::now();
  auto parts = segmentParts(model, topo, scene, options.parts, deadline);
  if (!parts) return std::move(parts).error();
  net.triangle_part = std::move(parts->triangle_part);
  net.timings.push_back({"parts", msSince(t0)});
  t0 = Clock::now();
  // Part graph.
  const uint32_t np = parts->count;
  net.parts.resize(np);
  std::vector<std::vector<uint32_t>> members(np);
  std::vector<std::set<uint32_t>> neighbours(np);
  for (uint32_t t = 0; t < n; ++t) {
    const uint32_t p = net.triangle_part[t];
    members[p].push_back(t);
    net.parts[p].component = model.triangle_component[t];
    net.parts[p].area += topo.area[t];
    for (uint32_t nb : topo.neighbour[t])
      if (nb != kNone && net.triangle_part[nb] != p) neighbours[p].insert(net.triangle_part[nb]);
  }
  for (uint32_t p = 0; p < np; ++p) net.parts[p].neighbours.assign(neighbours[p].begin(), neighbours[p].end());
  const std::vector<uint32_t> order = processingOrder(net.parts, options.order);
  // Select and propagate.
  net.triangle_patch.assign(n, kNone);
  std::vector<uint8_t> processed(np, 0);
  double fields_ms = 0, svsa_ms = 0;
  for (uint32_t rank = 0; rank < order.size(); ++rank) {
    if (deadline.expired()) return makeError(ErrorCode::kDeadlineExceeded, "deadline exceeded");
    const uint32_t part = order[rank];
    net.parts[part].order = rank;
    auto tf = Clock::now();
    SvsaRegion region;
    region.triangles = members[part];
    region.vertices = regionVertices(model, region.triangles);
    // ∂R and the prior arcs: runs of boundary edges whose far side lies in one processed patch.
    std::map<uint32_t, std::vector<std::array<uint32_t, 2>>> by_source;
    for (uint32_t t : region.triangles) {
      const auto& tri = model.triangles[t];
      for (int k = 0; k < 3; ++k) {
        const uint32_t nb = topo.neighbour[t][k];
        if (nb != kNone && net.triangle_part[nb] == part) continue;
        const uint32_t a = tri[k], b = tri[(k + 1) % 3];
        if (a == b) continue;
        region.boundary.push_back(a);
        region.boundary.push_back(b);
        if (nb != kNone && processed[net.triangle_part[nb]])
          by_source[net.triangle_patch[nb]].push_back({a, b});
      }
    }
    std::sort(region.boundary.begin(), region.boundary.end());
    region.boundary.erase(std::unique(region.boundary.begin(), region.boundary.end()), region.boundary.end());
    std::vector<std::vector<uint32_t>> ones;
    for (auto& [source, edges] : by_source) {
      // Connected runs: union-find over the edges' vertices.
      std::map<uint32_t, uint32_t> id;
      for (const auto& e : edges) {
        id.emplace(e[0], static_cast<uint32_t>(id.size()));
        id.emplace(e[1], static_cast<uint32_t>(id.size()));
      }
      UnionFind uf(id.size());
      for (const auto& e : edges) uf.parent[uf.find(id[e[0]])] = uf.find(id[e[1]]);
      std::map<uint32_t, size_t> arc_of_root;
      const size_t first = region.priors.size();
      for (const auto& e : edges) {
        const uint32_t root = uf.find(id[e[0]]);
        auto [it, fresh] = arc_of_root.emplace(root, region.priors.size());
        if (fresh) {
          region.priors.emplace_back();
          ones.emplace_back();
        }
        region.priors[it->second].edges.push_back(e);
        ones[it->second].push_back(e[0]);
        ones[it->second].push_back(e[1]);
      }
      for (size_t i = first; i < ones.size(); ++i) {
        std::sort(ones[i].begin(), ones[i].end());
        ones[i].erase(std::unique(ones[i].begin(), ones[i].end()), ones[i].end());
      }
    }
    // D-exo-10: arcs shorter than min_prior_share of ∂R are not priors (their edges stay h = 0
    // sinks), and at most max_priors of the longest are kept: a neighbour's small patches would
    // otherwise each force a patch here.
    {
      auto arcLength = [&](const Prior& prior) {
        double len = 0;
        for (const auto& e : prior.edges) len += length(model.vertices[e[0]].toDouble() - model.vertices[e[1]].toDouble());
        return len;
      };
      double boundary_length = 0;
      for (uint32_t t : region.triangles)
        for (int k = 0; k < 3; ++k) {
          const uint32_t nb = topo.neighbour[t][k];
          if (nb != kNone && net.triangle_part[nb] == part) continue;
          const auto& tri = model.triangles[t];
          boundary_length += length(model.vertices[tri[k]].toDouble() - model.vertices[tri[(k + 1) % 3]].toDouble());
        }
      std::vector<std::pair<double, size_t>> by_length;
      for (size_t i = 0; i < region.priors.size(); ++i) by_length.emplace_back(arcLength(region.priors[i]), i);
      std::stable_sort(by_length.begin(), by_length.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
      std::vector<size_t> keep;
      for (const auto& [len, i] : by_length)
        if (len >= options.min_prior_share * boundary_length && keep.size() < options.max_priors) keep.push_back(i);
      std::sort(keep.begin(), keep.end());
      std::vector<Prior> priors;
      std::vector<std::vector<uint32_t>> kept_ones;
      for (size_t i : keep) {
        priors.push_back(std::move(region.priors[i]));
        kept_ones.push_back(std::move(ones[i]));
      }
      region.priors = std::move(priors);
      ones = std::move(kept_ones);
    }
    net.parts[part].priors = static_cast<uint32_t>(region.priors.size());
    std::vector<uint32_t> dirichlet = region.boundary;
    // D-exo-3: one prior covering all of ∂R (an extremity reached last) would give h = 1
    // everywhere under Eq. 1; h = 0 is pinned at the vertex geodesically farthest from it.
    if (ones.size() == 1 && ones[0].size() == region.boundary.size()) {
      const uint32_t far = farthestVertex(model, region.triangles, region.vertices, ones[0]);
      if (far != kNone && !std::binary_search(ones[0].begin(), ones[0].end(), far)) dirichlet.push_back(far);
    }
    region.fields = harmonicFields(model, region.triangles, region.vertices, dirichlet, ones);
    fields_ms += msSince(tf);
    tf = Clock::now();
    SvsaResult svsa = runSvsa(model, topo, region, options.svsa);
    net.svsa_iterations += svsa.iterations;
    // Over-segmentation merging inside the region, then global patch ids.
    const uint32_t base = static_cast<uint32_t>(net.patches.size());
    std::vector<MergeStats> stats(svsa.patches.size());
    for (size_t i = 0; i < region.triangles.size(); ++i) {
      const uint32_t t = region.triangles[i];
      net.triangle_patch[t] = svsa.label[i];
      stats[svsa.label[i]].s += topo.normal[t] * topo.area[t];
      stats[svsa.label[i]].a += topo.area[t];
    }
    net.merges += greedyMerge(topo, region.triangles, net.triangle_part, &net.triangle_patch, &stats,
                              svsa.patches.size(), 0, options.svsa.merge_error);
    std::map<uint32_t, uint32_t> renumber;
    for (uint32_t t : region.triangles) {
      auto [it, fresh] = renumber.emplace(net.triangle_patch[t], base + static_cast<uint32_t>(renumber.size()));
      if (fresh) {
        const SvsaPatch& sp = svsa.patches[net.triangle_patch[t]];
        net.patches.push_back(PatchInfo{.part = part, .normal = sp.normal, .prior = sp.prior});
      }
      net.triangle_patch[t] = it->second;
    }
    processed[part] = 1;
    svsa_ms += msSince(tf);
  }
  net.timings.push_back({"harmonic", fields_ms});
  net.timings.push_back({"svsa", svsa_ms});
  // Patch budget over the whole model.
  t0 = Clock::now();
  {
    std::vector<MergeStats> stats(net.patches.size());
    for (uint32_t t = 0; t < n; ++t) {
      stats[net.triangle_patch[t]].s += topo.normal[t] * topo.area[t];
      stats[net.triangle_patch[t]].a += topo.area[t];
    }
    if (options.patch_budget > 0 && net.patches.size() > options.patch_budget) {
      std::vector<uint32_t> all(n);
      std::iota(all.begin(), all.end(), 0u);
      net.merges += greedyMerge(topo, all, net.triangle_part, &net.triangle_patch, &stats,
                                net.patches.size(), options.patch_budget, -1.0);
    }
    // Compact the ids; patch normals and areas from the statistics.
    std::vector<uint32_t> renumber(net.patches.size(), kNone);
    std::vector<PatchInfo> patches;
    for (uint32_t t = 0; t < n; ++t) {
      uint32_t& p = net.triangle_patch[t];
      if (renumber[p] == kNone) {
        renumber[p] = static_cast<uint32_t>(patches.size());
        PatchInfo info = net.patches[p];
        info.normal = normalize(stats[p].s);
        info.area = stats[p].a;
        info.distortion = l21(stats[p]);
        patches.push_back(info);
      }
      p = renumber[p];
    }
    net.patches = std::move(patches);
  }
  net.timings.push_back({"merge", msSince(t0)});
  // The network's scale (D-exo-17) and its continuity (D-exo-18): fragments are joined before the
  // budget (so that it counts the curves that stay) and after it (merged parts leave their
  // curves' ends inside the union).
  t0 = Clock::now();
  if (options.join_fragments) net.merges += joinFragments(&net, model, topo, deadline);
  if (options.max_curves > 0) {
    net.merges += fitCurveBudget(&net, model, topo, options, deadline);
    if (options.join_fragments) net.merges += joinFragments(&net, model, topo, deadline);
  }
  if (deadline.expired()) return makeError(ErrorCode::kDeadlineExceeded, "deadline exceeded");
  net.timings.push_back({"scale", msSince(t0)});
  t0 = Clock::now();
  net.curves = extractCurves(model, topo, net.triangle_part, net.triangle_patch,
                             options.bezier_tolerance * net.diagonal);
  net.curves = linkStrokes(model, std::move(net.curves), options.stroke_turn_deg);
  dropCrackTwins(&net.curves, model, options.crack_twin_distance * net.diagonal);
  if (options.max_curves > 0) dropBoundaryStrokes(&net.curves, options.max_curves);
  net.curve_budget = options.max_curves;
  if (options.max_curves == 0) net.full_curves = static_cast<uint32_t>(net.curves.size());
  net.timings.push_back({"curves", msSince(t0)});
  return net;
}

NetworkMeasures measureNetwork(const Network& network, const Model& model,
                               const std::vector<SharpEdge>& sharp_edges) {
  NetworkMeasures m;
  m.curves = static_cast<uint32_t>(network.curves.size());
  std::map<uint32_t, std::vector<size_t>> perceptual_at;  // vertex -> perceptual curves through it
  std::set<uint32_t> curve_vertices;
  std::set<uint64_t> curve_edges;
  for (size_t c = 0; c < network.curves.size(); ++c) {
    const Curve& curve = network.curves[c];
    (curve.type == CurveType::kPerceptual ? m.perceptual : m.normal_based) += 1;
    for (size_t i = 0; i < curve.vertices.size(); ++i) {
      curve_vertices.insert(curve.vertices[i]);
      if (i > 0) curve_edges.insert(edgeKey(curve.vertices[i - 1], curve.vertices[i]));
      if (curve.type == CurveType::kPerceptual) perceptual_at[curve.vertices[i]].push_back(c);
    }
  }
  auto pos = [&](uint32_t v) { return model.vertices[v].toDouble(); };
  const std::vector<uint8_t> on_boundary = meshBoundaryVertices(model, buildTopology(model));
  for (const Curve& curve : network.curves) m.chains += static_cast<uint32_t>(std::max<size_t>(1, curve.spans.size()));
  // Unit tangent of a curve's fitted Bézier at its k-th vertex (chord-length parameter within the
  // piece covering it); the polyline chord when there is no fit.
  auto tangentAt = [&](const Curve& c, size_t k) {
    for (const BezierPiece& piece : c.beziers) {
      if (k < piece.first_sample || k > piece.last_sample) continue;
      double total = 0, upto = 0;
      for (size_t i = piece.first_sample; i < piece.last_sample; ++i) {
        const double len = length(pos(c.vertices[i + 1]) - pos(c.vertices[i]));
        total += len;
        if (i < k) upto += len;
      }
      const double t = total > 0 ? upto / total : 0.0, u = 1 - t;
      const auto& p = piece.curve.p;
      const Vec3 d = (p[1] - p[0]) * (3 * u * u) + (p[2] - p[1]) * (6 * u * t) + (p[3] - p[2]) * (3 * t * t);
      if (length(d) > 1e-12) return normalize(d);
      return normalize(p[3] - p[0]);
    }
    const size_t a = k > 0 ? k - 1 : k, b = k + 1 < c.vertices.size() ? k + 1 : k;
    return normalize(pos(c.vertices[b]) - pos(c.vertices[a]));
  };
  auto degrees = [](const Vec3& a, const Vec3& b) {
    return std::acos(std::clamp(std::abs(dot(a, b)), 0.0, 1.0)) * 180.0 / 3.14159265358979323846;
  };
  for (const Curve& curve : network.curves) {
    if (curve.type != CurveType::kNormalBased) continue;
    const size_t nv = curve.vertices.size();
    // The meetings: the ends of an open curve and the junctions between its spans.
    std::vector<size_t> meets;
    if (!curve.closed) meets = {0, nv - 1};
    for (size_t s = 1; s < curve.spans.size(); ++s) meets.push_back(curve.spans[s].first_vertex);
    for (size_t k : meets) {
      const uint32_t v = curve.vertices[k];
      const bool end = !curve.closed && (k == 0 || k == nv - 1);
      if (end) ++m.normal_ends;
      auto it = perceptual_at.find(v);
      if (it == perceptual_at.end()) {
        if (end && !on_boundary[v]) ++m.fragmented_ends;  // an end on the mesh boundary meets ∂R
        continue;
      }
      // The perceptual curve the meeting lies inside (a closed one, or away from its ends).
      const Curve* inside = nullptr;
      size_t j = 0;
      for (size_t pc : it->second) {
        const Curve& p = network.curves[pc];
        size_t i = 0;
        while (i < p.vertices.size() && p.vertices[i] != v) ++i;
        if (p.closed || (i > 0 && i + 1 < p.vertices.size())) {
          inside = &p;
          j = i;
          break;
        }
      }
      if (inside == nullptr) {
        ++m.corner_meetings;
        continue;
      }
      const Curve& p = *inside;
      m.crossing_deg.push_back(degrees(tangentAt(p, j), tangentAt(curve, k)));
      // The polyline measure: the perceptual curve over one edge each side, the normal-based one
      // over two edges away from the meeting.
      const uint32_t a = p.vertices[j > 0 ? j - 1 : j], b = p.vertices[j + 1 < p.vertices.size() ? j + 1 : j];
      const uint32_t w = k == 0 ? curve.vertices[std::min<size_t>(nv - 1, 2)]
                                : curve.vertices[k >= 2 ? k - 2 : 0];
      m.crossing_polyline_deg.push_back(degrees(normalize(pos(b) - pos(a)), normalize(pos(w) - pos(v))));
    }
  }
  // Sharp-edge coverage: an edge counts when it is a curve edge or both its ends are within one
  // edge of a curve vertex.
  std::set<uint32_t> near = curve_vertices;
  for (const auto& tri : model.triangles)
    for (int k = 0; k < 3; ++k)
      if (curve_vertices.count(tri[k])) {
        near.insert(tri[(k + 1) % 3]);
        near.insert(tri[(k + 2) % 3]);
      }
  for (const SharpEdge& e : sharp_edges) {
    if (e.non_manifold) continue;  // D-sharp-2: the §6.1 (manifold) edges only
    const double len = length(pos(e.v0) - pos(e.v1));
    m.sharp_length += len;
    if (curve_edges.count(edgeKey(e.v0, e.v1)) || (near.count(e.v0) && near.count(e.v1)))
      m.sharp_covered += len;
  }
  return m;
}

}  // namespace bwthumb::engine::exo
