// SPDX-License-Identifier: GPL-3.0-or-later
// The exoskeleton's coarse mesh (paper §5.3; VSA §5 meshing), the Hausdorff distance by Embree
// closest-point queries, meshoptimizer's simplifiers for comparison, and the GLB (tinygltf).
#include <embree3/rtcore.h>
#include <meshoptimizer.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <queue>
#include <sstream>

#include "bwthumb/core/closest_point.h"
#include "bwthumb/styles/exo/simplify.h"
#include "core/gltf_write.h"

namespace bwthumb::engine::exo {
namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

constexpr uint32_t kOpen = 0xFFFFFFFEu;  // the "side" beyond an open or non-manifold edge
constexpr int kHoleAnchors = 3;           // D-exo-19

Vec3 pos(const Model& m, uint32_t v) { return m.vertices[v].toDouble(); }

double pointSegment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double l2 = dot(ab, ab);
  const double t = l2 > 0 ? std::clamp(dot(p - a, ab) / l2, 0.0, 1.0) : 0.0;
  return length(p - (a + ab * t));
}

// ---- Hausdorff -----------------------------------------------------------------------------

struct PointScene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  const std::vector<Vec3>* vertices = nullptr;
  const std::vector<std::array<uint32_t, 3>>* triangles = nullptr;

  PointScene(const std::vector<Vec3>& v, const std::vector<std::array<uint32_t, 3>>& t)
      : vertices(&v), triangles(&t) {
    device = rtcNewDevice("threads=1");
    scene = rtcNewScene(device);
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), v.size()));
    for (size_t i = 0; i < v.size(); ++i) {
      vb[3 * i] = static_cast<float>(v[i].x);
      vb[3 * i + 1] = static_cast<float>(v[i].y);
      vb[3 * i + 2] = static_cast<float>(v[i].z);
    }
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(unsigned), t.size()));
    for (size_t i = 0; i < t.size(); ++i)
      for (int k = 0; k < 3; ++k) ib[3 * i + static_cast<size_t>(k)] = t[i][static_cast<size_t>(k)];
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
  }
  ~PointScene() {
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
  }
  PointScene(const PointScene&) = delete;
  PointScene& operator=(const PointScene&) = delete;

  struct Query {
    const PointScene* self;
    Vec3 p;
    double best;
  };
  static bool visit(RTCPointQueryFunctionArguments* args) {
    auto* q = static_cast<Query*>(args->userPtr);
    const auto& tri = (*q->self->triangles)[args->primID];
    const auto& v = *q->self->vertices;
    const double d = length(closestOnTriangle(q->p, v[tri[0]], v[tri[1]], v[tri[2]]) - q->p);
    if (d < q->best) {
      q->best = d;
      args->query->radius = static_cast<float>(d) * 1.0001f + 1e-7f;
      return true;
    }
    return false;
  }
  double distance(const Vec3& p) const {
    RTCPointQuery query;
    query.x = static_cast<float>(p.x);
    query.y = static_cast<float>(p.y);
    query.z = static_cast<float>(p.z);
    query.radius = std::numeric_limits<float>::infinity();
    query.time = 0;
    RTCPointQueryContext context;
    rtcInitPointQueryContext(&context);
    Query q{this, p, std::numeric_limits<double>::infinity()};
    rtcPointQuery(scene, &query, &context, &PointScene::visit, &q);
    return q.best;
  }
};

