// SPDX-License-Identifier: GPL-3.0-or-later
// bwthumb_exotool: the exoskeleton style over a model corpus (issue #16): per model the network's
// measures (curve count, fragmentation, orthogonality, sharp-edge coverage), per-stage times, and
// drawings at the given sizes; a markdown table and contact sheets for docs/.
//
//   bwthumb_exotool --corpus ../shared/corpus/valid --out /tmp/exo [--sizes 64,256,1024]
//                   [--order extremities|core] [--budget N] [--only NAME] [--table FILE.md]
//                   [--sheet FILE.png] [--sheet-large FILE.png] [--large NAME,...]
//                   [--formats png,svg,gray] [--hidden omit|dashed] [--part-patches N]
//                   [--max-curves N] [--network-curves N] [--simplify FILE.md] [--glb DIR]
//                   [--stats 1]   (diagnostics of the curve count and the crossings, D-exo-22)
//                   [--budget-table FILE.md] [--budgets 10,25,50,100,0]   (D-exo-24: curves and
//                   sharp-edge coverage per network budget, and of the unbudgeted network's curves
//                   at least 6 px long at 64 / 256 / 1024 px; no drawings)
// Inward-facing shells (sky boxes) are removed as Engine::prepare does (D-quality-3).
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "bwthumb/api/model_files.h"
#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/camera.h"
#include "bwthumb/core/render.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/sharp_edges.h"
#include "bwthumb/styles/exo/draw.h"
#include "bwthumb/styles/exo/network.h"
#include "bwthumb/styles/exo/simplify.h"

namespace fs = std::filesystem;
using namespace bwthumb;
using namespace bwthumb::engine;
using Clock = std::chrono::steady_clock;

namespace {
double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string x; std::getline(ss, x, ',');)
    if (!x.empty()) out.push_back(x);
  return out;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
