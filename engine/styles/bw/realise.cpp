// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `realise`: feature-line tracing (§6.1) and layout realisation (§6.2).
#include "bwthumb/styles/bw/realise.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numeric>
#include <tuple>
#include <opencv2/imgproc.hpp>

#include "core/bands.h"
#include "core/disjoint_sets.h"

namespace bwthumb::engine {
namespace {

// Inclusive pixel rectangle; empty when x0 > x1 or y0 > y1.
struct Box {
  int x0 = 0, y0 = 0, x1 = -1, y1 = -1;
  bool empty() const { return x0 > x1 || y0 > y1; }
  void extend(int x, int y) {
    if (empty()) {
      *this = {x, y, x, y};
      return;
    }
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  }
  Box grown(int r) const { return empty() ? *this : Box{x0 - r, y0 - r, x1 + r, y1 + r}; }
  Box clipped(const Box& o) const {
    Box b{std::max(x0, o.x0), std::max(y0, o.y0), std::min(x1, o.x1), std::min(y1, o.y1)};
    return b;
  }
  int width() const { return x1 - x0 + 1; }
  int height() const { return y1 - y0 + 1; }
};

// Clips the parametric segment p0 + t (p1 - p0), t in [*ta, *tb], to [0,w] x [0,h] (Liang-Barsky).
bool clipSegment(double x0, double y0, double x1, double y1, double w, double h, double* ta,
                 double* tb) {
  const double dx = x1 - x0, dy = y1 - y0;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {x0, w - x0, y0, h - y0};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0) {
      if (q[i] < 0) return false;
      continue;
    }
    const double r = q[i] / p[i];
    if (p[i] < 0) {
      *ta = std::max(*ta, r);
    } else {
      *tb = std::min(*tb, r);
    }
  }
  return *ta <= *tb;
}

// True when a pixel with a label other than `label` (or the background) lies within Chebyshev
// distance r of (x, y); pixels outside the image count as background.
bool nearOtherLabel(const PatchGraph& g, int x, int y, int32_t label, int r) {
  for (int yy = y - r; yy <= y + r; ++yy) {
    for (int xx = x - r; xx <= x + r; ++xx) {
      if (xx < 0 || yy < 0 || xx >= g.width || yy >= g.height) return true;
      if (g.labels[static_cast<size_t>(yy) * g.width + xx] != label) return true;
    }
  }
  return false;
}