// Vertices, centroids, then area-proportional points (R2 low-discrepancy sequence folded into each
// triangle), `budget` in all. More vertices than the budget: every ceil(n / budget)-th (D-exo-19).
std::vector<Vec3> surfaceSamples(const std::vector<Vec3>& v, const std::vector<std::array<uint32_t, 3>>& t,
                                 uint32_t budget) {
  std::vector<Vec3> out;
  out.reserve(budget);
  if (budget == 0) return out;
  if (v.size() > budget) {
    const size_t stride = (v.size() + budget - 1) / budget;
    for (size_t i = 0; i < v.size(); i += stride) out.push_back(v[i]);
    return out;
  }
  for (const auto& p : v) out.push_back(p);
  for (const auto& tri : t) {
    if (out.size() >= budget) return out;
    out.push_back((v[tri[0]] + v[tri[1]] + v[tri[2]]) / 3.0);
  }
  double total = 0;
  for (const auto& tri : t) total += length(cross(v[tri[1]] - v[tri[0]], v[tri[2]] - v[tri[0]]));
  if (!(total > 0)) return out;
  const double per_area = static_cast<double>(budget - out.size()) / total;
  constexpr double kA1 = 0.7548776662466927, kA2 = 0.5698402909980532;  // R2 (plastic number)
  double carry = 0;
  uint64_t n = 0;
  for (const auto& tri : t) {
    const Vec3 a = v[tri[0]], ab = v[tri[1]] - a, ac = v[tri[2]] - a;
    carry += length(cross(ab, ac)) * per_area;
    for (; carry >= 1 && out.size() < budget; carry -= 1, ++n) {
      double r1 = std::fmod(0.5 + kA1 * static_cast<double>(n), 1.0);
      double r2 = std::fmod(0.5 + kA2 * static_cast<double>(n), 1.0);
      if (r1 + r2 > 1) {
        r1 = 1 - r1;
        r2 = 1 - r2;
      }
      out.push_back(a + ab * r1 + ac * r2);
    }
  }
  return out;
}

double oneSided(const std::vector<Vec3>& samples, const PointScene& target) {
  double worst = 0;
  for (const auto& p : samples) worst = std::max(worst, target.distance(p));
  return worst;
}

}  // namespace

double hausdorffDistance(const std::vector<Vec3>& a_vertices,
                         const std::vector<std::array<uint32_t, 3>>& a_triangles,
                         const std::vector<Vec3>& b_vertices,
                         const std::vector<std::array<uint32_t, 3>>& b_triangles, uint32_t samples) {
  if (a_triangles.empty() && b_triangles.empty()) return 0;
  if (a_triangles.empty() || b_triangles.empty()) return std::numeric_limits<double>::infinity();
  const PointScene a(a_vertices, a_triangles), b(b_vertices, b_triangles);
  return std::max(oneSided(surfaceSamples(a_vertices, a_triangles, samples), b),
                  oneSided(surfaceSamples(b_vertices, b_triangles, samples), a));
}

// ---- The coarse mesh ------------------------------------------------------------------------

