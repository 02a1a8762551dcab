// SPDX-License-Identifier: GPL-3.0-or-later
// Rendering-based segmentation into 2D patches and the directed patch graph (paper §5.2), with the
// per-patch and per-boundary measures that §6 Eq. 2-7 and 13 consume. Decisions:
// docs/decisions/patches.md D-patch-1..7.
#include "bwthumb/styles/bw/patches.h"
#include "core/bands.h"
#include "core/disjoint_sets.h"
#include "core/flat_index.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <queue>
#include <utility>

namespace bwthumb::engine {

namespace {

constexpr double kReferenceSide = 1600.0;
constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();

Error deadlineError(const char* phase) {
  return makeError(ErrorCode::kDeadlineExceeded, "the job took too long",
                   std::string("deadline expired in buildPatchGraph before ") + phase);
}

Error mismatchError(const std::string& detail) {
  return makeError(ErrorCode::kInvalidParameter, "internal render buffers are inconsistent",
                   "buildPatchGraph: " + detail);
}


bool shareVertex(const std::array<uint32_t, 3>& a, const std::array<uint32_t, 3>& b) {
  for (uint32_t v : a)
    if (v == b[0] || v == b[1] || v == b[2]) return true;
  return false;
}

uint64_t pairKey(uint32_t a, uint32_t b) {
  if (a > b) std::swap(a, b);
  return (static_cast<uint64_t>(a) << 32) | b;
}

using PairIndex = FlatIndex<uint64_t, U64Hash>;

// Measures of one region (raw flood region, later aggregated per patch).
struct RegionStats {
  uint64_t pixels = 0;
  double depth_sum = 0;
  uint32_t background = 0;  // pixel edges to background or the image border
  uint32_t border = 0;      // pixel edges on the image border
  uint32_t interior = 0;    // 1 when some pixel has all four neighbours in the region
  uint32_t component = 0;
  int x0 = std::numeric_limits<int>::max(), y0 = std::numeric_limits<int>::max();
  int x1 = -1, y1 = -1;
};

// Two touching regions and the depth samples of their shared pixel edges (D-patch-4): how often
// each side is the nearer one (the sign of the median signed difference is the majority), and
// sums of the signed raw differences (side a minus side b) and of the jump magnitudes.
struct RegionPair {
  uint32_t a = 0, b = 0;  // a < b
  uint64_t edges = 0;
  uint64_t a_nearer = 0, b_nearer = 0;
  double signed_sum = 0;
  double magnitude_sum = 0;
};

struct RawAnalysis {
  std::vector<int32_t> labels;  // raw region per pixel or kBackground
  std::vector<RegionStats> regions;
  std::vector<RegionPair> pairs;
  double depth_min = std::numeric_limits<double>::infinity();
  double depth_max = -std::numeric_limits<double>::infinity();
  uint64_t foreground = 0;
};

// §5.2 flooding: 4-neighbours join when both hit, lie in one component and their triangles are
// equal or share a welded vertex. Two-pass labelling with union-find over provisional labels, run
// in row bands on `threads` threads: each band labels its rows with its own sets (no joins across
// its first row), then the band sets are folded into one (band-local labels offset by the labels
// of the bands above), the seams between bands are joined, and every pixel gets its raw region
// id: regions are numbered in raster order of their first pixel (roots are the smallest
// provisional label and provisional labels grow in raster order), so the result does not depend
// on the band count. Validates the buffers against the model on the way. Checks the deadline
// every 64 rows. Leaves out->labels resolved and out->regions sized.
Result<Ok> flood(const Model& model, const RenderBuffers& buffers, unsigned threads,
                 const Deadline& deadline, RawAnalysis* out) {
  const int w = buffers.width, h = buffers.height;
  const uint32_t* tri = buffers.triangle.data();
  const uint32_t* comp = buffers.component.data();
  const float* depth = buffers.depth.data();
  const auto& triangles = model.triangles;
  const auto& tri_comp = model.triangle_component;
  const size_t ntri = triangles.size();

  auto joins = [&](uint32_t a, uint32_t b) {
    return a == b || (tri_comp[a] == tri_comp[b] && shareVertex(triangles[a], triangles[b]));
  };

  std::vector<int32_t>& labels = out->labels;
  labels.assign(static_cast<size_t>(w) * h, kBackground);
  int32_t* lab = labels.data();

  struct Band {
    DisjointSets sets;
    std::optional<Error> error;
  };
  const int nbands = bandCount(h, threads, 64);
  std::vector<Band> bands(static_cast<size_t>(nbands));
  forEachBand(h, nbands, [&](int b, int y0, int y1) {
    DisjointSets& sets = bands[b].sets;
    uint32_t checked = kNoHit, checked_comp = kNoHit;  // last validated triangle and its component
    for (int y = y0; y < y1; ++y) {
      if ((y - y0) % 64 == 63 && deadline.expired()) {
        bands[b].error = deadlineError("the end of flooding");
        return;
      }
      const size_t row = static_cast<size_t>(y) * w;
      bool prev_up_joined = false;  // pixel x-1 joined its upper neighbour
      for (int x = 0; x < w; ++x) {
        const size_t i = row + x;
        const uint32_t t = tri[i];
        if (t == kNoHit) {
          prev_up_joined = false;
          continue;
        }
        if (t != checked) {
          if (t >= ntri) {
            bands[b].error = mismatchError("triangle id out of range");
            return;
          }
          checked = t;
          checked_comp = tri_comp[t];
        }
        if (comp[i] != checked_comp) {
          bands[b].error = mismatchError("component id does not match the model");
          return;
        }
        if (!std::isfinite(depth[i])) {
          bands[b].error = mismatchError("non-finite depth on a hit pixel");
          return;
        }
        const bool same_left = x > 0 && tri[i - 1] == t;
        int32_t l = kBackground;
        if (same_left || (x > 0 && lab[i - 1] >= 0 && joins(t, tri[i - 1]))) l = lab[i - 1];
        bool up_joined = false;
        if (y > y0 && tri[i - w] != kNoHit) {
          if (same_left && prev_up_joined && tri[i - w] == tri[i - w - 1]) {
            up_joined = true;  // the same pair as at x-1: already united
          } else if (joins(t, tri[i - w])) {
            up_joined = true;
            const int32_t u = lab[i - w];
            if (l < 0)
              l = u;
            else if (l != u)
              sets.unite(static_cast<uint32_t>(l), static_cast<uint32_t>(u));
          }
        }
        prev_up_joined = up_joined;
        if (l < 0) l = static_cast<int32_t>(sets.add());
        lab[i] = l;
      }
    }
  });
  for (auto& band : bands)
    if (band.error) return std::move(*band.error);

  // One label space: band b's labels follow those of the bands above.
  std::vector<uint32_t> offset(static_cast<size_t>(nbands) + 1, 0);
  for (int b = 0; b < nbands; ++b) offset[b + 1] = offset[b] + static_cast<uint32_t>(bands[b].sets.size());
  DisjointSets sets(offset[nbands]);
  for (int b = 0; b < nbands; ++b) {
    DisjointSets& local = bands[b].sets;
    for (uint32_t l = 0; l < local.size(); ++l) {
      const uint32_t r = local.find(l);
      if (r != l) sets.unite(offset[b] + l, offset[b] + r);
    }
  }
  for (int b = 1; b < nbands; ++b) {  // seams: the first row of band b against the row above
    const size_t row = static_cast<size_t>(bandStart(h, nbands, b)) * w;
    for (int x = 0; x < w; ++x) {
      const size_t i = row + x;
      if (tri[i] == kNoHit || tri[i - w] == kNoHit || !joins(tri[i], tri[i - w])) continue;
      sets.unite(offset[b] + static_cast<uint32_t>(lab[i]), offset[b - 1] + static_cast<uint32_t>(lab[i - w]));
    }
  }
  bands.clear();

  // Raw ids in raster order of first pixel (roots are the smallest provisional label).
  std::vector<int32_t> compact(sets.size());
  int32_t count = 0;
  for (uint32_t l = 0; l < sets.size(); ++l) {
    const uint32_t r = sets.find(l);
    compact[l] = r == l ? count++ : compact[r];
  }
  forEachBand(h, nbands, [&](int b, int y0, int y1) {
    const int32_t* c = compact.data() + offset[b];
    for (size_t i = static_cast<size_t>(y0) * w, e = static_cast<size_t>(y1) * w; i < e; ++i)
      if (lab[i] >= 0) lab[i] = c[lab[i]];
  });
  out->regions.assign(static_cast<size_t>(count), RegionStats{});
  return Ok{};
}

// Per-region measures, region pairs with their shared pixel edges, and a depth-jump sample per
// shared edge, over resolved labels, in row bands on `threads` threads (each band owns its
// measures; they are summed in band order). Rows are walked as runs of one label, so per-pixel
// work is a few comparisons. Returns false when the deadline expired (checked every 64 rows).
bool measureRaw(const RenderBuffers& buffers, unsigned threads, const Deadline& deadline,
                RawAnalysis* raw) {
  const int w = buffers.width, h = buffers.height;
  const float* depth = buffers.depth.data();
  const int32_t* lab = raw->labels.data();
  const size_t nregions = raw->regions.size();

  struct Band {
    std::vector<RegionStats> regions;
    std::vector<RegionPair> pairs;
    PairIndex pair_index{16};
    double depth_min = std::numeric_limits<double>::infinity();
    double depth_max = -std::numeric_limits<double>::infinity();
    bool expired = false;
  };
  const int nbands = bandCount(h, threads, 64);
  std::vector<Band> bands(static_cast<size_t>(nbands));

  forEachBand(h, nbands, [&](int b, int y0, int y1) {
    Band& band = bands[b];
    auto& regions = band.regions;
    auto& pairs = band.pairs;
    regions.assign(nregions, RegionStats{});
    for (auto& r : regions) r.component = kNone;
    band.pair_index = PairIndex(nregions / static_cast<size_t>(nbands) + 16);
    pairs.reserve(nregions / static_cast<size_t>(nbands) + 16);

    uint64_t cache_key[2] = {~0ull, ~0ull};
    uint32_t cache_val[2] = {0, 0};
    // p, q: neighbouring pixels with different labels; pp / qq: the next pixels beyond p and q on
    // the same line, or kNoPixel when off-image.
    constexpr size_t kNoPixel = std::numeric_limits<size_t>::max();
    auto edge = [&](int dir, size_t p, size_t q, size_t pp, size_t qq) {
      const int32_t lp = lab[p], lq = lab[q];
      if (lp < 0) {
        ++regions[lq].background;
        return;
      }
      if (lq < 0) {
        ++regions[lp].background;
        return;
      }
      const uint64_t key = pairKey(static_cast<uint32_t>(lp), static_cast<uint32_t>(lq));
      uint32_t k;
      if (cache_key[dir] == key) {
        k = cache_val[dir];
      } else {
        bool inserted;
        k = band.pair_index.findOrInsert(key, static_cast<uint32_t>(pairs.size()), &inserted);
        if (inserted) {
          pairs.emplace_back();
          pairs.back().a = static_cast<uint32_t>(key >> 32);
          pairs.back().b = static_cast<uint32_t>(key);
        }
        cache_key[dir] = key;
        cache_val[dir] = k;
      }
      RegionPair& pair = pairs[k];
      ++pair.edges;
      const double dp = depth[p], dq = depth[q];
      const double jump = dp - dq;
      // Extrapolate each side's surface half a pixel to the shared edge (D-patch-4).
      const double ep = pp != kNoPixel && lab[pp] == lp ? dp + 0.5 * (dp - depth[pp]) : dp;
      const double eq = qq != kNoPixel && lab[qq] == lq ? dq + 0.5 * (dq - depth[qq]) : dq;
      const double signed_ab = lp < lq ? jump : -jump;
      pair.a_nearer += signed_ab < 0;
      pair.b_nearer += signed_ab > 0;
      pair.signed_sum += signed_ab;
      pair.magnitude_sum += std::min(std::abs(jump), std::abs(ep - eq));
    };

    for (int y = y0; y < y1; ++y) {
      if ((y - y0) % 64 == 63 && deadline.expired()) {
        band.expired = true;
        return;
      }
      const size_t row = static_cast<size_t>(y) * w;
      const int32_t* l = lab + row;
      for (int x = 0; x < w;) {
        const int32_t a = l[x];
        int xe = x + 1;
        while (xe < w && l[xe] == a) ++xe;
        if (a >= 0) {
          RegionStats& r = regions[a];
          if (r.component == kNone) r.component = buffers.component[row + x];
          const int len = xe - x;
          r.pixels += len;
          const float* d = depth + row;
          double sum = 0;
          float lo = d[x], hi = d[x];
          for (int k = x; k < xe; ++k) {
            sum += d[k];
            lo = std::min(lo, d[k]);
            hi = std::max(hi, d[k]);
          }
          r.depth_sum += sum;
          band.depth_min = std::min(band.depth_min, static_cast<double>(lo));
          band.depth_max = std::max(band.depth_max, static_cast<double>(hi));
          r.x0 = std::min(r.x0, x);
          r.x1 = std::max(r.x1, xe - 1);
          r.y0 = std::min(r.y0, y);
          r.y1 = std::max(r.y1, y);
          const uint32_t border = (x == 0) + (xe == w) + (y == 0 ? len : 0) + (y == h - 1 ? len : 0);
          r.border += border;
          r.background += border;
          if (r.interior == 0 && y > 0 && y + 1 < h)
            for (int k = x + 1; k + 1 < xe; ++k)
              if (l[k - w] == a && l[k + w] == a) {
                r.interior = 1;
                break;
              }
        }
        if (xe < w) {
          const size_t p = row + xe - 1;
          edge(0, p, p + 1, xe >= 2 ? p - 1 : kNoPixel, xe + 1 < w ? p + 2 : kNoPixel);
        }
        x = xe;
      }
      if (y + 1 < h) {
        const int32_t* below = l + w;
        for (int x = 0; x < w; ++x)
          if (l[x] != below[x]) {
            const size_t p = row + x;
            edge(1, p, p + w, y > 0 ? p - w : kNoPixel, y + 2 < h ? p + 2 * w : kNoPixel);
          }
      }
    }
  });
  for (const Band& band : bands)
    if (band.expired) return false;

  // Sum the bands into band 0, in band order.
  Band& sum = bands[0];
  for (int b = 1; b < nbands; ++b) {
    Band& band = bands[b];
    for (size_t i = 0; i < nregions; ++i) {
      RegionStats& r = sum.regions[i];
      const RegionStats& o = band.regions[i];
      if (o.pixels == 0 && o.background == 0) continue;
      if (r.component == kNone) r.component = o.component;
      r.pixels += o.pixels;
      r.depth_sum += o.depth_sum;
      r.background += o.background;
      r.border += o.border;
      r.interior |= o.interior;
      r.x0 = std::min(r.x0, o.x0);
      r.y0 = std::min(r.y0, o.y0);
      r.x1 = std::max(r.x1, o.x1);
      r.y1 = std::max(r.y1, o.y1);
    }
    for (const RegionPair& o : band.pairs) {
      bool inserted;
      const uint32_t k = sum.pair_index.findOrInsert((uint64_t{o.a} << 32) | o.b,
                                                     static_cast<uint32_t>(sum.pairs.size()), &inserted);
      if (inserted) {
        sum.pairs.push_back(o);
        continue;
      }
      RegionPair& pair = sum.pairs[k];
      pair.edges += o.edges;
      pair.a_nearer += o.a_nearer;
      pair.b_nearer += o.b_nearer;
      pair.signed_sum += o.signed_sum;
      pair.magnitude_sum += o.magnitude_sum;
    }
    sum.depth_min = std::min(sum.depth_min, band.depth_min);
    sum.depth_max = std::max(sum.depth_max, band.depth_max);
    band = Band{};
  }
  raw->regions = std::move(sum.regions);
  raw->pairs = std::move(sum.pairs);
  raw->depth_min = sum.depth_min;
  raw->depth_max = sum.depth_max;
  raw->foreground = 0;
  for (const auto& r : raw->regions) raw->foreground += r.pixels;
  return true;
}

// Merges tiny fragments and slivers into the neighbour sharing the longest boundary, preferring
// the same component (D-patch-2). Sets, per raw region, the root region it now belongs to.
// Returns false when the deadline expired (checked every 16384 steps).
bool mergeFragments(const RawAnalysis& raw, double min_px, double max_sliver_px,
                    const std::vector<uint8_t>* mergeable, const Deadline& deadline,
                    std::vector<uint32_t>* root, uint64_t* merged) {
  const size_t n = raw.regions.size();
  // CSR adjacency between raw regions.
  std::vector<uint32_t> offset(n + 1, 0);
  for (const auto& p : raw.pairs) {
    ++offset[p.a + 1];
    ++offset[p.b + 1];
  }
  std::partial_sum(offset.begin(), offset.end(), offset.begin());
  std::vector<std::pair<uint32_t, uint32_t>> adj(offset[n]);  // (neighbour, shared edges)
  {
    std::vector<uint32_t> fill(offset.begin(), offset.end() - 1);
    for (const auto& p : raw.pairs) {
      adj[fill[p.a]++] = {p.b, static_cast<uint32_t>(p.edges)};
      adj[fill[p.b]++] = {p.a, static_cast<uint32_t>(p.edges)};
    }
  }

  std::vector<uint32_t> parent(n), next(n, kNone), tail(n);
  std::vector<uint64_t> size(n);
  std::vector<uint8_t> sliver(n);
  for (uint32_t r = 0; r < n; ++r) {
    parent[r] = r;
    tail[r] = r;
    size[r] = raw.regions[r].pixels;
    sliver[r] = raw.regions[r].interior == 0;
  }
  auto find = [&](uint32_t a) {
    while (parent[a] != a) {
      parent[a] = parent[parent[a]];
      a = parent[a];
    }
    return a;
  };
  auto toMerge = [&](uint32_t r) {
    if (mergeable && !(*mergeable)[r]) return false;
    const double s = static_cast<double>(size[r]);
    return s < min_px || (sliver[r] && s < max_sliver_px);
  };

  using Entry = std::pair<uint64_t, uint32_t>;  // (size, region): smallest first, then raster order
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> queue;
  for (uint32_t r = 0; r < n; ++r)
    if (toMerge(r)) queue.push({size[r], r});

  std::vector<uint64_t> shared(n, 0);
  std::vector<uint32_t> touched;
  for (uint64_t step = 1; !queue.empty(); ++step) {
    if (step % 16384 == 0 && deadline.expired()) return false;
    const auto [s, f] = queue.top();
    queue.pop();
    if (parent[f] != f || s != size[f] || !toMerge(f)) continue;
    touched.clear();
    for (uint32_t m = f; m != kNone; m = next[m])
      for (uint32_t e = offset[m]; e < offset[m + 1]; ++e) {
        const uint32_t nb = find(adj[e].first);
        if (nb == f) continue;
        if (shared[nb] == 0) touched.push_back(nb);
        shared[nb] += adj[e].second;
      }
    if (touched.empty()) continue;  // isolated: stays a patch, never dropped
    const uint32_t comp = raw.regions[f].component;
    auto better = [&](uint32_t a, uint32_t b) {  // is a a better target than b?
      if (b == kNone) return true;
      const bool sa = raw.regions[a].component == comp, sb = raw.regions[b].component == comp;
      if (sa != sb) return sa;
      if (shared[a] != shared[b]) return shared[a] > shared[b];
      if (size[a] != size[b]) return size[a] > size[b];
      return a < b;
    };
    uint32_t target = kNone;
    for (uint32_t t : touched)
      if (better(t, target)) target = t;
    for (uint32_t t : touched) shared[t] = 0;

    parent[f] = target;
    size[target] += size[f];
    next[tail[target]] = f;
    tail[target] = tail[f];
    ++*merged;
    if (toMerge(target)) queue.push({size[target], target});
  }
  for (uint32_t r = 0; r < n; ++r) parent[r] = find(r);
  *root = std::move(parent);
  return true;
}

// D(P) per patch: maximum of the exact Euclidean distance transform (OpenCV, DIST_MASK_PRECISE) of
// the patch mask, where everything outside the patch, the image border included, is zero. The
// nearest outside pixel always lies in the patch's bounding box grown by one pixel, so each patch
// only needs that window. The windows are packed side by side into one atlas (their zero rims keep
// them independent) and transformed in a single call. If the windows add up to much more than the
// image, patches are instead coloured so that touching patches differ and one transform runs per
// colour class over the image (exact too: a pixel next to a patch never shares its colour).
void distanceMaxima(const std::vector<int32_t>& labels, int w, int h,
                    const std::vector<std::vector<uint32_t>>& neighbours,
                    std::vector<Patch>* patches) {
  const size_t np = patches->size();
  auto& ps = *patches;
  auto windowW = [&](uint32_t p) { return ps[p].bbox[2] - ps[p].bbox[0] + 3; };
  auto windowH = [&](uint32_t p) { return ps[p].bbox[3] - ps[p].bbox[1] + 3; };
  double window_area = 0;
  int widest = 0;
  for (uint32_t p = 0; p < np; ++p) {
    window_area += double(windowW(p)) * double(windowH(p));
    widest = std::max(widest, windowW(p));
  }
  const double image_area = double(w + 2) * double(h + 2);

  if (window_area <= 4 * image_area) {
    // Shelf packing, tallest windows first.
    std::vector<uint32_t> order(np);
    std::iota(order.begin(), order.end(), 0u);
    std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
      return windowH(a) != windowH(b) ? windowH(a) > windowH(b) : a < b;
    });
    const int atlas_w = std::max(widest, w + 2);
    std::vector<std::array<int, 2>> origin(np);
    int x = 0, y = 0, shelf = 0;
    for (uint32_t p : order) {
      if (x + windowW(p) > atlas_w) {
        y += shelf;
        x = 0;
        shelf = 0;
      }
      origin[p] = {x, y};
      x += windowW(p);
      shelf = std::max(shelf, windowH(p));
    }
    const int atlas_h = y + shelf;
    // Not cv::Mat::zeros: its MatExpr reads a singleton that libopencv_core creates on first use
    // without synchronisation ThreadSanitizer can see (docs/reliability.md, section 2).
    cv::Mat mask(atlas_h, atlas_w, CV_8U, cv::Scalar(0));
    for (uint32_t p = 0; p < np; ++p) {
      const auto& b = ps[p].bbox;
      for (int yy = b[1]; yy <= b[3]; ++yy) {
        const int32_t* row = labels.data() + static_cast<size_t>(yy) * w;
        uint8_t* m = mask.ptr<uint8_t>(origin[p][1] + 1 + yy - b[1]) + origin[p][0] + 1 - b[0];
        for (int xx = b[0]; xx <= b[2]; ++xx) m[xx] = row[xx] == static_cast<int32_t>(p) ? 1 : 0;
      }
    }
    cv::Mat dist;
    cv::distanceTransform(mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    for (uint32_t p = 0; p < np; ++p) {
      float best = 0;
      for (int yy = 0; yy < windowH(p); ++yy) {
        const float* d = dist.ptr<float>(origin[p][1] + yy) + origin[p][0];
        for (int xx = 0; xx < windowW(p); ++xx) best = std::max(best, d[xx]);
      }
      ps[p].max_dt_px = best;
    }
    return;
  }