// Paints every pixel of patch `patch` whose Euclidean distance to the nearest source pixel is at
// most `radius` (inside the patch's box, clipped to the image) with `colour`. Sources are given as
// (x, y) pairs with bounding box `sources_box`. Returns how many (pixel, covering source) hits
// were painted: 0 exactly when nothing was.
//
// Two exact ways, chosen by estimated cost: stamping a disk at every source (row spans from a
// half-width table; cheap for the thin chains that halos and feature lines start from), or one
// exact distance transform over the band (cheap when sources are many and the band is small).
// Both test float(sqrt(dx^2 + dy^2)) <= radius + 1e-4, as OpenCV's DIST_MASK_PRECISE transform
// yields the correctly rounded float square root of the integer squared distance.
uint64_t sculpt(const PatchGraph& g, int32_t patch, const std::vector<cv::Point>& sources,
                const Box& sources_box, const Box& patch_box, double radius, uint8_t colour,
                std::vector<uint8_t>* pixels) {
  const Box image{0, 0, g.width - 1, g.height - 1};
  const int r = static_cast<int>(std::ceil(radius));
  const Box band = sources_box.grown(r).clipped(patch_box).clipped(image);
  if (band.empty() || sources.empty()) return 0;
  const float limit = static_cast<float>(radius) + 1e-4f;
  // Every source within `radius` of a band pixel lies in `band` grown by r.
  const Box dt_box = band.grown(r).clipped(image);

  std::vector<int> half(static_cast<size_t>(2 * r + 1), -1);  // per dy + r: max |dx|, -1: none
  double disk_px = 0;
  for (int dy = -r; dy <= r; ++dy) {
    int hw = -1;
    while (hw + 1 <= r && std::sqrt(static_cast<float>((hw + 1) * (hw + 1) + dy * dy)) <= limit)
      ++hw;
    half[static_cast<size_t>(dy + r)] = hw;
    disk_px += 2.0 * hw + 1;
  }
  // Measured per pixel: a stamped span pixel ~1 ns, a transformed pixel ~8 ns (two passes, float).
  const double stamp_cost = static_cast<double>(sources.size()) * disk_px;
  const double dt_cost = 8.0 * static_cast<double>(dt_box.width()) * dt_box.height();
  uint64_t painted = 0;
  if (stamp_cost <= dt_cost) {
    for (const cv::Point& s : sources) {
      for (int dy = -r; dy <= r; ++dy) {
        const int y = s.y + dy, hw = half[static_cast<size_t>(dy + r)];
        if (y < band.y0 || y > band.y1 || hw < 0) continue;
        const int x0 = std::max(band.x0, s.x - hw), x1 = std::min(band.x1, s.x + hw);
        const size_t row = static_cast<size_t>(y) * g.width;
        const int32_t* lab = g.labels.data() + row;
        uint8_t* px = pixels->data() + row;
        for (int x = x0; x <= x1; ++x) {
          if (lab[x] != patch) continue;
          px[x] = colour;
          ++painted;
        }
      }
    }
    return painted;
  }

  cv::Mat src(dt_box.height(), dt_box.width(), CV_8U, cv::Scalar(255));
  for (const cv::Point& s : sources) {
    if (s.x >= dt_box.x0 && s.x <= dt_box.x1 && s.y >= dt_box.y0 && s.y <= dt_box.y1) {
      src.at<uint8_t>(s.y - dt_box.y0, s.x - dt_box.x0) = 0;
    }
  }
  cv::Mat dist;
  cv::distanceTransform(src, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  for (int y = band.y0; y <= band.y1; ++y) {
    const float* drow = dist.ptr<float>(y - dt_box.y0);
    const size_t row = static_cast<size_t>(y) * g.width;
    for (int x = band.x0; x <= band.x1; ++x) {
      if (g.labels[row + x] != patch || drow[x - dt_box.x0] > limit) continue;
      (*pixels)[row + x] = colour;
      ++painted;
    }
  }
  return painted;
}

// D-quality-4: unites lines of one component whose pixels lie within `gap` (Chebyshev) of each
// other, through junctions, patch boundaries and small breaks, and gives every line its chain's
// summed length. `line_pixels` is the sorted set of all line pixels.
void chainFeatureLines(const PatchGraph& g, const std::vector<uint32_t>& line_pixels, int gap,
                       std::vector<FeatureLine>* lines) {
  const size_t n = line_pixels.size();
  std::vector<uint32_t> line_of(n, 0);
  for (uint32_t l = 0; l < lines->size(); ++l) {
    for (uint32_t px : (*lines)[l].pixels) {
      const auto it = std::lower_bound(line_pixels.begin(), line_pixels.end(), px);
      line_of[static_cast<size_t>(it - line_pixels.begin())] = l;
    }
  }
  auto componentOf = [&](uint32_t l) { return g.patches[(*lines)[l].patch].component; };
  DisjointSets chains(lines->size());
  const int w = g.width, h = g.height;
  for (size_t a = 0; a < n; ++a) {
    const int x = static_cast<int>(line_pixels[a] % static_cast<uint32_t>(w));
    const int y = static_cast<int>(line_pixels[a] / static_cast<uint32_t>(w));
    const uint32_t la = line_of[a];
    // Only neighbours later in raster order: every pair is seen once.
    for (int yy = y; yy <= std::min(h - 1, y + gap); ++yy) {
      const int x0 = std::max(0, x - gap), x1 = std::min(w - 1, x + gap);
      const uint32_t lo = static_cast<uint32_t>(yy) * static_cast<uint32_t>(w) + static_cast<uint32_t>(x0);
      const uint32_t hi = static_cast<uint32_t>(yy) * static_cast<uint32_t>(w) + static_cast<uint32_t>(x1);
      for (auto it = std::lower_bound(line_pixels.begin(), line_pixels.end(), lo);
           it != line_pixels.end() && *it <= hi; ++it) {
        const uint32_t lb = line_of[static_cast<size_t>(it - line_pixels.begin())];
        if (lb != la && componentOf(lb) == componentOf(la)) chains.unite(la, lb);
      }
    }
  }
  std::vector<double> total(lines->size(), 0.0);
  std::vector<uint32_t> first(lines->size(), UINT32_MAX);
  for (uint32_t l = 0; l < lines->size(); ++l) {
    const uint32_t root = chains.find(l);
    total[root] += (*lines)[l].length_px;
    first[root] = std::min(first[root], (*lines)[l].chain);
  }
  for (uint32_t l = 0; l < lines->size(); ++l) {
    (*lines)[l].chain_length_px = total[chains.find(l)];
    (*lines)[l].chain = first[chains.find(l)];
  }
}

// Pixels of patch `from` 4-adjacent to patch `to` (the centres of a halo's disks, §6.2), and their
// bounding box.
void haloSources(const PatchGraph& graph, uint32_t from, uint32_t to, const std::vector<Box>& boxes,
                 std::vector<cv::Point>* sources, Box* sources_box) {
  const Box image{0, 0, graph.width - 1, graph.height - 1};
  const int32_t f = static_cast<int32_t>(from), t = static_cast<int32_t>(to);
  const Box scan = boxes[from].clipped(boxes[to].grown(1)).clipped(image);
  sources->clear();
  *sources_box = Box{};
  for (int y = scan.y0; y <= scan.y1 && !scan.empty(); ++y) {
    const size_t row = static_cast<size_t>(y) * graph.width;
    for (int x = scan.x0; x <= scan.x1; ++x) {
      if (graph.labels[row + x] != f) continue;
      const bool touches = (x > 0 && graph.labels[row + x - 1] == t) ||
                           (x + 1 < graph.width && graph.labels[row + x + 1] == t) ||
                           (y > 0 && graph.labels[row + x - graph.width] == t) ||
                           (y + 1 < graph.height && graph.labels[row + x + graph.width] == t);
      if (!touches) continue;
      sources->emplace_back(x, y);
      sources_box->extend(x, y);
    }
  }
}

// Bounding box of every patch, measured on the label image.
std::vector<Box> patchBoxes(const PatchGraph& graph) {
  std::vector<Box> boxes(graph.patches.size());
  for (int y = 0; y < graph.height; ++y) {
    const size_t row = static_cast<size_t>(y) * graph.width;
    for (int x = 0; x < graph.width; ++x) {
      const int32_t l = graph.labels[row + x];
      if (l != kBackground) boxes[static_cast<size_t>(l)].extend(x, y);
    }
  }
  return boxes;
}

// Pixels of patch `cut` that a halo of `width_px` along its boundary with `other` covers.
// `scratch` (one byte per pixel, all 0) is left all 0.
uint64_t haloBandPixels(const PatchGraph& graph, uint32_t other, uint32_t cut, double width_px,
                        const std::vector<Box>& boxes, std::vector<cv::Point>* sources,
                        std::vector<uint8_t>* scratch) {
  Box sources_box;
  haloSources(graph, other, cut, boxes, sources, &sources_box);
  if (sculpt(graph, static_cast<int32_t>(cut), *sources, sources_box, boxes[cut], width_px, 1,
             scratch) == 0)
    return 0;
  const Box image{0, 0, graph.width - 1, graph.height - 1};
  const Box band =
      sources_box.grown(static_cast<int>(std::ceil(width_px))).clipped(boxes[cut]).clipped(image);
  uint64_t n = 0;
  for (int y = band.y0; y <= band.y1; ++y) {
    uint8_t* px = scratch->data() + static_cast<size_t>(y) * graph.width;
    for (int x = band.x0; x <= band.x1; ++x) {
      n += px[x];
      px[x] = 0;
    }
  }
  return n;
}

}  // namespace