Result<SimplifiedMesh> simplifyNetwork(const Network& network, const Model& model,
                                       const SimplifyOptions& options, const Deadline& deadline) {
  const MeshTopology topo = buildTopology(model);
  const size_t nt = model.triangles.size(), nv = model.vertices.size();
  const auto& patch = network.triangle_patch;
  const uint32_t patches = static_cast<uint32_t>(network.patches.size());
  SimplifiedMesh out;
  if (nt == 0 || patch.size() != nt) return out;

  // 1. Boundary edges (undirected, once) and each vertex's sides: the patches of its triangles, and
  // kOpen when it is on an open or non-manifold edge.
  struct Edge {
    uint32_t a, b;
  };
  std::vector<Edge> edges;
  std::vector<std::array<uint32_t, 2>> vertex_side;  // (vertex, side), sorted unique below
  vertex_side.reserve(3 * nt);
  for (uint32_t t = 0; t < nt; ++t) {
    const auto& tri = model.triangles[t];
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = tri[static_cast<size_t>(k)], b = tri[static_cast<size_t>((k + 1) % 3)];
      vertex_side.push_back({a, patch[t]});
      const uint32_t n = topo.neighbour[t][static_cast<size_t>(k)];
      const uint32_t other = n == kNone ? kOpen : patch[n];
      if (other == patch[t]) continue;
      if (other == kOpen) {
        vertex_side.push_back({a, kOpen});
        vertex_side.push_back({b, kOpen});
        edges.push_back({a, b});
      } else if (t < n) {
        edges.push_back({a, b});
      }
    }
  }
  std::sort(vertex_side.begin(), vertex_side.end());
  vertex_side.erase(std::unique(vertex_side.begin(), vertex_side.end()), vertex_side.end());
  std::vector<uint32_t> sides(nv, 0);
  for (const auto& vs : vertex_side) ++sides[vs[0]];
  // Vertex -> incident boundary edges (CSR).
  std::vector<uint32_t> start(nv + 1, 0);
  for (const auto& e : edges) {
    ++start[e.a + 1];
    ++start[e.b + 1];
  }
  for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<uint32_t> incident(start[nv]);
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (uint32_t i = 0; i < edges.size(); ++i) {
      incident[fill[edges[i].a]++] = i;
      incident[fill[edges[i].b]++] = i;
    }
  }
  auto degree = [&](uint32_t v) { return start[v + 1] - start[v]; };
  if (deadline.expired()) return makeError(ErrorCode::kDeadlineExceeded, "deadline exceeded");

  // 2. Anchors (VSA §5): vertices with three or more sides, and where the boundary branches.
  std::vector<char> anchor(nv, 0);
  for (uint32_t v = 0; v < nv; ++v)
    if (degree(v) > 0 && (sides[v] >= 3 || degree(v) != 2)) anchor[v] = 1;

  // 3. Chains between anchors. A closed chain without an anchor gets its lowest vertex and the
  // vertex farthest from it. Then chord refinement: the vertex farthest from its chord becomes an
  // anchor while that distance exceeds the tolerance.
  const double tol = options.chord_tolerance * network.diagonal;
  std::vector<char> used(edges.size(), 0);
  std::vector<std::vector<uint32_t>> chains;
  auto walk = [&](uint32_t v, uint32_t e) {
    std::vector<uint32_t> chain{v};
    while (true) {
      used[e] = 1;
      v = edges[e].a == v ? edges[e].b : edges[e].a;
      chain.push_back(v);
      if (anchor[v]) break;
      uint32_t next = kNone;
      for (uint32_t i = start[v]; i < start[v + 1]; ++i)
        if (!used[incident[i]]) next = incident[i];
      if (next == kNone) break;  // back at the start of a closed chain
      e = next;
    }
    return chain;
  };
  for (uint32_t v = 0; v < nv; ++v)
    if (anchor[v])
      for (uint32_t i = start[v]; i < start[v + 1]; ++i)
        if (!used[incident[i]]) chains.push_back(walk(v, incident[i]));
  for (uint32_t e = 0; e < edges.size(); ++e) {
    if (used[e]) continue;
    std::vector<uint32_t> loop = walk(edges[e].a, e);  // closed: front == back
    const auto lowest = std::min_element(loop.begin(), loop.end() - 1);
    std::rotate(loop.begin(), lowest, loop.end() - 1);
    loop.back() = loop.front();
    size_t far = 0;
    double far_d = -1;
    for (size_t i = 1; i + 1 < loop.size(); ++i) {
      const double d = length(pos(model, loop[i]) - pos(model, loop[0]));
      if (d > far_d) {
        far_d = d;
        far = i;
      }
    }
    anchor[loop[0]] = 1;
    if (far > 0) {
      anchor[loop[far]] = 1;
      chains.emplace_back(loop.begin(), loop.begin() + static_cast<std::ptrdiff_t>(far) + 1);
      chains.emplace_back(loop.begin() + static_cast<std::ptrdiff_t>(far), loop.end());
    } else {
      chains.push_back(loop);
    }
  }
  for (const auto& chain : chains) {
    std::vector<std::pair<size_t, size_t>> stack{{0, chain.size() - 1}};
    while (!stack.empty()) {
      const auto [i0, i1] = stack.back();
      stack.pop_back();
      if (i1 <= i0 + 1) continue;
      const Vec3 a = pos(model, chain[i0]), b = pos(model, chain[i1]);
      size_t worst = 0;
      double worst_d = tol;
      for (size_t i = i0 + 1; i < i1; ++i) {
        const double d = pointSegment(pos(model, chain[i]), a, b);
        if (d > worst_d) {
          worst_d = d;
          worst = i;
        }
      }
      if (worst == 0) continue;
      anchor[chain[worst]] = 1;
      stack.push_back({i0, worst});
      stack.push_back({worst, i1});
    }
  }
  if (deadline.expired()) return makeError(ErrorCode::kDeadlineExceeded, "deadline exceeded");

  // 4. Anchor ids; boundary vertices take the anchor nearer along their chain (the constrained
  // part of VSA's discrete triangulation: the coarse boundary follows the chain's anchors).
  std::vector<uint32_t> anchor_id(nv, kNone);
  auto addAnchor = [&](uint32_t v) {
    if (anchor_id[v] == kNone) {
      anchor_id[v] = static_cast<uint32_t>(out.vertices.size());
      out.vertices.push_back(pos(model, v));
      out.anchor_vertex.push_back(v);
    }
    return anchor_id[v];
  };
  std::vector<uint32_t> label(nv, kNone);
  for (uint32_t v = 0; v < nv; ++v)
    if (anchor[v]) label[v] = addAnchor(v);
  for (const auto& chain : chains) {
    size_t i0 = 0;
    for (size_t i = 1; i < chain.size(); ++i) {
      if (!anchor[chain[i]]) continue;
      std::vector<double> arc(i - i0 + 1, 0);
      for (size_t j = i0 + 1; j <= i; ++j)
        arc[j - i0] = arc[j - i0 - 1] + length(pos(model, chain[j]) - pos(model, chain[j - 1]));
      for (size_t j = i0 + 1; j < i; ++j)
        label[chain[j]] = arc[j - i0] <= arc.back() / 2 ? label[chain[i0]] : label[chain[i]];
      i0 = i;
    }
  }

  // 5. Per patch: flood the boundary labels over the patch (Dijkstra on edge length), seeding a
  // patch without boundary (a closed surface of one patch) with four farthest-point anchors; every
  // triangle whose corners carry three different labels is a coarse triangle (deduplicated).
  std::vector<uint32_t> order(nt);
  for (uint32_t t = 0; t < nt; ++t) order[t] = t;
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return patch[a] < patch[b]; });
  std::vector<uint32_t> local(nv, kNone);
  std::vector<double> dist;
  std::vector<uint32_t> flood;
  for (size_t lo = 0; lo < nt;) {
    size_t hi = lo;
    while (hi < nt && patch[order[hi]] == patch[order[lo]]) ++hi;
    if (deadline.expired()) return makeError(ErrorCode::kDeadlineExceeded, "deadline exceeded");
    const uint32_t p = patch[order[lo]];
    std::vector<uint32_t> verts;
    for (size_t i = lo; i < hi; ++i)
      for (uint32_t v : model.triangles[order[i]])
        if (local[v] == kNone) {
          local[v] = static_cast<uint32_t>(verts.size());
          verts.push_back(v);
        }
    // Local adjacency (CSR over the patch's triangle edges).
    std::vector<std::array<uint32_t, 2>> adj;
    adj.reserve(6 * (hi - lo));
    for (size_t i = lo; i < hi; ++i) {
      const auto& tri = model.triangles[order[i]];
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = local[tri[static_cast<size_t>(k)]], b = local[tri[static_cast<size_t>((k + 1) % 3)]];
        adj.push_back({a, b});
        adj.push_back({b, a});
      }
    }
    std::sort(adj.begin(), adj.end());
    adj.erase(std::unique(adj.begin(), adj.end()), adj.end());
    std::vector<uint32_t> first(verts.size() + 1, 0);
    for (const auto& e : adj) ++first[e[0] + 1];
    for (size_t v = 0; v < verts.size(); ++v) first[v + 1] += first[v];
    // Sources: the boundary labels, then interior anchors added below.
    std::vector<uint32_t> sources;
    for (uint32_t i = 0; i < verts.size(); ++i)
      if (label[verts[i]] != kNone) sources.push_back(i);
    if (sources.empty()) {
      // Farthest-point anchors: lowest vertex, then three times the vertex farthest from the set.
      std::vector<double> gap(verts.size(), std::numeric_limits<double>::infinity());
      uint32_t pick = static_cast<uint32_t>(std::min_element(verts.begin(), verts.end()) - verts.begin());
      for (int s = 0; s < 4; ++s) {
        label[verts[pick]] = addAnchor(verts[pick]);
        sources.push_back(pick);
        for (uint32_t i = 0; i < verts.size(); ++i)
          gap[i] = std::min(gap[i], length(pos(model, verts[i]) - pos(model, verts[pick])));
        pick = static_cast<uint32_t>(std::max_element(gap.begin(), gap.end()) - gap.begin());
        if (!(gap[pick] > 0)) break;
      }
    }
    using Item = std::pair<double, uint32_t>;
    std::vector<std::array<uint32_t, 3>> coarse;
    auto triangulate = [&] {
      dist.assign(verts.size(), std::numeric_limits<double>::infinity());
      flood.assign(verts.size(), kNone);
      std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
      for (uint32_t i : sources) {
        dist[i] = 0;
        flood[i] = label[verts[i]];
        queue.push({0.0, i});
      }
      while (!queue.empty()) {
        const auto [d, v] = queue.top();
        queue.pop();
        if (d > dist[v]) continue;
        for (uint32_t i = first[v]; i < first[v + 1]; ++i) {
          const uint32_t w = adj[i][1];
          const double nd = d + length(pos(model, verts[w]) - pos(model, verts[v]));
          if (nd < dist[w]) {
            dist[w] = nd;
            flood[w] = flood[v];
            queue.push({nd, w});
          }
        }
      }
      coarse.clear();
      for (size_t i = lo; i < hi; ++i) {
        const auto& tri = model.triangles[order[i]];
        const std::array<uint32_t, 3> l{flood[local[tri[0]]], flood[local[tri[1]]], flood[local[tri[2]]]};
        if (l[0] == kNone || l[1] == kNone || l[2] == kNone || l[0] == l[1] || l[1] == l[2] || l[0] == l[2])
          continue;
        // Canonical rotation (smallest first) keeps the winding and makes duplicates equal.
        const int m = l[0] < l[1] ? (l[0] < l[2] ? 0 : 2) : (l[1] < l[2] ? 1 : 2);
        coarse.push_back({l[static_cast<size_t>(m)], l[static_cast<size_t>((m + 1) % 3)],
                          l[static_cast<size_t>((m + 2) % 3)]});
      }
      std::sort(coarse.begin(), coarse.end());
      coarse.erase(std::unique(coarse.begin(), coarse.end()), coarse.end());
    };
    triangulate();
    // Interior anchors (D-exo-14): a patch too curved for its boundary polygon (a wide strip of a
    // cylinder) gets, in each label region whose farthest vertex from the patch's coarse triangles
    // exceeds the chord tolerance, that vertex as an anchor; then again, a few rounds.
    for (int round = 0; round < options.interior_rounds && !coarse.empty(); ++round) {
      std::vector<std::pair<double, uint32_t>> worst;  // per label: (distance, local vertex)
      std::vector<uint32_t> slot(out.vertices.size(), kNone);
      for (uint32_t i = 0; i < verts.size(); ++i) {
        if (label[verts[i]] != kNone || flood[i] == kNone) continue;
        const Vec3 q = pos(model, verts[i]);
        double d = std::numeric_limits<double>::infinity();
        for (const auto& c : coarse)
          d = std::min(d, length(closestOnTriangle(q, out.vertices[c[0]], out.vertices[c[1]], out.vertices[c[2]]) - q));
        if (!(d > tol)) continue;
        if (slot[flood[i]] == kNone) {
          slot[flood[i]] = static_cast<uint32_t>(worst.size());
          worst.push_back({d, i});
        } else if (d > worst[slot[flood[i]]].first) {
          worst[slot[flood[i]]] = {d, i};
        }
      }
      if (worst.empty()) break;
      for (const auto& [d, i] : worst) {
        label[verts[i]] = addAnchor(verts[i]);
        sources.push_back(i);
      }
      triangulate();
    }
    // D-exo-19: a patch whose labels never meet three at a triangle (a sliver between two chains)
    // gets its interior vertex farthest from the labels as an anchor, up to kHoleAnchors times.
    for (int k = 0; k < kHoleAnchors && coarse.empty(); ++k) {
      uint32_t pick = kNone;
      double best = 0;
      for (uint32_t i = 0; i < verts.size(); ++i)
        if (label[verts[i]] == kNone && std::isfinite(dist[i]) && dist[i] > best) {
          best = dist[i];
          pick = i;
        }
      if (pick == kNone) {
        // Every vertex is on the boundary (a ribbon): the boundary vertex farthest from its
        // label's anchor becomes one (a neighbour triangulated before keeps the old label there:
        // at worst a sliver crack instead of the hole).
        for (uint32_t i = 0; i < verts.size(); ++i) {
          if (flood[i] == kNone) continue;
          const double d = length(pos(model, verts[i]) - out.vertices[flood[i]]);
          if (d > best) {
            best = d;
            pick = i;
          }
        }
        if (pick == kNone) break;
      }
      label[verts[pick]] = addAnchor(verts[pick]);
      sources.push_back(pick);
      triangulate();
    }
    if (coarse.empty()) ++out.empty_patches;
    for (const auto& c : coarse) {
      out.triangles.push_back(c);
      out.triangle_patch.push_back(p);
    }
    for (uint32_t v : verts) local[v] = kNone;
    lo = hi;
  }
  (void)patches;
  return out;
}

