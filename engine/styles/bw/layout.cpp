// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `layout`: abstraction layout optimisation (paper §6, Eq. 1-13; user constraints §6.4).
//
// The halo label h_ij of a boundary occurs only in its own triplet (Eq. 10-11), so it is maximised
// out: equal colours score max(s_merge, s_halo), different colours max(s_contrast, s_invalid).
// What remains is a binary pairwise model over the free patch colours x_v:
//   F(x) = sum_v u_v(x_v) + sum_{pairs} (x_a == x_b ? same : diff) + const,
// with unaries from the background term (Eq. 13) and from terms shared with fixed patches, and
// pairs from boundaries (Eq. 10) and consistency (Eq. 12). Reported energies always come from
// layoutEnergy on the full labelling.
#include "bwthumb/styles/bw/layout.h"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <limits>
#include <utility>

namespace bwthumb::engine {
namespace {

// --- Scores (Eq. 2-9) -------------------------------------------------------------------------

// Activation of Eq. 3 / Eq. 7: max(0, 1 - Width / w). A patch without width shows nothing.
double activation(double width_px, double patch_width_px) {
  if (!(patch_width_px > 0)) return 0.0;
  return std::max(0.0, 1.0 - width_px / patch_width_px);
}

TripletScores scoresFor(const Patch& pi, const Patch& pj, const Boundary& b, bool inclusion,
                        const LayoutOptions& o) {
  const double min_d = std::min(pi.max_dt_px, pj.max_dt_px);
  const double relative = b.length * std::min(pi.area, pj.area);  // Eq. 4
  const double d = std::clamp(b.depth_diff, 0.0, 1.0);
  TripletScores s;
  // Eq. 2 with Eq. 3 (min(2D(P_i), 2D(P_j)) = 2 min(D)) and Eq. 5.
  s.contrast = activation(o.width_px, 2.0 * min_d) * relative * (1.0 - d) *
               (inclusion ? o.w_inclusion : 1.0);
  s.halo = activation(o.width_px, min_d) * relative * d;  // Eq. 6, 7
  s.merge = o.s_merge;                                    // Eq. 8
  s.invalid = o.s_invalid;                                // Eq. 9
  return s;
}

// Table 1 / Eq. 11: score of one triplet labelling.
double tripletValue(const TripletScores& s, uint8_t ci, uint8_t halo, uint8_t cj) {
  const bool same = ci == cj;
  if (!halo) return same ? s.merge : s.contrast;
  return same ? s.halo : s.invalid;
}

// Halo label maximising the triplet for the given colours (ties: disabled).
uint8_t bestHalo(const TripletScores& s, bool same) {
  return same ? (s.halo > s.merge ? 1 : 0) : (s.invalid > s.contrast ? 1 : 0);
}

// Solver-side guard: a non-finite term (never produced by a valid patch graph) must not disable
// pruning or comparisons; it is treated as 0. layoutEnergy still reports the raw value.
double finiteOr0(double v) {
  return std::isfinite(v) ? v : 0.0;
}

uint64_t pairKey(uint32_t a, uint32_t b) {
  if (a > b) std::swap(a, b);
  return (uint64_t{a} << 32) | b;
}

// Unordered inclusion pairs, sorted (D-layout-3: Eq. 5 applies in either direction).
std::vector<uint64_t> inclusionKeys(const PatchGraph& graph) {
  std::vector<uint64_t> keys;
  keys.reserve(graph.inclusions.size());
  for (const auto& e : graph.inclusions) keys.push_back(pairKey(e[0], e[1]));
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

TripletScores boundaryScores(const PatchGraph& graph, const std::vector<uint64_t>& inclusions,
                             uint32_t boundary, const LayoutOptions& o) {
  const Boundary& b = graph.boundaries[boundary];
  assert(b.front < graph.patches.size() && b.back < graph.patches.size());
  const bool inclusion =
      std::binary_search(inclusions.begin(), inclusions.end(), pairKey(b.front, b.back));
  return scoresFor(graph.patches[b.front], graph.patches[b.back], b, inclusion, o);
}

// Relative(P_k, background) of Eq. 13 with b = background_px / perimeter_px and the background's
// area taken as 1 (D-layout-1).
double backgroundRelative(const Patch& p) {
  if (!(p.background_px > 0) || !(p.perimeter_px > 0)) return 0.0;
  return (p.background_px / p.perimeter_px) * std::min(p.area, 1.0);
}

// Congruence class of a component; components outside shapes.component_class form their own.
uint64_t classKey(const ShapeGraph& shapes, uint32_t component) {
  if (component < shapes.component_class.size()) return shapes.component_class[component];
  return (uint64_t{1} << 32) | component;
}

// Patches grouped by congruence class (groups in key order, members in index order); only groups
// with at least two patches.
std::vector<std::vector<uint32_t>> classGroups(const PatchGraph& graph, const ShapeGraph& shapes) {
  std::vector<std::pair<uint64_t, uint32_t>> keyed(graph.patches.size());
  for (uint32_t p = 0; p < graph.patches.size(); ++p) {
    keyed[p] = {classKey(shapes, graph.patches[p].component), p};
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<std::vector<uint32_t>> groups;
  for (size_t i = 0; i < keyed.size();) {
    size_t j = i;
    while (j < keyed.size() && keyed[j].first == keyed[i].first) ++j;
    if (j - i >= 2) {
      std::vector<uint32_t>& g = groups.emplace_back();
      for (size_t k = i; k < j; ++k) g.push_back(keyed[k].second);
    }
    i = j;
  }
  return groups;
}

// sum over unordered pairs of min(a_m, a_n): with areas sorted ascending, a_(k) is the minimum of
// its pairs with every later element.
double sumPairMin(std::vector<double>& areas) {
  // NaNs (invalid input) sort last so that std::sort sees a strict weak order.
  std::sort(areas.begin(), areas.end(),
            [](double l, double r) { return std::isnan(r) ? !std::isnan(l) : l < r; });
  double sum = 0;
  const size_t n = areas.size();
  for (size_t k = 0; k + 1 < n; ++k) sum += areas[k] * static_cast<double>(n - 1 - k);
  return sum;
}

// --- Reduced binary model -----------------------------------------------------------------------

struct PairTerm {
  uint32_t a = 0, b = 0;  // variables, a < b
  double same = 0, diff = 0;
};

struct Reduced {
  std::vector<uint32_t> var_patch;           // variable -> patch
  std::vector<int32_t> patch_var;            // patch -> variable, -1 when fixed
  std::vector<uint8_t> fixed_color;          // per patch (meaningful when fixed)
  std::vector<std::array<double, 2>> unary;  // per variable, indexed by colour
  std::vector<PairTerm> boundary_pairs;      // merged, between free variables
  // Free variables of each class with at least two free members, sorted by (area, variable).
  std::vector<std::vector<uint32_t>> class_vars;
  std::vector<double> var_area;
  std::vector<TripletScores> scores;  // per boundary
  double w_c = 1.0;
};

// Sorts pairs by (a, b), sums duplicates and drops pairs that do not depend on the colours.
std::vector<PairTerm> mergePairs(std::vector<PairTerm> pairs) {
  std::sort(pairs.begin(), pairs.end(), [](const PairTerm& l, const PairTerm& r) {
    return l.a != r.a ? l.a < r.a : l.b < r.b;
  });
  std::vector<PairTerm> out;
  for (const PairTerm& p : pairs) {
    if (!out.empty() && out.back().a == p.a && out.back().b == p.b) {
      out.back().same += p.same;
      out.back().diff += p.diff;
    } else {
      out.push_back(p);
    }
  }
  std::erase_if(out, [](const PairTerm& p) { return p.same == p.diff; });
  return out;
}

Reduced reduce(const PatchGraph& graph, const ShapeGraph& shapes, const LayoutOptions& o) {
  Reduced r;
  r.w_c = finiteOr0(o.w_c);
  const uint32_t n = static_cast<uint32_t>(graph.patches.size());
  r.patch_var.assign(n, -1);
  r.fixed_color.assign(n, kBlack);
  for (uint32_t p = 0; p < n; ++p) {
    const auto it = o.fixed.find(graph.patches[p].component);
    if (it != o.fixed.end()) {
      r.fixed_color[p] = it->second == kWhite ? kWhite : kBlack;
    } else {
      r.patch_var[p] = static_cast<int32_t>(r.var_patch.size());
      r.var_patch.push_back(p);
    }
  }
  const size_t nv = r.var_patch.size();
  r.unary.assign(nv, {0.0, 0.0});
  r.var_area.resize(nv);
  for (size_t v = 0; v < nv; ++v) {
    const Patch& patch = graph.patches[r.var_patch[v]];
    r.var_area[v] = finiteOr0(patch.area);
    r.unary[v][kBlack] += finiteOr0(o.w_b * backgroundRelative(patch));  // Eq. 13: XOR(c_k, white)
  }

  // Eq. 10-11 with the halo maximised out.
  const std::vector<uint64_t> inclusions = inclusionKeys(graph);
  r.scores.resize(graph.boundaries.size());
  std::vector<PairTerm> pairs;
  for (uint32_t bi = 0; bi < graph.boundaries.size(); ++bi) {
    const Boundary& b = graph.boundaries[bi];
    const TripletScores s = boundaryScores(graph, inclusions, bi, o);
    r.scores[bi] = s;
    if (b.front == b.back) continue;  // constant
    const double same = finiteOr0(o.w_n * std::max(s.merge, s.halo));
    const double diff = finiteOr0(o.w_n * std::max(s.contrast, s.invalid));
    const int32_t vf = r.patch_var[b.front], vb = r.patch_var[b.back];
    if (vf < 0 && vb < 0) continue;
    if (vf < 0 || vb < 0) {
      const int32_t v = vf < 0 ? vb : vf;
      const uint8_t c = r.fixed_color[vf < 0 ? b.front : b.back];
      r.unary[v][c] += same;
      r.unary[v][1 - c] += diff;
      continue;
    }
    pairs.push_back({static_cast<uint32_t>(std::min(vf, vb)),
                     static_cast<uint32_t>(std::max(vf, vb)), same, diff});
  }
  r.boundary_pairs = mergePairs(std::move(pairs));

  // Eq. 12: free-fixed pairs become unaries (sorted fixed areas per colour with prefix sums),
  // free-free pairs are kept per class.
  for (const std::vector<uint32_t>& group : classGroups(graph, shapes)) {
    std::array<std::vector<double>, 2> fixed_areas;
    std::vector<uint32_t> free_vars;
    for (uint32_t p : group) {
      if (r.patch_var[p] < 0) {
        fixed_areas[r.fixed_color[p]].push_back(finiteOr0(graph.patches[p].area));
      } else {
        free_vars.push_back(static_cast<uint32_t>(r.patch_var[p]));
      }
    }
    for (int c = 0; c < 2; ++c) {
      std::vector<double>& fa = fixed_areas[c];
      if (fa.empty()) continue;
      std::sort(fa.begin(), fa.end());
      std::vector<double> prefix(fa.size() + 1, 0.0);
      for (size_t k = 0; k < fa.size(); ++k) prefix[k + 1] = prefix[k] + fa[k];
      for (uint32_t v : free_vars) {
        const double a = r.var_area[v];
        const size_t le =
            static_cast<size_t>(std::upper_bound(fa.begin(), fa.end(), a) - fa.begin());
        r.unary[v][c] += finiteOr0(o.w_c * (prefix[le] + a * static_cast<double>(fa.size() - le)));
      }
    }
    if (free_vars.size() >= 2) {
      std::sort(free_vars.begin(), free_vars.end(), [&](uint32_t l, uint32_t rr) {
        return r.var_area[l] != r.var_area[rr] ? r.var_area[l] < r.var_area[rr] : l < rr;
      });
      r.class_vars.push_back(std::move(free_vars));
    }
  }
  return r;
}

// Consistency pairs between free variables: every pair of a class, or for classes larger than
// dense_max each member linked to the `partners` largest members (D-layout-2).
void appendConsistencyPairs(const Reduced& r, bool sparse, uint32_t dense_max, uint32_t partners,
                            std::vector<PairTerm>& out) {
  if (r.w_c == 0) return;
  for (const std::vector<uint32_t>& cls : r.class_vars) {
    const size_t n = cls.size();
    const bool dense = !sparse || n <= dense_max;
    // cls is sorted by area ascending, so for i < j the pair's min area is that of cls[i].
    const size_t hubs = dense ? n : std::min<size_t>(n, std::max<uint32_t>(partners, 1));
    const size_t first_hub = n - hubs;
    for (size_t i = 0; i < n; ++i) {
      for (size_t j = std::max(i + 1, first_hub); j < n; ++j) {
        const uint32_t a = cls[i], b = cls[j];
        out.push_back({std::min(a, b), std::max(a, b), r.w_c * r.var_area[a], 0.0});
      }
    }
  }
}

// Symmetric adjacency (CSR) of a pair list; coupling J = same - diff.
struct PairGraph {
  std::vector<uint32_t> offset, nbr, reverse;
  std::vector<double> coupling;
  size_t pairs = 0;
};

PairGraph makeGraph(size_t nv, const std::vector<PairTerm>& pairs) {
  PairGraph g;
  g.pairs = pairs.size();
  g.offset.assign(nv + 1, 0);
  for (const PairTerm& p : pairs) {
    ++g.offset[p.a + 1];
    ++g.offset[p.b + 1];
  }
  for (size_t v = 0; v < nv; ++v) g.offset[v + 1] += g.offset[v];
  g.nbr.resize(2 * pairs.size());
  g.reverse.resize(2 * pairs.size());
  g.coupling.resize(2 * pairs.size());
  std::vector<uint32_t> fill(g.offset.begin(), g.offset.end() - 1);
  for (const PairTerm& p : pairs) {
    const uint32_t ea = fill[p.a]++, eb = fill[p.b]++;
    g.nbr[ea] = p.b;
    g.nbr[eb] = p.a;
    g.reverse[ea] = eb;
    g.reverse[eb] = ea;
    g.coupling[ea] = g.coupling[eb] = p.same - p.diff;
  }
  return g;
}

uint8_t unaryChoice(const std::array<double, 2>& u) {
  return u[kWhite] > u[kBlack] ? kWhite : kBlack;
}

// --- Max-sum belief propagation -----------------------------------------------------------------

struct BpOutcome {
  std::vector<uint8_t> x;
  uint32_t iterations = 0;
  bool converged = false;
};

// Max-product BP in the log domain (Yedidia et al.) with sequential sweeps and damping. For binary
// variables a message is one number, delta = m(white) - m(black):
//   delta_{i->j} = max(0, h + J) - max(J, h),  h = cavity field of i without j's message.
// Decoding by max-marginals (belief > 0 -> white; ties black).
BpOutcome runBp(const Reduced& r, const PairGraph& g, const LayoutOptions& o) {
  const size_t nv = r.unary.size();
  std::vector<double> field(nv);
  for (size_t v = 0; v < nv; ++v) field[v] = r.unary[v][kWhite] - r.unary[v][kBlack];
  std::vector<double> msg(g.nbr.size(), 0.0);  // msg[e]: from the owner of e to nbr[e]
  const double damping = std::clamp(o.bp_damping, 0.0, 0.99);
  BpOutcome out;
  for (uint32_t it = 1; it <= o.bp_max_iterations; ++it) {
    double max_change = 0;
    for (size_t i = 0; i < nv; ++i) {
      double total = field[i];
      for (uint32_t e = g.offset[i]; e < g.offset[i + 1]; ++e) total += msg[g.reverse[e]];
      for (uint32_t e = g.offset[i]; e < g.offset[i + 1]; ++e) {
        const double h = total - msg[g.reverse[e]];
        const double j = g.coupling[e];
        const double fresh = std::max(0.0, h + j) - std::max(j, h);
        const double next = damping * msg[e] + (1.0 - damping) * fresh;
        max_change = std::max(max_change, std::abs(next - msg[e]));
        msg[e] = next;
      }
    }
    out.iterations = it;
    if (max_change < o.bp_tolerance) {
      out.converged = true;
      break;
    }
  }
  out.x.resize(nv);
  for (size_t i = 0; i < nv; ++i) {
    double belief = field[i];
    for (uint32_t e = g.offset[i]; e < g.offset[i + 1]; ++e) belief += msg[g.reverse[e]];
    out.x[i] = belief > 0 ? kWhite : kBlack;
  }
  return out;
}

// --- Greedy single-flip pass (ICM) with exact dense consistency ---------------------------------

// Fenwick tree over class ranks (sums of area and counts per colour), so that
// sum_{n != v, c_n = c} min(a_v, a_n) costs O(log n).
class ClassSums {
 public:
  ClassSums(const Reduced& r, const std::vector<uint8_t>& x)
      : var_class_(r.unary.size(), -1), var_rank_(r.unary.size(), 0) {
    classes_.resize(r.class_vars.size());
    for (size_t c = 0; c < r.class_vars.size(); ++c) {
      const std::vector<uint32_t>& cls = r.class_vars[c];
      Tree& t = classes_[c];
      for (int col = 0; col < 2; ++col) {
        t.area[col].assign(cls.size() + 1, 0.0);
        t.count[col].assign(cls.size() + 1, 0.0);
      }
      for (size_t k = 0; k < cls.size(); ++k) {
        var_class_[cls[k]] = static_cast<int32_t>(c);
        var_rank_[cls[k]] = static_cast<uint32_t>(k);
        add(t, x[cls[k]], k, r.var_area[cls[k]], 1.0);
      }
    }
  }

  bool inClass(uint32_t v) const { return var_class_[v] >= 0; }

  // sum over other free members n of v's class with colour col of min(a_v, a_n).
  double sameColourSum(uint32_t v, uint8_t col, double area_v) const {
    const Tree& t = classes_[var_class_[v]];
    const size_t k = var_rank_[v];
    const double below_area = prefix(t.area[col], k);
    const double total = prefix(t.count[col], t.count[col].size() - 1);
    const double above_count = total - prefix(t.count[col], k + 1);
    return below_area + area_v * above_count;
  }

  void move(uint32_t v, uint8_t from, uint8_t to, double area_v) {
    Tree& t = classes_[var_class_[v]];
    add(t, from, var_rank_[v], -area_v, -1.0);
    add(t, to, var_rank_[v], area_v, 1.0);
  }

 private:
  struct Tree {
    std::array<std::vector<double>, 2> area, count;  // 1-based Fenwick arrays
  };
  static void add(Tree& t, uint8_t col, size_t k, double area, double count) {
    for (size_t i = k + 1; i < t.area[col].size(); i += i & (~i + 1)) {
      t.area[col][i] += area;
      t.count[col][i] += count;
    }
  }
  // Sum of the first k entries.
  static double prefix(const std::vector<double>& f, size_t k) {
    double s = 0;
    for (size_t i = k; i > 0; i -= i & (~i + 1)) s += f[i];
    return s;
  }
  std::vector<Tree> classes_;
  std::vector<int32_t> var_class_;
  std::vector<uint32_t> var_rank_;
};

// Sweeps the free variables in index order, flipping one whenever that raises F by more than a
// rounding threshold, until no flip helps. Consistency uses every pair of a class.
void greedyFlips(const Reduced& r, std::vector<uint8_t>& x) {
  const size_t nv = r.unary.size();
  const PairGraph g = makeGraph(nv, r.boundary_pairs);
  ClassSums sums(r, x);
  double scale = 1e-300;
  for (const auto& u : r.unary) scale += std::abs(u[0]) + std::abs(u[1]);
  for (const PairTerm& p : r.boundary_pairs) scale += std::abs(p.same) + std::abs(p.diff);
  for (const auto& cls : r.class_vars) {
    for (uint32_t v : cls)
      scale += std::abs(r.w_c) * r.var_area[v] * static_cast<double>(cls.size());
  }
  const double threshold = 1e-13 * scale;
  constexpr int kMaxSweeps = 10000;
  for (int sweep = 0; sweep < kMaxSweeps; ++sweep) {
    bool flipped = false;
    for (uint32_t v = 0; v < nv; ++v) {
      const uint8_t from = x[v], to = static_cast<uint8_t>(1 - from);
      double gain = r.unary[v][to] - r.unary[v][from];
      for (uint32_t e = g.offset[v]; e < g.offset[v + 1]; ++e) {
        gain += x[g.nbr[e]] == to ? g.coupling[e] : -g.coupling[e];
      }
      if (sums.inClass(v)) {
        gain += r.w_c * (sums.sameColourSum(v, to, r.var_area[v]) -
                         sums.sameColourSum(v, from, r.var_area[v]));
      }
      if (gain > threshold) {
        x[v] = to;
        if (sums.inClass(v)) sums.move(v, from, to, r.var_area[v]);
        flipped = true;
      }
    }
    if (!flipped) break;
  }
}

// --- Exact branch and bound ---------------------------------------------------------------------

class BranchAndBound {
 public:
  BranchAndBound(const Reduced& r, const PairGraph& g) : r_(r), g_(g) {}

  // Solves every connected component of g; returns the colours of all free variables.
  std::vector<uint8_t> solve(uint64_t* nodes) {
    const size_t nv = r_.unary.size();
    std::vector<uint8_t> x(nv, kBlack);
    std::vector<uint8_t> seen(nv, 0);
    for (uint32_t start = 0; start < nv; ++start) {
      if (seen[start]) continue;
      std::vector<uint32_t> comp{start};
      seen[start] = 1;
      for (size_t k = 0; k < comp.size(); ++k) {
        for (uint32_t e = g_.offset[comp[k]]; e < g_.offset[comp[k] + 1]; ++e) {
          if (!seen[g_.nbr[e]]) {
            seen[g_.nbr[e]] = 1;
            comp.push_back(g_.nbr[e]);
          }
        }
      }
      std::sort(comp.begin(), comp.end());
      solveComponent(comp, x);
    }
    *nodes = nodes_;
    return x;
  }

 private:
  void solveComponent(const std::vector<uint32_t>& comp, std::vector<uint8_t>& x) {
    if (comp.size() == 1) {
      ++nodes_;
      x[comp[0]] = unaryChoice(r_.unary[comp[0]]);
      return;
    }
    const size_t m = comp.size();
    order_ = variableOrder(comp);
    local_.assign(r_.unary.size(), -1);
    for (size_t k = 0; k < m; ++k) local_[order_[k]] = static_cast<int32_t>(k);

    // Local edges (position indices) and per-depth tails of the bound.
    adj_.assign(m, {});
    edges_.clear();
    for (size_t k = 0; k < m; ++k) {
      const uint32_t v = order_[k];
      for (uint32_t e = g_.offset[v]; e < g_.offset[v + 1]; ++e) {
        const uint32_t q = static_cast<uint32_t>(local_[g_.nbr[e]]);
        adj_[k].push_back({q, g_.coupling[e]});
        if (k < q) edges_.push_back({static_cast<uint32_t>(k), q, g_.coupling[e]});
      }
    }
    positive_tail_.assign(m + 1, 0.0);
    edges_tail_.assign(m + 1, 0);
    for (const LocalEdge& e : edges_) {
      // Both endpoints undecided at depth d iff d <= min position.
      positive_tail_[e.p] += std::max(e.j, 0.0);
      edges_tail_[e.p] += 1;
    }
    for (size_t d = m; d-- > 0;) {
      positive_tail_[d] += positive_tail_[d + 1];
      edges_tail_[d] += edges_tail_[d + 1];
    }
    symmetric_ = true;
    double scale = 1e-300;
    for (uint32_t v : comp) {
      if (r_.unary[v][0] != r_.unary[v][1]) symmetric_ = false;
      scale += std::abs(r_.unary[v][0]) + std::abs(r_.unary[v][1]);
    }
    for (const LocalEdge& e : edges_) scale += std::abs(e.j);
    slack_ = 1e-12 * scale;

    eu_.resize(m);
    for (size_t k = 0; k < m; ++k) eu_[k] = r_.unary[order_[k]];
    cur_.assign(m, kBlack);

    // Incumbent: unary choice improved by single flips (local to the component).
    best_ = cur_;
    for (size_t k = 0; k < m; ++k) best_[k] = unaryChoice(eu_[k]);
    localFlips(best_);
    if (symmetric_ && best_[0] == kWhite) {
      for (uint8_t& c : best_) c = static_cast<uint8_t>(1 - c);
    }
    best_value_ = evaluate(best_);
    partial_ = 0;
    trail_.clear();
    search(0);
    for (size_t k = 0; k < m; ++k) x[order_[k]] = best_[k];
  }

  // Highest total weight first, then always the variable most strongly tied to those already
  // ordered (ties: larger weight, then lower index).
  std::vector<uint32_t> variableOrder(const std::vector<uint32_t>& comp) const {
    const size_t m = comp.size();
    std::vector<double> weight(m), tie(m, 0.0);
    std::vector<int32_t> pos(r_.unary.size(), -1);
    for (size_t k = 0; k < m; ++k) pos[comp[k]] = static_cast<int32_t>(k);
    for (size_t k = 0; k < m; ++k) {
      const uint32_t v = comp[k];
      weight[k] = std::abs(r_.unary[v][1] - r_.unary[v][0]);
      for (uint32_t e = g_.offset[v]; e < g_.offset[v + 1]; ++e)
        weight[k] += std::abs(g_.coupling[e]);
    }
    std::vector<uint8_t> used(m, 0);
    std::vector<uint32_t> order;
    for (size_t step = 0; step < m; ++step) {
      size_t pick = m;
      for (size_t k = 0; k < m; ++k) {
        if (used[k]) continue;
        if (pick == m || tie[k] > tie[pick] || (tie[k] == tie[pick] && weight[k] > weight[pick])) {
          pick = k;
        }
      }
      used[pick] = 1;
      order.push_back(comp[pick]);
      const uint32_t v = comp[pick];
      for (uint32_t e = g_.offset[v]; e < g_.offset[v + 1]; ++e) {
        tie[static_cast<size_t>(pos[g_.nbr[e]])] += std::abs(g_.coupling[e]);
      }
    }
    return order;
  }

  // Reduced energy of a component labelling (positions), without constants; fixed summation order.
  double evaluate(const std::vector<uint8_t>& y) const {
    double sum = 0;
    for (size_t k = 0; k < y.size(); ++k) sum += r_.unary[order_[k]][y[k]];
    for (const LocalEdge& e : edges_) {
      if (y[e.p] == y[e.q]) sum += e.j;
    }
    return sum;
  }

  void localFlips(std::vector<uint8_t>& y) const {
    const double threshold = slack_;
    for (size_t sweep = 0; sweep < 1000; ++sweep) {
      bool flipped = false;
      for (size_t k = 0; k < y.size(); ++k) {
        const uint8_t to = static_cast<uint8_t>(1 - y[k]);
        double gain = r_.unary[order_[k]][to] - r_.unary[order_[k]][y[k]];
        for (const auto& [q, j] : adj_[k]) gain += y[q] == to ? j : -j;
        if (gain > threshold) {
          y[k] = to;
          flipped = true;
        }
      }
      if (!flipped) break;
    }
  }

  void offer(const std::vector<uint8_t>& y) {
    const double value = evaluate(y);
    if (value > best_value_ || (value == best_value_ && y < best_)) {
      best_value_ = value;
      best_ = y;
    }
  }

  // Depth-first over positions, black before white. Bound (max possible completion) =
  // partial + sum over undecided of max(effective unary) + positive couplings among undecided.
  void search(size_t depth) {
    ++nodes_;
    const size_t m = order_.size();
    if (depth == m) {
      offer(cur_);
      return;
    }
    double bound = partial_ + positive_tail_[depth];
    for (size_t k = depth; k < m; ++k) bound += std::max(eu_[k][0], eu_[k][1]);
    if (bound < best_value_ - slack_) return;
    if (edges_tail_[depth] == 0) {
      // No coupling left among the undecided: each takes its best colour (ties black).
      for (size_t k = depth; k < m; ++k) cur_[k] = unaryChoice(eu_[k]);
      offer(cur_);
      return;
    }
    const int colours = (depth == 0 && symmetric_) ? 1 : 2;  // global flip symmetry
    for (int c = 0; c < colours; ++c) {
      const uint8_t col = static_cast<uint8_t>(c);
      const size_t mark = trail_.size();
      const double saved_partial = partial_;
      cur_[depth] = col;
      partial_ += eu_[depth][col];
      for (const auto& [q, j] : adj_[depth]) {
        if (q <= depth) continue;
        trail_.push_back({q, eu_[q]});
        eu_[q][col] += j;
      }
      search(depth + 1);
      while (trail_.size() > mark) {
        eu_[trail_.back().first] = trail_.back().second;
        trail_.pop_back();
      }
      partial_ = saved_partial;
    }
  }

  struct LocalEdge {
    uint32_t p, q;
    double j;
  };

  const Reduced& r_;
  const PairGraph& g_;
  uint64_t nodes_ = 0;
  std::vector<uint32_t> order_;
  std::vector<int32_t> local_;
  std::vector<std::vector<std::pair<uint32_t, double>>> adj_;
  std::vector<LocalEdge> edges_;
  std::vector<double> positive_tail_;
  std::vector<uint32_t> edges_tail_;
  bool symmetric_ = false;
  double slack_ = 0;
  std::vector<std::array<double, 2>> eu_;
  std::vector<uint8_t> cur_, best_;
  double best_value_ = 0;
  double partial_ = 0;
  std::vector<std::pair<uint32_t, std::array<double, 2>>> trail_;
};

// --- Assembly -----------------------------------------------------------------------------------

// Halos for the current colours (Eq. 10-11 maximised out), as finish() derives them.
void deriveHalos(const PatchGraph& graph, const Reduced& r, Labels* labels) {
  for (size_t b = 0; b < graph.boundaries.size(); ++b) {
    const Boundary& bd = graph.boundaries[b];
    labels->halo[b] = bestHalo(r.scores[b], labels->color[bd.front] == labels->color[bd.back]);
  }
}

Labels finish(const PatchGraph& graph, const ShapeGraph& shapes, const LayoutOptions& o,
              const Reduced& r, const std::vector<uint8_t>& x) {
  Labels labels;
  labels.color = r.fixed_color;
  for (size_t v = 0; v < x.size(); ++v) labels.color[r.var_patch[v]] = x[v];
  labels.halo.resize(graph.boundaries.size());
  deriveHalos(graph, r, &labels);
  labels.energy = layoutEnergy(graph, shapes, labels, o, &labels.energy_neighbor,
                               &labels.energy_consistency, &labels.energy_background);
  labels.stats.variables = static_cast<uint32_t>(x.size());
  return labels;
}

Labels exactFromReduced(const PatchGraph& graph, const ShapeGraph& shapes, const LayoutOptions& o,
                        const Reduced& r) {
  std::vector<PairTerm> pairs = r.boundary_pairs;
  appendConsistencyPairs(r, /*sparse=*/false, 0, 0, pairs);
  const PairGraph g = makeGraph(r.unary.size(), mergePairs(std::move(pairs)));
  BranchAndBound bnb(r, g);
  uint64_t nodes = 0;
  const std::vector<uint8_t> x = bnb.solve(&nodes);
  Labels labels = finish(graph, shapes, o, r, x);
  labels.stats.solver = "exact";
  labels.stats.converged = true;
  labels.stats.nodes_explored = nodes;
  return labels;
}

// D-quality-6: one colour per congruence class whose visible members are single free patches.
void tieCongruent(const PatchGraph& graph, const ShapeGraph& shapes, const LayoutOptions& o,
                  const Reduced& r, Labels* labels) {
  for (const std::vector<uint32_t>& group : classGroups(graph, shapes)) {
    // Members: components of the class; each must own exactly one patch, and that patch be free.
    std::vector<std::pair<uint32_t, uint32_t>> by_component;  // (component, patch)
    for (uint32_t p : group) by_component.push_back({graph.patches[p].component, p});
    std::sort(by_component.begin(), by_component.end());
    bool single = true;
    for (size_t k = 0; k < by_component.size(); ++k) {
      if (k > 0 && by_component[k].first == by_component[k - 1].first) single = false;
      if (r.patch_var[by_component[k].second] < 0) single = false;
    }
    if (!single) continue;
    const uint8_t first = labels->color[group[0]];
    if (std::all_of(group.begin(), group.end(), [&](uint32_t p) { return labels->color[p] == first; }))
      continue;
    Labels best;
    for (uint8_t c : {uint8_t{kBlack}, uint8_t{kWhite}}) {
      Labels trial = *labels;
      for (uint32_t p : group) trial.color[p] = c;
      deriveHalos(graph, r, &trial);
      trial.energy = layoutEnergy(graph, shapes, trial, o, &trial.energy_neighbor,
                                  &trial.energy_consistency, &trial.energy_background);
      if (best.color.empty() || trial.energy > best.energy) best = std::move(trial);
    }
    *labels = std::move(best);
  }
}

}  // namespace

TripletScores tripletScores(const PatchGraph& graph, uint32_t boundary,
                            const LayoutOptions& options) {
  assert(boundary < graph.boundaries.size());
  const Boundary& b = graph.boundaries[boundary];
  bool inclusion = false;
  for (const auto& e : graph.inclusions) {
    if (pairKey(e[0], e[1]) == pairKey(b.front, b.back)) inclusion = true;
  }
  return scoresFor(graph.patches[b.front], graph.patches[b.back], b, inclusion, options);
}

double layoutEnergy(const PatchGraph& graph, const ShapeGraph& shapes, const Labels& labels,
                    const LayoutOptions& options, double* neighbor, double* consistency,
                    double* background) {
  assert(labels.color.size() == graph.patches.size());
  assert(labels.halo.size() == graph.boundaries.size());
  const std::vector<uint64_t> inclusions = inclusionKeys(graph);
  double fn = 0;  // Eq. 10
  for (uint32_t b = 0; b < graph.boundaries.size(); ++b) {
    const Boundary& bd = graph.boundaries[b];
    fn += tripletValue(boundaryScores(graph, inclusions, b, options), labels.color[bd.front],
                       labels.halo[b], labels.color[bd.back]);
  }
  double fc = 0;  // Eq. 12: XNOR(c_m, c_n) * min(a(P_m), a(P_n)) over pairs within a class
  for (const std::vector<uint32_t>& group : classGroups(graph, shapes)) {
    std::array<std::vector<double>, 2> areas;
    for (uint32_t p : group)
      areas[labels.color[p] == kWhite ? 1 : 0].push_back(graph.patches[p].area);
    fc += sumPairMin(areas[0]);
    fc += sumPairMin(areas[1]);
  }
  double fb = 0;  // Eq. 13: XOR(c_k, white) * Relative(P_k, background)
  for (size_t p = 0; p < graph.patches.size(); ++p) {
    if (labels.color[p] != kWhite) fb += backgroundRelative(graph.patches[p]);
  }
  if (neighbor) *neighbor = fn;
  if (consistency) *consistency = fc;
  if (background) *background = fb;
  return options.w_n * fn + options.w_c * fc + options.w_b * fb;  // Eq. 1
}

Labels solveExact(const PatchGraph& graph, const ShapeGraph& shapes, const LayoutOptions& options) {
  const Reduced r = reduce(graph, shapes, options);
  assert(r.unary.size() <= 40);
  return exactFromReduced(graph, shapes, options, r);
}

Labels optimizeLayout(const PatchGraph& graph, const ShapeGraph& shapes,
                      const LayoutOptions& options) {
  const Reduced r = reduce(graph, shapes, options);
  const size_t nv = r.unary.size();
  std::vector<PairTerm> pairs = r.boundary_pairs;
  appendConsistencyPairs(r, /*sparse=*/true, options.consistency_dense_max,
                         options.consistency_partners, pairs);
  pairs = mergePairs(std::move(pairs));
  auto tied = [&](Labels labels) {
    if (options.tie_congruent) tieCongruent(graph, shapes, options, r, &labels);
    return labels;
  };
  if (pairs.empty()) {
    // No interaction between free patches: each colour follows its own unary terms.
    std::vector<uint8_t> x(nv);
    for (size_t v = 0; v < nv; ++v) x[v] = unaryChoice(r.unary[v]);
    Labels labels = finish(graph, shapes, options, r, x);
    labels.stats.solver = "trivial";
    labels.stats.converged = true;
    return tied(std::move(labels));
  }
  const size_t exact_limit = std::min<size_t>(options.exact_max_variables, 40);
  if (!options.force_bp && nv <= exact_limit) return tied(exactFromReduced(graph, shapes, options, r));

  const PairGraph g = makeGraph(nv, pairs);
  BpOutcome bp = runBp(r, g, options);
  greedyFlips(r, bp.x);
  Labels labels = finish(graph, shapes, options, r, bp.x);
  labels.stats.solver = "bp";
  labels.stats.iterations = bp.iterations;
  labels.stats.converged = bp.converged;
  return tied(std::move(labels));
}

}  // namespace bwthumb::engine