std::vector<FeatureLine> traceProjectedFeatureLines(const std::vector<ProjectedEdge>& edges,
                                                    const ProjectionInfo& projection,
                                                    const RenderBuffers& buffers,
                                                    const PatchGraph& graph, double width_px,
                                                    const FeatureLineOptions& options) {
  assert(buffers.width == graph.width && buffers.height == graph.height);
  const int w = graph.width, h = graph.height;
  if (w <= 0 || h <= 0) return {};
  assert(graph.labels.size() == static_cast<size_t>(w) * h);
  assert(buffers.depth.size() == graph.labels.size() &&
         buffers.component.size() == graph.labels.size());

  // 1. Rasterise visible edge pixels (§6.1 "project sharp edges to 2D"), edges in contiguous
  // chunks on `options.threads` threads; each chunk collects its own pixels, and the sort below
  // makes the result independent of the chunking.
  constexpr int kMinEdgesPerChunk = 2048;
  const int edge_count = static_cast<int>(std::min<size_t>(edges.size(), INT32_MAX));
  const int chunks = bandCount(edge_count, options.threads, kMinEdgesPerChunk);
  std::vector<std::vector<uint32_t>> chunk_pixels(static_cast<size_t>(chunks));
  forEachBand(edge_count, chunks, [&](int chunk, int first, int last) {
    std::vector<uint32_t>& found = chunk_pixels[static_cast<size_t>(chunk)];
    for (int ei = first; ei < last; ++ei) {
      const ProjectedEdge& e = edges[static_cast<size_t>(ei)];
      const double vals[6] = {e.x0, e.y0, e.x1, e.y1, e.depth0, e.depth1};
      if (!std::all_of(std::begin(vals), std::end(vals),
                       [](double v) { return std::isfinite(v); })) {
        continue;
      }
      if (projection.perspective && (e.depth0 <= 0 || e.depth1 <= 0)) continue;
      double ta = 0, tb = 1;
      if (!clipSegment(e.x0, e.y0, e.x1, e.y1, w, h, &ta, &tb)) continue;
      const double dx = e.x1 - e.x0, dy = e.y1 - e.y0;
      const double span = std::max(std::abs(dx), std::abs(dy)) * (tb - ta);
      const int steps = std::max(1, static_cast<int>(std::ceil(span)));
      int last_x = -1, last_y = -1;
      for (int k = 0; k <= steps; ++k) {
        const double t = ta + (tb - ta) * k / steps;
        const int x = std::clamp(static_cast<int>(std::floor(e.x0 + t * dx)), 0, w - 1);
        const int y = std::clamp(static_cast<int>(std::floor(e.y0 + t * dy)), 0, h - 1);
        if (x == last_x && y == last_y) continue;
        last_x = x;
        last_y = y;
        const size_t i = static_cast<size_t>(y) * w + x;
        if (buffers.component[i] != e.component || graph.labels[i] == kBackground) continue;
        // Perspective: 1/depth is affine in image space; orthographic: depth is.
        const double depth = projection.perspective ? 1.0 / ((1.0 - t) / e.depth0 + t / e.depth1)
                                                    : (1.0 - t) * e.depth0 + t * e.depth1;
        const double footprint =
            projection.perspective ? projection.pixel_size * depth : projection.pixel_size;
        if (!(std::abs(static_cast<double>(buffers.depth[i]) - depth) <=
              options.depth_tolerance_px * footprint)) {
          continue;
        }
        const int32_t label = graph.labels[i];
        if (nearOtherLabel(graph, x, y, label, options.boundary_clearance_px)) continue;
        found.push_back(static_cast<uint32_t>(i));
      }
    }
  });
  std::vector<uint32_t> line_pixels;
  if (chunks == 1) {
    line_pixels = std::move(chunk_pixels[0]);
  } else {
    size_t total = 0;
    for (const auto& c : chunk_pixels) total += c.size();
    line_pixels.reserve(total);
    for (const auto& c : chunk_pixels) line_pixels.insert(line_pixels.end(), c.begin(), c.end());
  }
  std::sort(line_pixels.begin(), line_pixels.end());
  line_pixels.erase(std::unique(line_pixels.begin(), line_pixels.end()), line_pixels.end());

  // 2. Trace ("flood") 8-connected runs per patch. Kruskal with axis links (1) before diagonal
  // links (sqrt 2) yields the minimum spanning tree, whose weight is the traced length.
  const size_t n = line_pixels.size();
  auto localId = [&](int x, int y) -> int64_t {
    if (x < 0 || y < 0 || x >= w || y >= h) return -1;
    const uint32_t idx =
        static_cast<uint32_t>(y) * static_cast<uint32_t>(w) + static_cast<uint32_t>(x);
    auto it = std::lower_bound(line_pixels.begin(), line_pixels.end(), idx);
    return (it != line_pixels.end() && *it == idx) ? it - line_pixels.begin() : -1;
  };
  DisjointSets sets(n);
  std::vector<double> tree_length(n, 0.0);
  const int axis[2][2] = {{1, 0}, {0, 1}};
  const int diagonal[2][2] = {{1, 1}, {-1, 1}};
  for (int pass = 0; pass < 2; ++pass) {
    const auto& offsets = pass == 0 ? axis : diagonal;
    const double step = pass == 0 ? 1.0 : std::sqrt(2.0);
    for (size_t a = 0; a < n; ++a) {
      const int x = static_cast<int>(line_pixels[a] % static_cast<uint32_t>(w));
      const int y = static_cast<int>(line_pixels[a] / static_cast<uint32_t>(w));
      for (const auto& o : offsets) {
        const int64_t b = localId(x + o[0], y + o[1]);
        if (b < 0 || graph.labels[line_pixels[a]] != graph.labels[line_pixels[b]]) continue;
        const uint32_t ra = sets.find(static_cast<uint32_t>(a));
        const uint32_t rb = sets.find(static_cast<uint32_t>(b));
        if (ra == rb) continue;
        const double merged = tree_length[ra] + tree_length[rb] + step;
        sets.unite(ra, rb);
        tree_length[sets.find(ra)] = merged;
      }
    }
  }

  std::vector<FeatureLine> lines;
  std::vector<int64_t> line_of_root(n, -1);
  for (size_t a = 0; a < n; ++a) {  // ascending pixel order: lines appear by first pixel
    const uint32_t root = sets.find(static_cast<uint32_t>(a));
    if (line_of_root[root] < 0) {
      line_of_root[root] = static_cast<int64_t>(lines.size());
      FeatureLine line;
      line.patch = static_cast<uint32_t>(graph.labels[line_pixels[a]]);
      line.length_px = tree_length[root];
      lines.push_back(std::move(line));
    }
    lines[static_cast<size_t>(line_of_root[root])].pixels.push_back(line_pixels[a]);
  }
  for (FeatureLine& line : lines) {
    line.chain_length_px = line.length_px;
    line.chain = line.pixels.front();  // pixels ascend
  }
  if (options.chain_gap_px > 0) chainFeatureLines(graph, line_pixels, options.chain_gap_px, &lines);
  keepFeatureLines(graph, width_px, options, &lines);
  std::stable_sort(lines.begin(), lines.end(),
                   [](const FeatureLine& a, const FeatureLine& b) { return a.patch < b.patch; });
  return lines;
}