  // Runs the transform over columns [x0, x1], rows [y0, y1] (inclusive) for pixels accepted by
  // `inside`, and feeds the result back per pixel.
  std::vector<uint8_t> mask_store;
  std::vector<float> dist_store;
  auto run = [&](int x0, int y0, int x1, int y1, auto inside, auto take) {
    const int bw = x1 - x0 + 3, bh = y1 - y0 + 3;
    mask_store.assign(static_cast<size_t>(bw) * bh, 0);
    dist_store.resize(mask_store.size());
    for (int yy = y0; yy <= y1; ++yy) {
      const int32_t* row = labels.data() + static_cast<size_t>(yy) * w;
      uint8_t* m = mask_store.data() + static_cast<size_t>(yy - y0 + 1) * bw + 1;
      for (int xx = x0; xx <= x1; ++xx) m[xx - x0] = inside(row[xx]) ? 1 : 0;
    }
    cv::Mat mask(bh, bw, CV_8U, mask_store.data());
    cv::Mat dist(bh, bw, CV_32F, dist_store.data());
    cv::distanceTransform(mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    for (int yy = y0; yy <= y1; ++yy) {
      const int32_t* row = labels.data() + static_cast<size_t>(yy) * w;
      const float* d = dist_store.data() + static_cast<size_t>(yy - y0 + 1) * bw + 1;
      for (int xx = x0; xx <= x1; ++xx)
        if (d[xx - x0] > 0) take(row[xx], d[xx - x0]);
    }
  };

  // Greedy colouring in patch order.
  std::vector<uint32_t> colour(np, kNone);
  uint32_t colours = 0;
  std::vector<uint8_t> used;
  for (uint32_t p = 0; p < np; ++p) {
    used.assign(colours + 1, 0);
    for (uint32_t q : neighbours[p])
      if (colour[q] != kNone) used[colour[q]] = 1;
    uint32_t c = 0;
    while (used[c]) ++c;
    colour[p] = c;
    colours = std::max(colours, c + 1);
  }
  for (uint32_t c = 0; c < colours; ++c) {
    int x0 = w, y0 = h, x1 = -1, y1 = -1;
    for (uint32_t p = 0; p < np; ++p)
      if (colour[p] == c) {
        const auto& b = (*patches)[p].bbox;
        x0 = std::min(x0, b[0]);
        y0 = std::min(y0, b[1]);
        x1 = std::max(x1, b[2]);
        y1 = std::max(y1, b[3]);
      }
    run(
        x0, y0, x1, y1, [&](int32_t l) { return l >= 0 && colour[l] == c; },
        [&](int32_t l, float d) {
          double& m = (*patches)[l].max_dt_px;
          m = std::max(m, static_cast<double>(d));
        });
  }
}

// Inclusion edges (D-patch-5): `enclosed` is adjacent to `encloser` and removing `encloser` cuts
// it off from the background. Articulation structure of the patch contact graph plus a background
// node, by one iterative depth-first search from the background (Hopcroft-Tarjan low points).
std::vector<std::array<uint32_t, 2>> findInclusions(
    const std::vector<std::vector<uint32_t>>& neighbours, const std::vector<Patch>& patches,
    const std::vector<Boundary>& boundaries) {
  const uint32_t np = static_cast<uint32_t>(patches.size());
  const uint32_t root = np;
  std::vector<std::vector<uint32_t>> graph(np + 1);
  for (uint32_t p = 0; p < np; ++p) {
    graph[p] = neighbours[p];
    if (patches[p].background_px > 0) {
      graph[p].push_back(root);
      graph[root].push_back(p);
    }
  }
  std::vector<int64_t> disc(np + 1, -1), low(np + 1, 0), last(np + 1, 0);
  std::vector<uint32_t> tree_parent(np + 1, kNone);
  std::vector<std::vector<uint32_t>> children(np + 1);
  int64_t time = 0;
  std::vector<std::pair<uint32_t, size_t>> stack;  // (vertex, next neighbour position)
  disc[root] = low[root] = time++;
  stack.push_back({root, 0});
  while (!stack.empty()) {
    auto& [v, pos] = stack.back();
    if (pos < graph[v].size()) {
      const uint32_t u = graph[v][pos++];
      if (disc[u] < 0) {
        disc[u] = low[u] = time++;
        tree_parent[u] = v;
        children[v].push_back(u);
        stack.push_back({u, 0});
      } else if (u != tree_parent[v]) {
        low[v] = std::min(low[v], disc[u]);
      }
    } else {
      const uint32_t done = v;
      last[done] = time - 1;  // largest discovery time in the subtree
      stack.pop_back();
      if (!stack.empty()) {
        const uint32_t up = stack.back().first;
        low[up] = std::min(low[up], low[done]);
      }
    }
  }
  // Is j cut off from the background by removing i?
  auto separated = [&](uint32_t i, uint32_t j) {
    if (disc[i] < 0 || disc[j] < 0 || !(disc[i] < disc[j] && disc[j] <= last[i])) return false;
    const auto& ch = children[i];  // in increasing discovery order
    auto it = std::upper_bound(ch.begin(), ch.end(), disc[j],
                               [&](int64_t t, uint32_t c) { return t < disc[c]; });
    const uint32_t c = *(it - 1);
    return low[c] >= disc[i];
  };
  std::vector<std::array<uint32_t, 2>> inclusions;
  for (const auto& b : boundaries) {
    if (separated(b.front, b.back)) inclusions.push_back({b.front, b.back});
    if (separated(b.back, b.front)) inclusions.push_back({b.back, b.front});
  }
  std::sort(inclusions.begin(), inclusions.end());
  return inclusions;
}

// Measures, fragment merging and the graph of resolved raw regions (buildPatchGraph after the
// flooding; regroupPatchGraph). `component`: per raw region, replaces the component read from the
// buffers; `mergeable`: per raw region, whether it may be merged as a tiny fragment or sliver
// (nullptr: all). `merged_before` is added to PatchGraph::fragments_merged.
Result<PatchGraph> finishGraph(RawAnalysis raw, const RenderBuffers& buffers,
                               const PatchOptions& options, const std::vector<uint32_t>* component,
                               const std::vector<uint8_t>* mergeable, uint64_t merged_before,
                               const Deadline& deadline) {
  const int w = buffers.width, h = buffers.height;
  const size_t npx = static_cast<size_t>(w) * static_cast<size_t>(h);
  if (deadline.expired()) return deadlineError("measuring");
  if (!measureRaw(buffers, options.threads, deadline, &raw) || deadline.expired())
    return deadlineError("fragment merging");
  if (component)
    for (size_t r = 0; r < raw.regions.size(); ++r) raw.regions[r].component = (*component)[r];

  PatchGraph graph;
  graph.width = w;
  graph.height = h;
  graph.foreground_px = raw.foreground;
  graph.depth_min = raw.depth_min;
  graph.depth_max = raw.depth_max;
  graph.depth_scale = std::max(raw.depth_max - raw.depth_min, options.min_depth_range);

  // Fragment thresholds scale with the analysis resolution (D-patch-2).
  const double area_scale = static_cast<double>(npx) / (kReferenceSide * kReferenceSide);
  // Single pixels are raster speckle at any resolution.
  const double min_px = std::max(options.min_fragment_px_at_1600 * area_scale, 1.5);
  const double max_sliver_px = options.max_sliver_px_at_1600 * std::sqrt(area_scale);
  std::vector<uint32_t> root;
  graph.fragments_merged = merged_before;
  if (!mergeFragments(raw, min_px, max_sliver_px, mergeable, deadline, &root,
                      &graph.fragments_merged) ||
      deadline.expired())
    return deadlineError("patch measures");

  // Final patch ids in raster order of first pixel (raw ids already are).
  const size_t nraw = raw.regions.size();
  std::vector<uint32_t> final_id(nraw, kNone);
  uint32_t np = 0;
  for (uint32_t r = 0; r < nraw; ++r)
    if (final_id[root[r]] == kNone) final_id[root[r]] = np++;
  std::vector<int32_t> raw_to_patch(nraw);
  for (uint32_t r = 0; r < nraw; ++r) raw_to_patch[r] = static_cast<int32_t>(final_id[root[r]]);

  graph.labels = std::move(raw.labels);
  forEachBand(h, bandCount(h, options.threads, 64), [&](int, int y0, int y1) {
    int32_t* l = graph.labels.data();
    for (size_t i = static_cast<size_t>(y0) * w, e = static_cast<size_t>(y1) * w; i < e; ++i)
      if (l[i] >= 0) l[i] = raw_to_patch[l[i]];
  });

  auto& patches = graph.patches;
  patches.resize(np);
  std::vector<std::array<int, 4>> bbox(
      np, {std::numeric_limits<int>::max(), std::numeric_limits<int>::max(), -1, -1});
  std::vector<double> depth_sum(np, 0);
  for (uint32_t r = 0; r < nraw; ++r) {
    const RegionStats& s = raw.regions[r];
    const uint32_t p = static_cast<uint32_t>(raw_to_patch[r]);
    Patch& patch = patches[p];
    if (root[r] == r) patch.component = s.component;
    patch.pixels += s.pixels;
    depth_sum[p] += s.depth_sum;
    patch.background_px += s.background;
    patch.border_px += s.border;
    patch.perimeter_px += s.background;
    bbox[p] = {std::min(bbox[p][0], s.x0), std::min(bbox[p][1], s.y0), std::max(bbox[p][2], s.x1),
               std::max(bbox[p][3], s.y1)};
  }

  // Patch pairs: raw pairs between different patches, summed (oriented to a < b).
  PairIndex boundary_index(np + 16);
  std::vector<RegionPair> patch_pairs;
  for (const RegionPair& rp : raw.pairs) {
    const uint32_t a = static_cast<uint32_t>(raw_to_patch[rp.a]);
    const uint32_t b = static_cast<uint32_t>(raw_to_patch[rp.b]);
    if (a == b) continue;
    bool inserted;
    const uint32_t k = boundary_index.findOrInsert(
        pairKey(a, b), static_cast<uint32_t>(patch_pairs.size()), &inserted);
    if (inserted) {
      patch_pairs.emplace_back();
      patch_pairs.back().a = std::min(a, b);
      patch_pairs.back().b = std::max(a, b);
    }
    RegionPair& pp = patch_pairs[k];
    const bool flip = a > b;
    pp.edges += rp.edges;
    pp.a_nearer += flip ? rp.b_nearer : rp.a_nearer;
    pp.b_nearer += flip ? rp.a_nearer : rp.b_nearer;
    pp.signed_sum += flip ? -rp.signed_sum : rp.signed_sum;
    pp.magnitude_sum += rp.magnitude_sum;
    patches[a].perimeter_px += static_cast<double>(rp.edges);
    patches[b].perimeter_px += static_cast<double>(rp.edges);
  }
  raw.pairs = {};
  std::sort(patch_pairs.begin(), patch_pairs.end(), [](const RegionPair& x, const RegionPair& y) {
    return std::pair(x.a, x.b) < std::pair(y.a, y.b);
  });

  std::vector<std::vector<uint32_t>> neighbours(np);
  for (const auto& pp : patch_pairs) {
    neighbours[pp.a].push_back(pp.b);
    neighbours[pp.b].push_back(pp.a);
  }

  for (uint32_t p = 0; p < np; ++p) {
    Patch& patch = patches[p];
    patch.area = static_cast<double>(patch.pixels) / static_cast<double>(graph.foreground_px);
    patch.mean_depth = depth_sum[p] / static_cast<double>(patch.pixels);
    patch.bbox = bbox[p];
  }

  // Boundaries (§5.2 boundary nodes): front/back by the sign of the median signed depth
  // difference (the side nearer on most shared edges), d(B) by the mean jump magnitude
  // (D-patch-3, D-patch-4).
  for (const RegionPair& pp : patch_pairs) {
    if (pp.edges < options.min_boundary_px) continue;
    Boundary b;
    bool a_front = pp.a_nearer > pp.b_nearer;
    if (pp.a_nearer == pp.b_nearer)
      a_front = pp.signed_sum != 0 ? pp.signed_sum < 0
                                   : patches[pp.a].mean_depth <= patches[pp.b].mean_depth;
    b.front = a_front ? pp.a : pp.b;
    b.back = a_front ? pp.b : pp.a;
    b.length_px = static_cast<double>(pp.edges);
    b.length = b.length_px / std::min(patches[pp.a].perimeter_px, patches[pp.b].perimeter_px);
    const double mean_jump = pp.magnitude_sum / static_cast<double>(pp.edges);
    b.depth_diff = std::clamp(mean_jump / graph.depth_scale, 0.0, 1.0);
    graph.boundaries.push_back(b);
  }
  if (deadline.expired()) return deadlineError("distance transforms");

  distanceMaxima(graph.labels, w, h, neighbours, &patches);
  if (deadline.expired()) return deadlineError("inclusion edges");

  graph.inclusions = findInclusions(neighbours, patches, graph.boundaries);
  return graph;
}

}  // namespace

Result<PatchGraph> buildPatchGraph(const Model& model, const RenderBuffers& buffers,
                                   const PatchOptions& options, const Deadline& deadline) {
  const int w = buffers.width, h = buffers.height;
  if (w <= 0 || h <= 0) return mismatchError("non-positive buffer size");
  const size_t npx = static_cast<size_t>(w) * static_cast<size_t>(h);
  if (buffers.triangle.size() != npx || buffers.component.size() != npx ||
      buffers.depth.size() != npx)
    return mismatchError("buffer sizes differ from width * height");
  if (model.triangle_component.size() != model.triangles.size())
    return mismatchError("model without per-triangle components");
  if (deadline.expired()) return deadlineError("flooding");

  RawAnalysis raw;
  if (auto flooded = flood(model, buffers, options.threads, deadline, &raw); !flooded)
    return std::move(flooded).error();
  if (raw.regions.empty())
    return makeError(ErrorCode::kEmptyScene, "the model is not visible from this view",
                     "buildPatchGraph: no pixel hit the model");
  return finishGraph(std::move(raw), buffers, options, nullptr, nullptr, 0, deadline);
}

Result<PatchGraph> regroupPatchGraph(const PatchGraph& graph, const RenderBuffers& buffers,
                                     const std::vector<int32_t>& labels,
                                     const std::vector<uint32_t>& region_component,
                                     const std::vector<uint8_t>& region_mergeable,
                                     const PatchOptions& options, const Deadline& deadline) {
  const size_t npx = static_cast<size_t>(graph.width) * static_cast<size_t>(graph.height);
  if (buffers.width != graph.width || buffers.height != graph.height || labels.size() != npx ||
      buffers.depth.size() != npx || region_mergeable.size() != region_component.size())
    return mismatchError("regroupPatchGraph: sizes differ");
  // Regions renumbered in raster order of their first pixel (the order buildPatchGraph gives).
  RawAnalysis raw;
  raw.labels.resize(npx);
  std::vector<int32_t> renumber(region_component.size(), -1);
  std::vector<uint32_t> component;
  std::vector<uint8_t> mergeable;
  for (size_t i = 0; i < npx; ++i) {
    const int32_t l = labels[i];
    if (l < 0) {
      raw.labels[i] = kBackground;
      continue;
    }
    if (static_cast<size_t>(l) >= region_component.size())
      return mismatchError("regroupPatchGraph: region id out of range");
    if (renumber[l] < 0) {
      renumber[l] = static_cast<int32_t>(component.size());
      component.push_back(region_component[l]);
      mergeable.push_back(region_mergeable[l]);
    }
    raw.labels[i] = renumber[l];
  }
  if (component.empty())
    return makeError(ErrorCode::kEmptyScene, "the model is not visible from this view",
                     "regroupPatchGraph: no foreground pixel");
  raw.regions.assign(component.size(), RegionStats{});
  return finishGraph(std::move(raw), buffers, options, &component, &mergeable,
                     graph.fragments_merged, deadline);
}


}  // namespace bwthumb::engine
