// SPDX-License-Identifier: GPL-3.0-or-later
// Perceptual parts (§4.1, D-exo-1): crease-bounded regions of each connected piece, smooth regions
// split further by clusters of the shape diameter function (Embree rays through the RayScene),
// tiny parts merged into their longest-bordering neighbour.
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <queue>
#include <tuple>

#include "bwthumb/styles/exo/network.h"

namespace bwthumb::engine::exo {
namespace {

constexpr double kPi = 3.14159265358979323846;
// At most this many triangles get their own SDF rays; larger regions are sampled with a stride and
// filled from the nearest sampled triangle (D-exo-1: bounds the rays at 250k).
constexpr size_t kMaxSdfTriangles = 10000;
constexpr size_t kMinSdfRegionTriangles = 64;
constexpr double kMinSdfRegionShare = 0.05;

double edgeLength(const Model& model, uint32_t t, int k) {
  const auto& tri = model.triangles[t];
  return length(model.vertices[tri[k]].toDouble() - model.vertices[tri[(k + 1) % 3]].toDouble());
}

// Flood fill over the adjacency, crossing an edge when `joins(t, k, nb)`. Returns the region count.
template <class Joins>
uint32_t floodRegions(const MeshTopology& topo, const std::vector<uint32_t>& triangles,
                      std::vector<uint32_t>* region, uint32_t first, Joins joins) {
  uint32_t next = first;
  std::vector<uint32_t> stack;
  for (uint32_t seed : triangles) {
    if ((*region)[seed] != kNone) continue;
    (*region)[seed] = next;
    stack.push_back(seed);
    while (!stack.empty()) {
      const uint32_t t = stack.back();
      stack.pop_back();
      for (int k = 0; k < 3; ++k) {
        const uint32_t nb = topo.neighbour[t][k];
        if (nb == kNone || (*region)[nb] != kNone || !joins(t, k, nb)) continue;
        (*region)[nb] = next;
        stack.push_back(nb);
      }
    }
    ++next;
  }
  return next - first;
}

// Median hit distance of sdf_rays rays in a cone around the inward normal of each listed triangle.
void shapeDiameter(const Model& model, const MeshTopology& topo, const RayScene& scene,
                   const PartOptions& options, const std::vector<uint32_t>& triangles,
                   std::vector<float>* sdf) {
  const int nr = std::max(1, options.sdf_rays);
  const double half = std::clamp(options.sdf_cone_deg, 1.0, 179.0) * 0.5 * kPi / 180.0;
  std::vector<Vec3> cone(static_cast<size_t>(nr));  // local frame, z = cone axis
  for (int j = 0; j < nr; ++j) {
    const double c = 1.0 - (1.0 - std::cos(half)) * (j + 0.5) / nr;
    const double s = std::sqrt(std::max(0.0, 1 - c * c));
    const double phi = 2.399963229728653 * j;
    cone[static_cast<size_t>(j)] = {s * std::cos(phi), s * std::sin(phi), c};
  }
  std::vector<Ray> rays(triangles.size() * cone.size());
  for (size_t i = 0; i < triangles.size(); ++i) {
    const uint32_t t = triangles[i];
    const auto& tri = model.triangles[t];
    const Vec3 centre = (model.vertices[tri[0]].toDouble() + model.vertices[tri[1]].toDouble() +
                         model.vertices[tri[2]].toDouble()) / 3.0;
    const Vec3 z = -topo.normal[t];
    const Vec3 helper = std::abs(z.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
    const Vec3 x = normalize(cross(helper, z)), y = cross(z, x);
    for (size_t j = 0; j < cone.size(); ++j) {
      const Vec3 d = x * cone[j].x + y * cone[j].y + z * cone[j].z;
      rays[i * cone.size() + j] = Ray{Vec3f::from(centre), Vec3f::from(d), 1e-5f};
    }
  }
  std::vector<RayHit> hits(rays.size());
  scene.intersect(rays, hits);
  std::vector<float> d;
  for (size_t i = 0; i < triangles.size(); ++i) {
    d.clear();
    for (size_t j = 0; j < cone.size(); ++j) {
      const RayHit& h = hits[i * cone.size() + j];
      if (h.hit() && h.triangle != triangles[i] && std::isfinite(h.t)) d.push_back(h.t);
    }
    float value = 0;
    if (!d.empty()) {
      std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
      value = d[d.size() / 2];
    }
    (*sdf)[triangles[i]] = value;
  }
}

// Splits one smooth region by SDF clusters; labels are written to *part from `next` on.
uint32_t splitBySdf(const Model& model, const MeshTopology& topo, const PartOptions& options,
                    const std::vector<uint32_t>& tris, const std::vector<float>& sdf,
                    std::vector<uint32_t>* part, uint32_t next) {
  std::vector<float> sorted;
  sorted.reserve(tris.size());
  for (uint32_t t : tris)
    if (sdf[t] > 0) sorted.push_back(sdf[t]);
  if (sorted.size() < kMinSdfRegionTriangles) return 0;
  std::sort(sorted.begin(), sorted.end());
  const double p10 = sorted[sorted.size() / 10], p90 = sorted[sorted.size() * 9 / 10];
  if (p10 <= 0 || p90 / p10 < options.sdf_split_ratio) return 0;
  const double floor_value = sorted.front();
  auto value = [&](uint32_t t) { return std::log(std::max<double>(sdf[t] > 0 ? sdf[t] : floor_value, 1e-9)); };
  const int k = std::max(2, options.sdf_clusters);
  std::vector<double> centre(static_cast<size_t>(k));
  for (int c = 0; c < k; ++c)
    centre[static_cast<size_t>(c)] = std::log(sorted[std::min(sorted.size() - 1, sorted.size() * (2 * c + 1) / (2 * k))]);
  std::vector<int> label(tris.size(), 0);
  for (int iter = 0; iter < 20; ++iter) {
    std::vector<double> sum(static_cast<size_t>(k), 0.0), cnt(static_cast<size_t>(k), 0.0);
    for (size_t i = 0; i < tris.size(); ++i) {
      const double x = value(tris[i]);
      int best = 0;
      for (int c = 1; c < k; ++c)
        if (std::abs(x - centre[static_cast<size_t>(c)]) < std::abs(x - centre[static_cast<size_t>(best)])) best = c;
      label[i] = best;
      sum[static_cast<size_t>(best)] += x * topo.area[tris[i]];
      cnt[static_cast<size_t>(best)] += topo.area[tris[i]];
    }
    for (int c = 0; c < k; ++c)
      if (cnt[static_cast<size_t>(c)] > 0) centre[static_cast<size_t>(c)] = sum[static_cast<size_t>(c)] / cnt[static_cast<size_t>(c)];
  }
  // Smoothing of the labels: iterated conditional modes on a Potts energy (data term: squared
  // distance to the cluster centre over the region's variance; smoothness: shared edge length
  // over the mean edge length), a cheap stand-in for CGAL's graph cut (D-exo-1).
  double mean = 0, var = 0, edge_sum = 0, edges = 0;
  for (uint32_t t : tris) mean += value(t);
  mean /= static_cast<double>(tris.size());
  for (uint32_t t : tris) var += (value(t) - mean) * (value(t) - mean);
  var = std::max(var / static_cast<double>(tris.size()), 1e-6);
  std::map<uint32_t, uint32_t> local;
  for (size_t i = 0; i < tris.size(); ++i) local.emplace(tris[i], static_cast<uint32_t>(i));
  std::vector<std::array<uint32_t, 3>> lnb(tris.size(), {kNone, kNone, kNone});
  std::vector<std::array<double, 3>> elen(tris.size(), {0, 0, 0});
  for (size_t i = 0; i < tris.size(); ++i)
    for (int s = 0; s < 3; ++s) {
      elen[i][static_cast<size_t>(s)] = edgeLength(model, tris[i], s);
      const uint32_t nb = topo.neighbour[tris[i]][s];
      if (nb == kNone) continue;
      if (auto it = local.find(nb); it != local.end()) lnb[i][static_cast<size_t>(s)] = it->second;
    }
  for (const auto& e : elen) {
    edge_sum += e[0] + e[1] + e[2];
    edges += 3;
  }
  const double mean_edge = std::max(edge_sum / std::max(edges, 1.0), 1e-12);
  constexpr double kSmoothness = 0.5;
  for (int pass = 0; pass < 6; ++pass) {
    bool changed = false;
    for (size_t i = 0; i < tris.size(); ++i) {
      const uint32_t t = tris[i];
      const double x = value(t);
      int best = label[i];
      double best_e = 1e300;
      for (int c = 0; c < k; ++c) {
        double e = (x - centre[static_cast<size_t>(c)]) * (x - centre[static_cast<size_t>(c)]) / var;
        for (size_t s = 0; s < 3; ++s) {
          const uint32_t nb = lnb[i][s];
          if (nb != kNone && label[nb] != c) e += kSmoothness * elen[i][s] / mean_edge;
        }
        if (e < best_e) {
          best_e = e;
          best = c;
        }
      }
      if (best != label[i]) {
        label[i] = best;
        changed = true;
      }
    }
    if (!changed) break;
  }
  for (uint32_t t : tris) (*part)[t] = kNone;
  return floodRegions(topo, tris, part, next, [&](uint32_t t, int s, uint32_t) {
    const uint32_t i = local.at(t), j = lnb[i][static_cast<size_t>(s)];
    return j != kNone && label[i] == label[j];
  });
}

}  // namespace

Result<Parts> segmentParts(const Model& model, const MeshTopology& topo, const RayScene& scene,
                           const PartOptions& options, const Deadline& deadline) {
  const size_t n = model.triangles.size();
  Parts parts;
  parts.triangle_part.assign(n, kNone);
  std::vector<uint32_t> all(n);
  std::iota(all.begin(), all.end(), 0u);
  const double cos_crease = std::cos(std::clamp(options.crease_angle_deg, 0.0, 180.0) * kPi / 180.0);
  const bool creases = options.method == PartMethod::kSharpAndSdf;
  // 1. Crease-bounded regions (components when method is kComponents).
  std::vector<uint32_t> smooth(n, kNone);
  const uint32_t nsmooth = floodRegions(topo, all, &smooth, 0, [&](uint32_t t, int, uint32_t nb) {
    return !creases || dot(topo.normal[t], topo.normal[nb]) >= cos_crease;
  });
  if (deadline.expired()) return makeError(ErrorCode::kDeadlineExceeded, "deadline exceeded");
  std::vector<std::vector<uint32_t>> members(nsmooth);
  for (uint32_t t = 0; t < n; ++t) members[smooth[t]].push_back(t);
  // 2. SDF clusters inside large smooth regions.
  uint32_t next = 0;
  if (creases && !scene.empty() && options.sdf_rays > 0) {
    std::vector<double> component_area(model.components.size(), 0.0);
    for (uint32_t t = 0; t < n; ++t) component_area[model.triangle_component[t]] += topo.area[t];
    std::vector<uint32_t> candidates;
    std::vector<uint8_t> is_candidate(nsmooth, 0);
    size_t candidate_triangles = 0;
    for (uint32_t r = 0; r < nsmooth; ++r) {
      double area = 0;
      for (uint32_t t : members[r]) area += topo.area[t];
      const double comp = component_area[model.triangle_component[members[r][0]]];
      if (members[r].size() >= kMinSdfRegionTriangles && area >= kMinSdfRegionShare * comp) {
        is_candidate[r] = 1;
        candidate_triangles += members[r].size();
      }
    }
    const size_t stride = std::max<size_t>(1, (candidate_triangles + kMaxSdfTriangles - 1) / kMaxSdfTriangles);
    std::vector<uint32_t> sampled;
    for (uint32_t r = 0; r < nsmooth; ++r)
      if (is_candidate[r])
        for (size_t i = 0; i < members[r].size(); i += stride) sampled.push_back(members[r][i]);
    parts.sdf.assign(n, 0.0f);
    shapeDiameter(model, topo, scene, options, sampled, &parts.sdf);
    if (deadline.expired()) return makeError(ErrorCode::kDeadlineExceeded, "deadline exceeded");
    // Fill unsampled triangles from the nearest sampled one (breadth first), then smooth.
    std::vector<uint8_t> known(n, 0);
    std::queue<uint32_t> queue;
    for (uint32_t t : sampled) {
      known[t] = 1;
      queue.push(t);
    }
    while (!queue.empty()) {
      const uint32_t t = queue.front();
      queue.pop();
      for (uint32_t nb : topo.neighbour[t])
        if (nb != kNone && !known[nb] && smooth[nb] == smooth[t]) {
          known[nb] = 1;
          parts.sdf[nb] = parts.sdf[t];
          queue.push(nb);
        }
    }
    for (int pass = 0; pass < options.sdf_smoothing_passes; ++pass) {
      std::vector<float> out = parts.sdf;
      for (uint32_t r = 0; r < nsmooth; ++r) {
        if (!is_candidate[r]) continue;
        for (uint32_t t : members[r]) {
          double s = parts.sdf[t] * topo.area[t], w = topo.area[t];
          for (uint32_t nb : topo.neighbour[t])
            if (nb != kNone && smooth[nb] == r && parts.sdf[nb] > 0) {
              s += parts.sdf[nb] * topo.area[nb];
              w += topo.area[nb];
            }
          if (w > 0 && parts.sdf[t] > 0) out[t] = static_cast<float>(s / w);
        }
      }
      parts.sdf.swap(out);
    }
    for (uint32_t r = 0; r < nsmooth; ++r) {
      uint32_t made = 0;
      if (is_candidate[r]) made = splitBySdf(model, topo, options, members[r], parts.sdf, &parts.triangle_part, next);
      if (made == 0) {
        for (uint32_t t : members[r]) parts.triangle_part[t] = next;
        made = 1;
      }
      next += made;
    }
  } else {
    for (uint32_t t = 0; t < n; ++t) parts.triangle_part[t] = smooth[t];
    next = nsmooth;
  }
  if (deadline.expired()) return makeError(ErrorCode::kDeadlineExceeded, "deadline exceeded");
  // 3. Merge tiny parts into the neighbour with the longest shared boundary, smallest first.
  const uint32_t np = next;
  std::vector<double> area(np, 0.0), component_area(model.components.size(), 0.0), total_area(1, 0.0);
  std::vector<uint32_t> component(np, 0);
  for (uint32_t t = 0; t < n; ++t) {
    area[parts.triangle_part[t]] += topo.area[t];
    component[parts.triangle_part[t]] = model.triangle_component[t];
    component_area[model.triangle_component[t]] += topo.area[t];
    total_area[0] += topo.area[t];
  }
  std::vector<std::map<uint32_t, double>> border(np);
  for (uint32_t t = 0; t < n; ++t)
    for (int k = 0; k < 3; ++k) {
      const uint32_t nb = topo.neighbour[t][k];
      if (nb == kNone) continue;
      const uint32_t a = parts.triangle_part[t], b = parts.triangle_part[nb];
      if (a != b) border[a][b] += edgeLength(model, t, k);
    }
  std::vector<uint32_t> parent(np);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  using Item = std::pair<double, uint32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  for (uint32_t p = 0; p < np; ++p) queue.emplace(area[p], p);
  while (!queue.empty()) {
    const auto [a, p] = queue.top();
    queue.pop();
    if (find(p) != p || a != area[p]) continue;
    const double threshold = std::max(options.min_part_share * component_area[component[p]],
                                      options.min_part_area * total_area[0]);
    if (area[p] >= threshold || border[p].empty()) continue;
    uint32_t best = kNone;
    double best_len = -1;
    for (const auto& [q, len] : border[p])
      if (len > best_len) {
        best_len = len;
        best = q;
      }
    // Merge p into best: move p's borders over.
    parent[p] = best;
    area[best] += area[p];
    for (const auto& [q, len] : border[p]) {
      border[q].erase(p);
      if (q == best) continue;
      border[best][q] += len;
      border[q][best] += len;
    }
    border[p].clear();
    queue.emplace(area[best], best);
  }
  std::vector<uint32_t> renumber(np, kNone);
  uint32_t count = 0;
  for (uint32_t t = 0; t < n; ++t) {
    const uint32_t root = find(parts.triangle_part[t]);
    if (renumber[root] == kNone) renumber[root] = count++;
    parts.triangle_part[t] = renumber[root];
  }
  parts.count = count;
  return parts;
}

}  // namespace bwthumb::engine::exo