void keepFeatureLines(const PatchGraph& graph, double width_px, const FeatureLineOptions& options,
                      std::vector<FeatureLine>* lines, const ShapeGraph* shapes) {
  const double need = options.w_f * width_px;
  std::vector<uint8_t> long_enough(lines->size());
  for (size_t l = 0; l < lines->size(); ++l) {
    assert((*lines)[l].patch < graph.patches.size());
    long_enough[l] = (*lines)[l].chain_length_px > need;
  }
  if (options.alike_congruent && shapes != nullptr) {
    // D-quality-8: chains per component (id, length), ranked longest first; rank k of a class
    // passes when the rank-k chain of any member passes.
    const auto classOf = [&](uint32_t c) -> int64_t {
      return c < shapes->component_class.size() &&
                     shapes->classes[shapes->component_class[c]].size() >= 2
                 ? static_cast<int64_t>(shapes->component_class[c])
                 : -1;
    };
    struct Chain {
      int64_t cls;
      uint32_t component, id;
      double length;
    };
    std::vector<Chain> chains;
    for (const FeatureLine& line : *lines) {
      const uint32_t c = graph.patches[line.patch].component;
      const int64_t k = classOf(c);
      if (k >= 0) chains.push_back({k, c, line.chain, line.chain_length_px});
    }
    std::sort(chains.begin(), chains.end(), [](const Chain& a, const Chain& b) {
      if (a.cls != b.cls) return a.cls < b.cls;
      if (a.component != b.component) return a.component < b.component;
      if (a.length != b.length) return a.length > b.length;
      return a.id < b.id;
    });
    chains.erase(std::unique(chains.begin(), chains.end(),
                             [](const Chain& a, const Chain& b) {
                               return a.component == b.component && a.id == b.id;
                             }),
                 chains.end());
    // (class, rank) -> passes; (component, chain id) -> (class, rank).
    using RankKey = std::pair<int64_t, uint32_t>;
    using ChainKey = std::pair<uint32_t, uint32_t>;
    std::vector<std::pair<RankKey, bool>> rank_pass;
    std::vector<std::pair<ChainKey, RankKey>> rank_of;
    for (size_t i = 0; i < chains.size();) {
      size_t j = i;
      while (j < chains.size() && chains[j].component == chains[i].component) ++j;
      for (size_t k = i; k < j; ++k) {
        const RankKey key{chains[k].cls, static_cast<uint32_t>(k - i)};
        rank_pass.push_back({key, chains[k].length > need});
        rank_of.push_back({{chains[k].component, chains[k].id}, key});
      }
      i = j;
    }
    std::sort(rank_pass.begin(), rank_pass.end());
    std::sort(rank_of.begin(), rank_of.end());
    for (size_t l = 0; l < lines->size(); ++l) {
      const ChainKey ck{graph.patches[(*lines)[l].patch].component, (*lines)[l].chain};
      const auto it = std::lower_bound(rank_of.begin(), rank_of.end(), ck,
                                       [](const auto& e, const ChainKey& k) { return e.first < k; });
      if (it == rank_of.end() || it->first != ck) continue;
      // Any member passing at this rank: the sorted range of the key ends with `true` then.
      const auto last = std::upper_bound(rank_pass.begin(), rank_pass.end(),
                                         std::make_pair(it->second, true));
      long_enough[l] = last != rank_pass.begin() && std::prev(last)->first == it->second &&
                       std::prev(last)->second;
    }
  }
  for (size_t l = 0; l < lines->size(); ++l) {
    FeatureLine& line = (*lines)[l];
    line.kept = long_enough[l] && graph.patches[line.patch].max_dt_px > width_px;
  }
}