// ---- Comparison -----------------------------------------------------------------------------

SimplifyReport compareSimplification(const Model& model, const SimplifiedMesh& mesh,
                                     const SimplifyOptions& options) {
  SimplifyReport r;
  r.input_triangles = static_cast<uint32_t>(model.triangles.size());
  r.triangles = static_cast<uint32_t>(mesh.triangles.size());
  r.anchors = static_cast<uint32_t>(mesh.vertices.size());
  std::vector<Vec3> input(model.vertices.size());
  for (size_t i = 0; i < input.size(); ++i) input[i] = model.vertices[i].toDouble();
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  for (const auto& v : input)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], v[k]);
      hi[k] = std::max(hi[k], v[k]);
    }
  const double diagonal = std::hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  const double scale = diagonal > 0 ? 1 / diagonal : 0;
  // Four samples per input triangle, at least 20k, at most the option (D-exo-15).
  const uint32_t samples = static_cast<uint32_t>(
      std::clamp<size_t>(4 * model.triangles.size(), std::min<size_t>(20000, options.hausdorff_samples),
                         options.hausdorff_samples));
  auto t0 = Clock::now();
  r.hausdorff = hausdorffDistance(mesh.vertices, mesh.triangles, input, model.triangles, samples) * scale;
  r.timings.push_back({"hausdorff", msSince(t0)});

  std::vector<uint32_t> indices;
  indices.reserve(3 * model.triangles.size());
  for (const auto& t : model.triangles) indices.insert(indices.end(), t.begin(), t.end());
  const size_t target = 3 * std::max<size_t>(mesh.triangles.size(), 1);
  auto measure = [&](const std::vector<uint32_t>& idx, size_t count, uint32_t* triangles, double* h) {
    std::vector<std::array<uint32_t, 3>> tris(count / 3);
    for (size_t i = 0; i < tris.size(); ++i) tris[i] = {idx[3 * i], idx[3 * i + 1], idx[3 * i + 2]};
    *triangles = static_cast<uint32_t>(tris.size());
    *h = hausdorffDistance(input, tris, input, model.triangles, samples) * scale;
  };
  std::vector<uint32_t> simplified(indices.size());
  t0 = Clock::now();
  size_t n = meshopt_simplify(simplified.data(), indices.data(), indices.size(), &model.vertices[0].x,
                              model.vertices.size(), sizeof(Vec3f), target, 1.0f, 0, nullptr);
  r.timings.push_back({"meshopt_simplify", msSince(t0)});
  measure(simplified, n, &r.meshopt_triangles, &r.meshopt_hausdorff);
  t0 = Clock::now();
  n = meshopt_simplifySloppy(simplified.data(), indices.data(), indices.size(), &model.vertices[0].x,
                             model.vertices.size(), sizeof(Vec3f), target, 1.0f, nullptr);
  r.timings.push_back({"meshopt_sloppy", msSince(t0)});
  measure(simplified, n, &r.sloppy_triangles, &r.sloppy_hausdorff);
  return r;
}