// Diagnostics of the curve count (issue #16 item 1): printed to stdout with --stats.
void printCurveStats(const std::string& name, const exo::Network& net, const Model& model) {
  const double diag = net.diagonal;
  auto px = [&](double len) { return len / diag * 256.0; };
  const size_t nc = net.curves.size();
  // Per vertex: curve end incidences (with the curve and the end) and interior passes.
  std::map<uint32_t, std::vector<std::pair<uint32_t, int>>> ends;
  std::map<uint32_t, int> passes;
  for (uint32_t i = 0; i < nc; ++i) {
    const auto& c = net.curves[i];
    if (c.closed) continue;
    ends[c.vertices.front()].push_back({i, 0});
    ends[c.vertices.back()].push_back({i, 1});
    for (size_t k = 1; k + 1 < c.vertices.size(); ++k) passes[c.vertices[k]]++;
  }
  auto tangent = [&](uint32_t i, int end) {  // direction away from the end over up to 4 edges
    const auto& v = net.curves[i].vertices;
    const size_t n = v.size();
    const size_t k = std::min<size_t>(4, n - 1);
    const Vec3 a = model.vertices[end == 0 ? v[0] : v[n - 1]].toDouble();
    const Vec3 b = model.vertices[end == 0 ? v[k] : v[n - 1 - k]].toDouble();
    return normalize(b - a);
  };
  uint32_t val_hist[5] = {0, 0, 0, 0, 0};
  uint32_t g1_ends = 0, ends_total = 0;
  for (const auto& [v, list] : ends) {
    const int val = static_cast<int>(list.size()) + 2 * passes[v];
    for (size_t a = 0; a < list.size(); ++a) {
      ++ends_total;
      ++val_hist[std::min(val, 4)];
      bool g1 = false;
      for (size_t b = 0; b < list.size(); ++b)
        if (b != a && dot(tangent(list[a].first, list[a].second), tangent(list[b].first, list[b].second)) < -0.866) g1 = true;
      g1_ends += g1;
    }
  }
  uint32_t closed = 0, open_curves = 0, normal = 0, perc_pair = 0;
  uint32_t len_hist[5] = {0, 0, 0, 0, 0};
  for (const auto& c : net.curves) {
    closed += c.closed;
    if (c.type == exo::CurveType::kNormalBased) ++normal;
    else if (c.patches[0] == exo::kNone || c.patches[1] == exo::kNone) ++open_curves;
    else ++perc_pair;
    const double p = px(c.length);
    ++len_hist[p < 1 ? 0 : p < 4 ? 1 : p < 16 ? 2 : p < 64 ? 3 : 4];
  }
  // Components: curves per component, by component size at 256 px.
  std::map<uint32_t, uint32_t> per_comp;
  for (const auto& c : net.curves) per_comp[c.component]++;
  uint32_t comp_hist[4] = {0, 0, 0, 0}, curves_small[3] = {0, 0, 0};
  for (const auto& [comp, k] : per_comp) {
    ++comp_hist[k <= 1 ? 0 : k <= 6 ? 1 : k <= 20 ? 2 : 3];
    const double s = px(model.components[comp].bounds.diagonal());
    if (s < 2) curves_small[0] += k;
    else if (s < 6) curves_small[1] += k;
    else if (s < 16) curves_small[2] += k;
  }
  // Open curves lying along another open curve of another component (crack twins): share of the
  // open curve's vertices within 0.2% of the diagonal of a vertex of another open curve.
  const double eps = 2e-3 * diag;
  std::map<std::array<int64_t, 3>, std::vector<std::pair<uint32_t, uint32_t>>> grid;  // cell -> (curve, vertex)
  auto cell = [&](const Vec3& p) {
    return std::array<int64_t, 3>{static_cast<int64_t>(std::floor(p.x / eps)), static_cast<int64_t>(std::floor(p.y / eps)),
                                  static_cast<int64_t>(std::floor(p.z / eps))};
  };
  std::vector<uint32_t> open_ids;
  for (uint32_t i = 0; i < nc; ++i) {
    const auto& c = net.curves[i];
    if (c.type != exo::CurveType::kPerceptual || (c.patches[0] != exo::kNone && c.patches[1] != exo::kNone)) continue;
    open_ids.push_back(i);
    for (uint32_t v : c.vertices) grid[cell(model.vertices[v].toDouble())].push_back({i, v});
  }
  uint32_t twinned = 0, twinned_same_comp = 0;
  for (uint32_t i : open_ids) {
    const auto& c = net.curves[i];
    uint32_t near_other = 0, near_same = 0;
    for (uint32_t v : c.vertices) {
      const Vec3 p = model.vertices[v].toDouble();
      const auto k = cell(p);
      bool other = false, same = false;
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            auto it = grid.find({k[0] + dx, k[1] + dy, k[2] + dz});
            if (it == grid.end()) continue;
            for (const auto& [j, w] : it->second)
              if (j != i && length(model.vertices[w].toDouble() - p) < eps) {
                if (net.curves[j].component != c.component) other = true;
                else if (w != v) same = true;
              }
          }
      near_other += other;
      near_same += same;
    }
    if (2 * near_other > c.vertices.size()) ++twinned;
    else if (2 * near_same > c.vertices.size()) ++twinned_same_comp;
  }
  std::printf("STATS %s curves=%zu components=%zu with_curves=%zu | closed=%u normal=%u perc_pair=%u open=%u | "
              "len256 <1:%u 1-4:%u 4-16:%u 16-64:%u >64:%u | ends=%u valence 1:%u 2:%u 3:%u 4+:%u G1=%u | "
              "curves/comp 1:%u 2-6:%u 7-20:%u >20:%u | curves in comps <2px:%u 2-6px:%u 6-16px:%u | "
              "open twinned(other comp)=%u (same comp)=%u\n",
              name.c_str(), nc, model.components.size(), per_comp.size(), closed, normal, perc_pair, open_curves,
              len_hist[0], len_hist[1], len_hist[2], len_hist[3], len_hist[4], ends_total, val_hist[1], val_hist[2],
              val_hist[3], val_hist[4], g1_ends, comp_hist[0], comp_hist[1], comp_hist[2], comp_hist[3], curves_small[0],
              curves_small[1], curves_small[2], twinned, twinned_same_comp);
}
// Lower bound: sharp edges chained into G1 strokes; strokes (longest first) needed to cover a share.
// The curve-count floor of a network that keeps the sharp edges (D-exo-22): the manifold sharp edges
// chained into strokes by the rule of D-exo-21 (straightest pairs within 45° at each vertex; the
// polyline directions stand in for fitted tangents), and how many of them, longest first, a
// network needs to cover 90% of the sharp length. Printed with --stats.
struct SharpFloor {
  size_t strokes = 0, for90 = 0;
};
SharpFloor sharpStrokeFloor(const std::string& name, const Model& model, const std::vector<SharpEdge>& sharp,
                            double diag, bool print) {
  std::map<uint32_t, std::vector<uint32_t>> inc;
  for (uint32_t i = 0; i < sharp.size(); ++i) {
    if (sharp[i].non_manifold) continue;
    inc[sharp[i].v0].push_back(i);
    inc[sharp[i].v1].push_back(i);
  }
  std::vector<uint32_t> parent(sharp.size());
  for (uint32_t i = 0; i < parent.size(); ++i) parent[i] = i;
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  auto dir = [&](uint32_t e, uint32_t from) {
    const uint32_t to = sharp[e].v0 == from ? sharp[e].v1 : sharp[e].v0;
    return normalize(model.vertices[to].toDouble() - model.vertices[from].toDouble());
  };
  for (const auto& [v, list] : inc) {
    std::vector<std::tuple<double, size_t, size_t>> pairs;
    for (size_t a = 0; a < list.size(); ++a)
      for (size_t b = a + 1; b < list.size(); ++b) {
        const double d = dot(dir(list[a], v), dir(list[b], v));
        if (d < -0.7) pairs.emplace_back(d, a, b);
      }
    std::sort(pairs.begin(), pairs.end());
    std::vector<uint8_t> used(list.size(), 0);
    for (const auto& [d, a, b] : pairs) {
      if (used[a] || used[b]) continue;
      used[a] = used[b] = 1;
      parent[find(list[a])] = find(list[b]);
    }
  }
  std::map<uint32_t, double> len;
  double total = 0;
  for (uint32_t i = 0; i < sharp.size(); ++i) {
    if (sharp[i].non_manifold) continue;
    const double l = length(model.vertices[sharp[i].v0].toDouble() - model.vertices[sharp[i].v1].toDouble());
    len[find(i)] += l;
    total += l;
  }
  std::vector<double> ls;
  for (auto& [k, l] : len) ls.push_back(l);
  std::sort(ls.rbegin(), ls.rend());
  double run = 0;
  size_t n50 = 0, n90 = 0, n95 = 0;
  for (size_t i = 0; i < ls.size(); ++i) {
    run += ls[i];
    if (!n50 && run >= 0.5 * total) n50 = i + 1;
    if (!n90 && run >= 0.9 * total) n90 = i + 1;
    if (!n95 && run >= 0.95 * total) n95 = i + 1;
  }
  size_t ge4 = 0;
  for (double l : ls) ge4 += l / diag * 256 >= 4;
  if (print)
    std::printf("SHARP %s sharp strokes=%zu (>=4px@256: %zu) needed for 50%%: %zu 90%%: %zu 95%%: %zu\n", name.c_str(),
                ls.size(), ge4, n50, n90, n95);
  return {ls.size(), n90};
}
// Orthogonality diagnostic: crossing angles (polyline, over 3 edges) split by whether the meeting
// vertex is interior to a perceptual curve or only an end of perceptual curves (a corner).
void printCrossingStats(const std::string& name, const exo::Network& net, const Model& model) {
  std::map<uint32_t, std::vector<std::pair<uint32_t, size_t>>> perc;  // vertex -> (curve, index)
  for (uint32_t i = 0; i < net.curves.size(); ++i)
    if (net.curves[i].type == exo::CurveType::kPerceptual)
      for (size_t k = 0; k < net.curves[i].vertices.size(); ++k) perc[net.curves[i].vertices[k]].push_back({i, k});
  auto pos = [&](uint32_t v) { return model.vertices[v].toDouble(); };
  std::vector<double> interior, corner;
  uint32_t hist[9] = {0};
  // The same histogram split by the perceptual curve met: a crease (mean normal angle over 40°) or
  // a smooth part boundary (shape-diameter clusters, D-exo-1).
  uint32_t hist_crease[9] = {0}, hist_smooth[9] = {0};
  for (const auto& c : net.curves) {
    if (c.type != exo::CurveType::kNormalBased || c.closed) continue;
    const size_t n = c.vertices.size();
    for (int end = 0; end < 2; ++end) {
      const uint32_t v = end == 0 ? c.vertices[0] : c.vertices[n - 1];
      auto it = perc.find(v);
      if (it == perc.end()) continue;
      const uint32_t w = end == 0 ? c.vertices[std::min<size_t>(n - 1, 3)] : c.vertices[n >= 4 ? n - 4 : 0];
      bool inner = false, crease = false;
      double best = 0;
      for (const auto& [pi, k] : it->second) {
        const auto& pv = net.curves[pi].vertices;
        const bool closed = net.curves[pi].closed;
        if (k == 0 || k + 1 == pv.size()) {
          if (!closed) continue;
        }
        inner = true;
        const size_t a = k >= 3 ? k - 3 : 0, b = std::min(pv.size() - 1, k + 3);
        const double d = std::abs(dot(normalize(pos(pv[b]) - pos(pv[a])), normalize(pos(w) - pos(v))));
        const double angle = std::acos(std::clamp(d, 0.0, 1.0)) * 180 / 3.14159265358979;
        if (angle >= best) crease = net.curves[pi].sharpness > 40 * 3.14159265358979 / 180;
        best = std::max(best, angle);
      }
      if (inner) {
        interior.push_back(best);
        ++hist[std::min(8, static_cast<int>(best / 10))];
        const int bin = std::min(8, static_cast<int>(best / 10));
        if (crease) ++hist_crease[bin];
        else ++hist_smooth[bin];
      } else corner.push_back(0);
    }
  }
  std::sort(interior.begin(), interior.end());
  std::printf("CROSS %s interior meetings=%zu median=%.0f corner meetings=%zu | hist10:", name.c_str(), interior.size(),
              interior.empty() ? 0.0 : interior[interior.size() / 2], corner.size());
  for (uint32_t h : hist) std::printf(" %u", h);
  std::printf(" | at creases:");
  for (uint32_t h : hist_crease) std::printf(" %u", h);
  std::printf(" | at smooth part boundaries:");
  for (uint32_t h : hist_smooth) std::printf(" %u", h);
  std::printf("\n");
}
}  // namespace