LayoutImage realiseLayout(const PatchGraph& graph, const Labels& labels,
                          const std::vector<FeatureLine>& lines, double width_px) {
  assert(width_px > 0);
  assert(labels.color.size() == graph.patches.size());
  assert(labels.halo.size() == graph.boundaries.size());
  LayoutImage out;
  out.width = graph.width;
  out.height = graph.height;
  const size_t count = static_cast<size_t>(std::max(0, graph.width)) * std::max(0, graph.height);
  assert(graph.labels.size() == count);
  out.pixels.assign(count, kPixBackground);
  if (count == 0) return out;

  // §6.2 step 1: patch colours. Bounding boxes are measured here rather than trusted.
  std::vector<Box> boxes(graph.patches.size());
  for (int y = 0; y < graph.height; ++y) {  // by runs of one label
    const size_t row = static_cast<size_t>(y) * graph.width;
    const int32_t* lab = graph.labels.data() + row;
    uint8_t* px = out.pixels.data() + row;
    for (int x = 0; x < graph.width;) {
      const int32_t l = lab[x];
      int xe = x + 1;
      while (xe < graph.width && lab[xe] == l) ++xe;
      if (l != kBackground) {
        assert(l >= 0 && static_cast<size_t>(l) < graph.patches.size());
        std::fill(px + x, px + xe, labels.color[l] == kBlack ? kPixBlack : kPixWhite);
        boxes[l].extend(x, y);
        boxes[l].extend(xe - 1, y);
      }
      x = xe;
    }
  }
  auto opposite = [&](uint32_t patch) -> uint8_t {
    return labels.color[patch] == kBlack ? kPixWhite : kPixBlack;
  };

  // §6.2 step 2: halos, disks of radius Width centred on the boundary, cut into the occluded patch.
  // Every edit is restricted to the patch it cuts and coloured by that patch's label, so the
  // result does not depend on the order of halos and lines.
  std::vector<cv::Point> sources;
  for (size_t b = 0; b < graph.boundaries.size(); ++b) {
    if (!labels.halo[b]) continue;
    const Boundary& bd = graph.boundaries[b];
    assert(bd.front < graph.patches.size() && bd.back < graph.patches.size());
    // D-quality-10: halo_side 1 cuts the band into the occluding patch instead.
    const bool into_front = !labels.halo_side.empty() && labels.halo_side[b];
    const uint32_t cut = into_front ? bd.front : bd.back, other = into_front ? bd.back : bd.front;
    Box sources_box;
    haloSources(graph, other, cut, boxes, &sources, &sources_box);
    if (sculpt(graph, static_cast<int32_t>(cut), sources, sources_box, boxes[cut], width_px,
               opposite(cut), &out.pixels) > 0) {
      ++out.halos_drawn;
    }
  }

  // §6.1/§6.2: kept feature lines, disks of radius Width/2 (band width Width) inside their patch.
  // The band is a union of disks restricted to the patch, so all kept lines of one patch are
  // sculpted in one pass (chained lines, D-quality-4, are many short runs). Every kept line paints
  // at least its own pixels, so lines_drawn still counts kept non-empty lines.
  std::vector<uint32_t> order;
  for (uint32_t l = 0; l < lines.size(); ++l)
    if (lines[l].kept && !lines[l].pixels.empty()) order.push_back(l);
  std::stable_sort(order.begin(), order.end(),
                   [&](uint32_t a, uint32_t b) { return lines[a].patch < lines[b].patch; });
  for (size_t k = 0; k < order.size();) {
    const uint32_t patch = lines[order[k]].patch;
    assert(patch < graph.patches.size());
    sources.clear();
    Box sources_box;
    size_t end = k;
    for (; end < order.size() && lines[order[end]].patch == patch; ++end) {
      for (uint32_t i : lines[order[end]].pixels) {
        assert(i < count);
        const int x = static_cast<int>(i % static_cast<uint32_t>(graph.width));
        const int y = static_cast<int>(i / static_cast<uint32_t>(graph.width));
        sources.emplace_back(x, y);
        sources_box.extend(x, y);
      }
    }
    if (sculpt(graph, static_cast<int32_t>(patch), sources, sources_box, boxes[patch], width_px / 2.0,
               opposite(patch), &out.pixels) > 0) {
      out.lines_drawn += static_cast<uint32_t>(end - k);
    }
    k = end;
  }
  return out;
}