// ---- GLB ------------------------------------------------------------------------------------

Result<std::vector<uint8_t>> writeSimplifiedGlb(const SimplifiedMesh& mesh, const Model& model,
                                                const SimplifyReport* report) {
  tinygltf::Model gltf;
  gltf.asset.version = "2.0";
  gltf.asset.generator = "bwthumb exoskeleton";
  if (report) {
    auto num = [](double x) { return tinygltf::Value(std::isfinite(x) ? x : -1.0); };
    tinygltf::Value::Object o;
    o["unit"] = tinygltf::Value(std::string("fraction of the bounding-box diagonal"));
    o["input_triangles"] = tinygltf::Value(static_cast<int>(report->input_triangles));
    o["triangles"] = tinygltf::Value(static_cast<int>(report->triangles));
    o["anchors"] = tinygltf::Value(static_cast<int>(report->anchors));
    o["hausdorff"] = num(report->hausdorff);
    o["meshopt_simplify_triangles"] = tinygltf::Value(static_cast<int>(report->meshopt_triangles));
    o["meshopt_simplify_hausdorff"] = num(report->meshopt_hausdorff);
    o["meshopt_sloppy_triangles"] = tinygltf::Value(static_cast<int>(report->sloppy_triangles));
    o["meshopt_sloppy_hausdorff"] = num(report->sloppy_hausdorff);
    tinygltf::Value::Object extras;
    extras["bwthumb_exoskeleton"] = tinygltf::Value(o);
    gltf.asset.extras = tinygltf::Value(extras);
  }
  tinygltf::Material material;
  material.name = "exoskeleton";
  material.pbrMetallicRoughness.baseColorFactor = {0.8, 0.8, 0.8, 1.0};
  material.pbrMetallicRoughness.metallicFactor = 0.0;
  material.pbrMetallicRoughness.roughnessFactor = 0.9;
  material.doubleSided = true;
  gltf.materials.push_back(material);
  tinygltf::Node node;
  node.name = "exoskeleton";
  if (!mesh.triangles.empty()) {
    tinygltf::Buffer buffer;
    std::vector<float> positions;
    positions.reserve(3 * mesh.vertices.size());
    std::vector<double> lo(3, 1e300), hi(3, -1e300);
    const double inv = model.world_scale != 0 ? 1 / model.world_scale : 1;
    for (const auto& v : mesh.vertices) {
      const Vec3 w = v * inv + model.world_center;
      for (int k = 0; k < 3; ++k) {
        const float f = static_cast<float>(w[k]);
        positions.push_back(f);
        lo[static_cast<size_t>(k)] = std::min(lo[static_cast<size_t>(k)], double(f));
        hi[static_cast<size_t>(k)] = std::max(hi[static_cast<size_t>(k)], double(f));
      }
    }
    auto append = [&](const void* data, size_t bytes, int target) {
      return appendBufferView(&gltf, &buffer, data, bytes, target);
    };
    tinygltf::Accessor position;
    position.bufferView = append(positions.data(), positions.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    position.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    position.type = TINYGLTF_TYPE_VEC3;
    position.count = mesh.vertices.size();
    position.minValues = lo;
    position.maxValues = hi;
    gltf.accessors.push_back(position);
    tinygltf::Accessor index;
    index.bufferView = append(mesh.triangles.data(), mesh.triangles.size() * sizeof(mesh.triangles[0]),
                              TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    index.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    index.type = TINYGLTF_TYPE_SCALAR;
    index.count = 3 * mesh.triangles.size();
    gltf.accessors.push_back(index);
    tinygltf::Primitive primitive;
    primitive.mode = TINYGLTF_MODE_TRIANGLES;
    primitive.material = 0;
    primitive.attributes["POSITION"] = 0;
    primitive.indices = 1;
    tinygltf::Mesh m;
    m.name = "exoskeleton";
    m.primitives.push_back(primitive);
    gltf.meshes.push_back(m);
    gltf.buffers.push_back(std::move(buffer));
    node.mesh = 0;
  }
  gltf.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.name = "exoskeleton";
  scene.nodes.push_back(0);
  gltf.scenes.push_back(scene);
  gltf.defaultScene = 0;
  std::ostringstream os;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&gltf, os, false, true))
    return makeError(ErrorCode::kInternal, "the GLB could not be written", "tinygltf WriteGltfSceneToStream");
  const std::string bytes = os.str();
  return std::vector<uint8_t>(bytes.begin(), bytes.end());
}

}  // namespace bwthumb::engine::exo