int main(int argc, char** argv) {
  fs::path corpus = "../shared/corpus/valid", out = "/tmp/exo-out";
  std::vector<int> sizes{64, 256, 1024};
  std::vector<std::string> formats{"png", "svg"};
  std::string only, table, sheet, sheet_large;
  std::vector<std::string> large{"2CylinderEngine", "CesiumMilkTruck", "Duck", "Fox", "SheenChair", "LightsPunctualLamp"};
  exo::NetworkOptions nopt;
  bool hidden = false;
  uint32_t max_curves = 0;
  std::string simplify_table;
  bool stats = false;
  std::string budget_table;
  bool hist = false;
  std::vector<uint32_t> budgets{10, 25, 50, 100, 0};
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--corpus") corpus = v;
    else if (a == "--out") out = v;
    else if (a == "--sizes") {
      sizes.clear();
      for (const auto& s : split(v)) sizes.push_back(std::stoi(s));
    } else if (a == "--formats") formats = split(v);
    else if (a == "--order") nopt.order = v == "core" ? exo::Order::kCore : exo::Order::kExtremities;
    else if (a == "--budget") nopt.patch_budget = static_cast<uint32_t>(std::stoul(v));
    else if (a == "--only") only = v;
    else if (a == "--hidden") hidden = v == "dashed";
    else if (a == "--table") table = v;
    else if (a == "--sheet") sheet = v;
    else if (a == "--sheet-large") sheet_large = v;
    else if (a == "--large") large = split(v);
    else if (a == "--part-patches") nopt.svsa.max_patches = std::stoi(v);
    else if (a == "--max-curves") max_curves = static_cast<uint32_t>(std::stoul(v));
    else if (a == "--network-curves") nopt.max_curves = static_cast<uint32_t>(std::stoul(v));
    else if (a == "--simplify") simplify_table = v;
    else if (a == "--stats") stats = v == "1";
    else if (a == "--budget-table") budget_table = v;
    else if (a == "--alpha") nopt.svsa.alpha = std::stod(v);
    else if (a == "--crack-twin") nopt.crack_twin_distance = std::stod(v);
    else if (a == "--min-prior-share") nopt.min_prior_share = std::stod(v);
    else if (a == "--max-priors") nopt.max_priors = static_cast<uint32_t>(std::stoul(v));
    else if (a == "--hist") hist = v == "1";
    else if (a == "--budgets") {
      budgets.clear();
      for (const auto& b : split(v)) budgets.push_back(static_cast<uint32_t>(std::stoul(b)));
    }
    else {
      std::fprintf(stderr, "unknown option %s\n", a.c_str());
      return 2;
    }
  }
  fs::create_directories(out);
  std::ostringstream md;
  md << "| model | triangles | parts | patches | curves (perc./normal) | chains | curves once per congruence class | "
        "sharp strokes for 90% | fragmented ends | crossing median ° (Bézier / polyline; corner meetings) | "
        "sharp covered | S-VSA iterations | BVH ms | parts ms | harmonic ms | S-VSA ms | curves ms | network ms | draw 256 ms |\n"
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  struct Cell {
    std::string name;
    std::vector<cv::Mat> images;  // per size
  };
  std::vector<Cell> cells;
  std::ostringstream sd;
  sd << "| model | input triangles | exoskeleton triangles | anchors | empty patches | Hausdorff | "
        "meshopt_simplify triangles | its Hausdorff | meshopt sloppy triangles | its Hausdorff | simplify ms | "
        "Hausdorff ms |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  std::ostringstream bd;
  bd << "| model | sharp strokes for 90% |";
  for (uint32_t b : budgets) bd << (b == 0 ? std::string(" unbounded") : " budget " + std::to_string(b)) << " |";
  bd << " ≥ 6 px at 64 | at 256 | at 1024 | budget ms (100) |\n|---|---:|";
  for (size_t k = 0; k < budgets.size() + 4; ++k) bd << "---:|";
  bd << "\n";
  for (const auto& path : api::pickModelVariants(corpus)) {
    const std::string name = path.parent_path().parent_path().filename().string();
    if (!only.empty() && name != only) continue;
    auto files = api::readModelFiles(path, Limits{}.max_input_bytes);
    if (!files) continue;
    auto soup = loadGltf(files->input(), {}, Limits{});
    if (!soup) {
      std::fprintf(stderr, "%s: %s\n", name.c_str(), soup.error().public_message.c_str());
      continue;
    }
    if (const auto shells = enclosingShells(*soup); !shells.empty() && shells.size() < soup->instances.size())
      removeInstanceTriangles(&*soup, shells);
    auto model = buildModel(*soup, {});
    if (!model) continue;
    const auto sharp = findSharpEdges(*model, {});
    auto t0 = Clock::now();
    auto scene = RayScene::build(*model, {}, Deadline::never());
    const double bvh_ms = msSince(t0);
    if (!scene) continue;
    if (!budget_table.empty()) {
      // D-exo-24: one network per budget; cells "curves (sharp coverage)".
      char cellbuf[96];
      std::string row = "| " + name + " | " + std::to_string(sharpStrokeFloor(name, *model, sharp, 1.0, false).for90) + " |";
      std::optional<exo::Network> full;
      double ms100 = 0, ms0 = 0;
      for (uint32_t b : budgets) {
        exo::NetworkOptions o = nopt;
        o.max_curves = b;
        t0 = Clock::now();
        auto n = exo::buildNetwork(*model, ShapeGraph{}, sharp, *scene, o, Deadline::never());
        const double ms = msSince(t0);
        if (!n) continue;
        if (b == 100) ms100 = ms;
        if (b == 0) ms0 = ms;
        const auto mb = exo::measureNetwork(*n, *model, sharp);
        std::snprintf(cellbuf, sizeof cellbuf, " %u (%.0f%%) |", mb.curves,
                      mb.sharp_length > 0 ? 100.0 * mb.sharp_covered / mb.sharp_length : 100.0);
        row += cellbuf;
        if (b == 0) full = std::move(*n);
      }
      // Scale-aware drop (D-exo-25): the full network's curves at least 6 px long when the bounding
      // box diagonal spans the output side.
      for (int side : {64, 256, 1024}) {
        if (!full) {
          row += " |";
          continue;
        }
        exo::Network kept = *full;
        kept.curves.clear();
        for (const auto& c : full->curves)
          if (c.length / full->diagonal * side >= 6.0) kept.curves.push_back(c);
        const auto mk = exo::measureNetwork(kept, *model, sharp);
        std::snprintf(cellbuf, sizeof cellbuf, " %u (%.0f%%) |", mk.curves,
                      mk.sharp_length > 0 ? 100.0 * mk.sharp_covered / mk.sharp_length : 100.0);
        row += cellbuf;
      }
      std::snprintf(cellbuf, sizeof cellbuf, " %.0f (unbounded %.0f) |\n", ms100, ms0);
      row += cellbuf;
      bd << row;
      std::fputs(row.c_str(), stdout);
      std::fflush(stdout);
      continue;
    }
    t0 = Clock::now();
    auto net = exo::buildNetwork(*model, ShapeGraph{}, sharp, *scene, nopt, Deadline::never());
    const double net_ms = msSince(t0);
    if (!net) {
      std::fprintf(stderr, "%s: %s\n", name.c_str(), net.error().public_message.c_str());
      continue;
    }
    const auto m = exo::measureNetwork(*net, *model, sharp);
    if (stats) {
      printCurveStats(name, *net, *model);
      printCrossingStats(name, *net, *model);
    }
    if (hist) {  // crossing angles (D-exo-22) in 10° bins from 0°: fitted Béziers, then polylines
      for (const auto* angles : {&m.crossing_deg, &m.crossing_polyline_deg}) {
        uint32_t bins[9] = {0};
        for (double d : *angles) ++bins[std::min(8, static_cast<int>(d / 10))];
        std::printf("HIST %s %s median=%.0f n=%zu |", name.c_str(), angles == &m.crossing_deg ? "bezier" : "polyline",
                    median(*angles), angles->size());
        for (uint32_t b : bins) std::printf(" %u", b);
        std::printf("\n");
      }
    }
    const SharpFloor floor = sharpStrokeFloor(name, *model, sharp, net->diagonal, stats);
    // Curves of one representative component per congruence class (D-exo-22).
    const auto shapes = findCongruentComponents(*model, {}, Deadline::never());
    uint32_t distinct = 0;
    for (const auto& c : net->curves)
      distinct += shapes.component_class.empty() || shapes.classes[shapes.component_class[c.component]].front() == c.component;
    auto stage = [&](const char* s) {
      for (const auto& t : net->timings)
        if (t.name == s) return t.ms;
      return 0.0;
    };
    Cell cell{name, {}};
    double draw256 = 0;
    for (int size : sizes) {
      auto camera = makeCamera(ViewParams{}, *model, size, size);
      if (!camera) continue;
      for (const auto& f : formats) {
        exo::DrawOptions d;
        d.format = *formatByName(f);
        if (hidden) d.hidden = exo::Hidden::kDashed;
        d.max_curves = max_curves;
        t0 = Clock::now();
        auto drawing = exo::drawNetwork(*net, *model, *scene, *camera, d, Deadline::never());
        const double ms = msSince(t0);
        if (!drawing) {
          std::fprintf(stderr, "%s %d %s: %s\n", name.c_str(), size, f.c_str(), drawing.error().public_message.c_str());
          continue;
        }
        if (size == 256 && f == "png") draw256 = ms;
        const fs::path file = out / (name + "-" + std::to_string(size) + "." + std::string(fileExtension(d.format)));
        std::ofstream(file, std::ios::binary).write(reinterpret_cast<const char*>(drawing->bytes.data()),
                                                   static_cast<std::streamsize>(drawing->bytes.size()));
        if (f == "png") cell.images.push_back(cv::imdecode(drawing->bytes, cv::IMREAD_GRAYSCALE));
      }
    }
    cells.push_back(std::move(cell));
    if (!simplify_table.empty()) {
      t0 = Clock::now();
      auto mesh = exo::simplifyNetwork(*net, *model, {}, Deadline::never());
      const double simplify_ms = msSince(t0);
      if (mesh) {
        t0 = Clock::now();
        const auto r = exo::compareSimplification(*model, *mesh, {});
        const double compare_ms = msSince(t0);
        auto glb = exo::writeSimplifiedGlb(*mesh, *model, &r);
        if (glb)
          std::ofstream(out / (name + ".exo.glb"), std::ios::binary)
              .write(reinterpret_cast<const char*>(glb->data()), static_cast<std::streamsize>(glb->size()));
        char srow[512];
        std::snprintf(srow, sizeof srow,
                      "| %s | %u | %u | %u | %u | %.2f%% | %u | %.2f%% | %u | %.2f%% | %.0f | %.0f |\n", name.c_str(),
                      r.input_triangles, r.triangles, r.anchors, mesh->empty_patches, 100 * r.hausdorff,
                      r.meshopt_triangles, 100 * r.meshopt_hausdorff, r.sloppy_triangles, 100 * r.sloppy_hausdorff,
                      simplify_ms, compare_ms);
        sd << srow;
        std::fputs(srow, stdout);
      }
    }
    char row[768];
    std::snprintf(row, sizeof row,
                  "| %s | %zu | %zu | %zu | %u (%u/%u) | %u | %u | %zu | %u/%u | %.0f / %.0f; %u | %.0f%% | %d | %.0f | %.0f | %.0f | %.0f | %.0f | %.0f | %.0f |\n",
                  name.c_str(), model->triangles.size(), net->parts.size(), net->patches.size(), m.curves, m.perceptual,
                  m.normal_based, m.chains, distinct, floor.for90, m.fragmented_ends, m.normal_ends, median(m.crossing_deg),
                  median(m.crossing_polyline_deg), m.corner_meetings,
                  m.sharp_length > 0 ? 100.0 * m.sharp_covered / m.sharp_length : 100.0, net->svsa_iterations, bvh_ms, stage("parts"),
                  stage("harmonic"), stage("svsa"), stage("curves"), net_ms, draw256);
    md << row;
    std::fputs(row, stdout);
    std::fflush(stdout);
  }
  if (!budget_table.empty()) {
    std::ofstream(budget_table) << bd.str();
    return 0;
  }
  if (!table.empty()) std::ofstream(table) << md.str();
  if (!simplify_table.empty()) std::ofstream(simplify_table) << sd.str();
  // Contact sheet: columns of (64 | 256) cells with the model name; the large sheet puts the
  // largest size of the first six models in a 3 x 2 grid.
  if (!sheet.empty() && !cells.empty()) {
    const int cols = 4, pad = 8, label = 18;
    int cw = 0, ch = 0;
    for (const auto& c : cells) {
      int w = 0, h = 0;
      for (size_t k = 0; k < c.images.size() && k < 2; ++k) {
        w += c.images[k].cols + pad;
        h = std::max(h, c.images[k].rows);
      }
      cw = std::max(cw, w);
      ch = std::max(ch, h + label);
    }
    const int rows = static_cast<int>((cells.size() + cols - 1) / cols);
    cv::Mat img(rows * (ch + pad) + pad, cols * (cw + pad) + pad, CV_8UC1, cv::Scalar(255));
    for (size_t i = 0; i < cells.size(); ++i) {
      const int x0 = pad + static_cast<int>(i % cols) * (cw + pad), y0 = pad + static_cast<int>(i / cols) * (ch + pad);
      cv::putText(img, cells[i].name, {x0, y0 + 13}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0), 1, cv::LINE_AA);
      int x = x0;
      for (size_t k = 0; k < cells[i].images.size() && k < 2; ++k) {
        const cv::Mat& im = cells[i].images[k];
        im.copyTo(img(cv::Rect(x, y0 + label, im.cols, im.rows)));
        cv::rectangle(img, cv::Rect(x - 1, y0 + label - 1, im.cols + 2, im.rows + 2), cv::Scalar(200));
        x += im.cols + pad;
      }
    }
    cv::imwrite(sheet, img);
  }
  if (!sheet_large.empty() && !cells.empty()) {
    std::vector<cv::Mat> big;
    for (const auto& c : cells)
      if (c.images.size() >= 3 && big.size() < 6 && std::find(large.begin(), large.end(), c.name) != large.end()) {
        cv::Mat im = c.images[2].clone();
        cv::putText(im, c.name, {12, 36}, cv::FONT_HERSHEY_SIMPLEX, 1.0, cv::Scalar(0), 2, cv::LINE_AA);
        cv::rectangle(im, cv::Rect(0, 0, im.cols, im.rows), cv::Scalar(200), 2);
        big.push_back(im);
      }
    if (!big.empty()) {
      const int s = big[0].cols;
      cv::Mat img(s * ((static_cast<int>(big.size()) + 2) / 3), s * std::min<int>(3, static_cast<int>(big.size())), CV_8UC1, cv::Scalar(255));
      for (size_t i = 0; i < big.size(); ++i)
        big[i].copyTo(img(cv::Rect(static_cast<int>(i % 3) * s, static_cast<int>(i / 3) * s, s, s)));
      cv::imwrite(sheet_large, img);
    }
  }
  return 0;
}