LayoutImage realiseLayout(const PatchGraph& graph, const Labels& labels,
                          const std::vector<FeatureLine>& lines, const RealiseOptions& options) {
  LayoutImage out = realiseLayout(graph, labels, lines, options.width_px);
  if (!(options.outline_px > 0) || out.pixels.empty()) return out;
  // D-quality-2: a black rim of outline_px along the silhouette. One exact distance transform of
  // the foreground padded by one background pixel (the image border counts as background); only
  // white pixels can change.
  const int w = graph.width, h = graph.height;
  cv::Mat fg(h + 2, w + 2, CV_8U, cv::Scalar(0));
  bool any_white = false;
  for (int y = 0; y < h; ++y) {
    const size_t row = static_cast<size_t>(y) * w;
    uint8_t* dst = fg.ptr<uint8_t>(y + 1) + 1;
    for (int x = 0; x < w; ++x) {
      dst[x] = out.pixels[row + x] != kPixBackground ? 255 : 0;
      any_white |= out.pixels[row + x] == kPixWhite;
    }
  }
  if (!any_white) return out;
  cv::Mat dist;
  cv::distanceTransform(fg, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  const float limit = static_cast<float>(options.outline_px) + 1e-4f;
  for (int y = 0; y < h; ++y) {
    const size_t row = static_cast<size_t>(y) * w;
    const float* d = dist.ptr<float>(y + 1) + 1;
    for (int x = 0; x < w; ++x) {
      if (out.pixels[row + x] == kPixWhite && d[x] <= limit) out.pixels[row + x] = kPixBlack;
    }
  }
  return out;
}

void sideCongruentHalos(const PatchGraph& graph, const ShapeGraph& shapes, double width_px,
                        double tolerance, Labels* labels) {
  assert(labels->halo.size() == graph.boundaries.size());
  labels->halo_side.assign(graph.boundaries.size(), 0);
  if (graph.patches.empty() || graph.labels.empty()) return;
  // Visible pixels per component; classes by component (a component without a class entry is
  // its own class, like layoutEnergy).
  uint32_t nc = 0;
  for (const Patch& p : graph.patches) nc = std::max(nc, p.component + 1);
  std::vector<uint64_t> px(nc, 0);
  for (const Patch& p : graph.patches) px[p.component] += p.pixels;
  auto classOf = [&](uint32_t c) -> int64_t {
    return c < shapes.component_class.size() ? static_cast<int64_t>(shapes.component_class[c])
                                              : int64_t{-1};
  };
  // Visible members per class (components with pixels).
  std::vector<std::vector<uint32_t>> members(shapes.classes.size());
  for (uint32_t c = 0; c < nc; ++c) {
    const int64_t k = classOf(c);
    if (px[c] > 0 && k >= 0 && static_cast<size_t>(k) < members.size()) members[k].push_back(c);
  }
  auto multi = [&](uint32_t c) {
    const int64_t k = classOf(c);
    return k >= 0 && static_cast<size_t>(k) < members.size() && members[k].size() >= 2;
  };
  // Only halos cut into a member of a class with >= 2 visible members can be moved.
  if (std::none_of(graph.boundaries.begin(), graph.boundaries.end(), [&](const Boundary& bd) {
        return labels->halo[&bd - graph.boundaries.data()] &&
               multi(graph.patches[bd.back].component);
      }))
    return;
  // Patch boxes: the patch graph's own, unless one is missing or outside the image (hand-built
  // graphs); then measured.
  std::vector<Box> boxes(graph.patches.size());
  bool boxes_valid = true;
  for (size_t p = 0; p < graph.patches.size() && boxes_valid; ++p) {
    const auto& b = graph.patches[p].bbox;
    boxes[p] = Box{b[0], b[1], b[2], b[3]};
    boxes_valid = graph.patches[p].pixels == 0 ||
                  (b[0] >= 0 && b[1] >= 0 && b[0] <= b[2] && b[1] <= b[3] && b[2] < graph.width &&
                   b[3] < graph.height);
  }
  if (!boxes_valid) boxes = patchBoxes(graph);
  std::vector<uint8_t> scratch(graph.labels.size(), 0);
  std::vector<cv::Point> sources;
  std::vector<uint64_t> cut_back(graph.boundaries.size(), 0), cut_front(graph.boundaries.size(), 0);
  std::vector<uint64_t> lost(nc, 0);  // pixels of each component inside halo bands (overlaps twice)
  std::vector<std::vector<uint32_t>> into(nc);  // halos cut into each component
  for (uint32_t b = 0; b < graph.boundaries.size(); ++b) {
    if (!labels->halo[b]) continue;
    const Boundary& bd = graph.boundaries[b];
    const uint32_t cb = graph.patches[bd.back].component;
    if (!multi(cb)) continue;
    cut_back[b] = haloBandPixels(graph, bd.front, bd.back, width_px, boxes, &sources, &scratch);
    if (cut_back[b] == 0) continue;
    cut_front[b] = haloBandPixels(graph, bd.back, bd.front, width_px, boxes, &sources, &scratch);
    lost[cb] += cut_back[b];
    into[cb].push_back(b);
  }
  auto share = [&](uint32_t c) {
    return 1.0 - std::min(1.0, static_cast<double>(lost[c]) / static_cast<double>(px[c]));
  };
  auto spread = [&](const std::vector<uint32_t>& m) {
    double lo = 1, hi = 0;
    for (uint32_t c : m) {
      lo = std::min(lo, share(c));
      hi = std::max(hi, share(c));
    }
    return hi - lo;
  };
  for (const std::vector<uint32_t>& m : members) {
    if (m.size() < 2) continue;
    for (uint32_t c : m)  // largest band first
      std::sort(into[c].begin(), into[c].end(), [&](uint32_t a, uint32_t b) {
        return std::tie(cut_back[b], a) < std::tie(cut_back[a], b);
      });
    std::vector<size_t> next(m.size(), 0);
    for (;;) {
      const double before = spread(m);
      if (before <= tolerance) break;
      // The member that lost most, and its next halo not tried yet.
      size_t worst = m.size();
      for (size_t k = 0; k < m.size(); ++k)
        if (next[k] < into[m[k]].size() && (worst == m.size() || share(m[k]) < share(m[worst])))
          worst = k;
      if (worst == m.size()) break;
      double lowest = 1;
      for (uint32_t c : m) lowest = std::min(lowest, share(c));
      if (share(m[worst]) > lowest) break;  // the member that lost most has nothing left to move
      const uint32_t b = into[m[worst]][next[worst]++];
      const Boundary& bd = graph.boundaries[b];
      const uint32_t cf = graph.patches[bd.front].component, cb = m[worst];
      // The occluder must keep most of its own patch and stay consistent with its own class.
      if (cut_front[b] == 0 || 2 * cut_front[b] > graph.patches[bd.front].pixels) continue;
      const int64_t kf = classOf(cf);
      const bool front_multi = multi(cf);
      const double front_before = front_multi ? spread(members[kf]) : 0;
      lost[cb] -= cut_back[b];
      lost[cf] += cut_front[b];
      bool accept = true;
      if (kf == classOf(cb)) {
        accept = spread(m) < before;
      } else if (front_multi) {
        accept = spread(members[kf]) <= std::max(tolerance, front_before);
      }
      if (!accept) {
        lost[cb] += cut_back[b];
        lost[cf] -= cut_front[b];
        continue;
      }
      labels->halo_side[b] = 1;
    }
  }
}

}  // namespace bwthumb::engine
