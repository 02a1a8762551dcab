// SPDX-License-Identifier: GPL-3.0-or-later Stage `encode`: PNG (bilevel, grey) and SVG (Potrace,
// §8.1) encoders of a realised layout (§6.3, §8.2).
#include "bwthumb/styles/bw/encode.h"

#include <potracelib.h>

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <opencv2/imgproc.hpp>

#include "core/png_io.h"

namespace bwthumb::engine {
namespace {

bool validSide(int v) {
  return v >= kMinOutputSide && v <= kMaxOutputSide;
}

Status validate(const LayoutImage& layout, const EncodeOptions& options) {
  if (!validSide(options.width) || !validSide(options.height)) {
    return makeError(
        ErrorCode::kInvalidParameter, "output width and height must be 1..16384",
        "output " + std::to_string(options.width) + "x" + std::to_string(options.height));
  }
  if (layout.width <= 0 || layout.height <= 0 ||
      layout.pixels.size() != static_cast<size_t>(layout.width) * layout.height) {
    return makeError(ErrorCode::kInvalidParameter, "nothing to encode",
                     "empty or inconsistent layout");
  }
  return Ok{};
}

// Black share of each output pixel after `invert`: the ink itself, or (inverted) the white part of
// the foreground, cover - ink. Background never becomes ink.
uint8_t blackShare(const Downsampled& d, size_t i, bool invert) {
  return invert ? static_cast<uint8_t>(std::max(0, d.cover[i] - d.ink[i])) : d.ink[i];
}

// True when a one-channel 8-bit image changes value fewer than 6 times per row on average.
bool plainPicture(const cv::Mat& image) {
  size_t changes = 0;
  for (int y = 0; y < image.rows; ++y) {
    const uint8_t* row = image.ptr<uint8_t>(y);
    for (int x = 1; x < image.cols; ++x) changes += row[x] != row[x - 1];
  }
  return changes < 6 * static_cast<size_t>(image.rows);
}

// The smallest of a few zlib settings (D-encode-2, measured on the corpus thumbnails at 64-1024
// px). zlib's levels 8 and 9 search hash chains 4-16x longer than level 7, which on the long runs
// of equal bytes in these images costs milliseconds and often yields more bytes, not fewer.
//   bilevel: up to 64x64 every strategy at level 9 (tens of microseconds); up to 256x256 level 7
//            FILTERED and DEFAULT (0.5% fewer bytes than level 9, 8x faster); up to 512x512
//            level 7 FILTERED (2.3% more bytes than level 8, a third of the time); above, level 8
//            FILTERED for plain pictures (under 6 colour changes per row on average: level 8
//            saves 5-19% there) and level 7 FILTERED for busy ones (level 8 would save 2-6% for
//            2-3x the time).
//   8-bit grey: up to 256x256 level 9 DEFAULT, FILTERED and RLE (no level-9 strategy does better;
//            grey is the format asked for when bytes matter most); above, level 8 FILTERED and RLE.
//   RGBA: up to 256x256 level 9 RLE and DEFAULT; above, level 8 DEFAULT.
Result<std::vector<uint8_t>> smallestPng(const cv::Mat& image, bool bilevel) {
  struct Trial {
    int level, strategy;
  };
  const size_t n = image.total();
  std::vector<Trial> trials;
  if (bilevel) {
    if (n <= 64 * 64) trials = {{9, kPngRle}, {9, kPngDefault}, {9, kPngFiltered}, {9, kPngFixed}};
    else if (n <= 256 * 256) trials = {{7, kPngFiltered}, {7, kPngDefault}};
    else if (n <= 512 * 512 || !plainPicture(image)) trials = {{7, kPngFiltered}};
    else trials = {{8, kPngFiltered}};
  } else if (image.channels() == 1) {
    if (n <= 256 * 256) trials = {{9, kPngDefault}, {9, kPngFiltered}, {9, kPngRle}};
    else trials = {{8, kPngFiltered}, {8, kPngRle}};
  } else {
    if (n <= 256 * 256) trials = {{9, kPngRle}, {9, kPngDefault}};
    else trials = {{8, kPngDefault}};
  }
  std::vector<uint8_t> best;
  for (const Trial& t : trials) {
    std::vector<uint8_t> bytes;
    if (!encodePngMat(image, t.level, t.strategy, bilevel, &bytes))
      return makeError(ErrorCode::kInternal, "image encoding failed", "libpng write failed");
    if (best.empty() || bytes.size() < best.size()) best = std::move(bytes);
  }
  return best;
}

// The digital disk of cleanStrokes: offsets (dx, dy) in [0, n)^2.
std::vector<cv::Point> digitalDisk(double diameter) {
  const int n = static_cast<int>(std::floor(diameter));
  const double c = (n - 1) / 2.0;
  std::vector<cv::Point> disk;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x)
      if ((x - c) * (x - c) + (y - c) * (y - c) <= diameter * diameter / 4 + 1e-9) disk.emplace_back(x, y);
  return disk;
}

// The output pixels of each component (the member masks of scripts/quality.py): the component
// covering at least half of an output pixel's footprint in the layout, -1 where none does.
struct OutputParts {
  std::vector<int32_t> at;     // per output pixel
  std::vector<uint32_t> px;    // per component
  uint64_t foreground = 0;     // output pixels with a component
  std::vector<uint8_t> large;  // per component: covers >= 1% of the foreground
  std::vector<uint32_t> edge;  // boundary pixels of the large parts (when asked for)
};

bool largePart(const OutputParts& p, size_t m) {
  return p.large[m] != 0;
}

OutputParts outputParts(const LayoutImage& layout, int w, int h, const std::vector<int32_t>& member,
                        size_t components, bool with_edge) {
  OutputParts p;
  p.at.assign(static_cast<size_t>(w) * h, -1);
  p.px.assign(components, 0);
  const FitRect fit = fitLayout(layout.width, layout.height, w, h);
  struct Tally {
    int32_t m;
    uint32_t n;
  };
  std::vector<Tally> tally;
  auto span = [](int i, int from, int to) {  // [first, last) layout pixels under output pixel i
    const int a = static_cast<int>(static_cast<int64_t>(i) * from / to);
    const int b = static_cast<int>((static_cast<int64_t>(i + 1) * from + to - 1) / to);
    return std::pair<int, int>(a, std::max(a + 1, std::min(b, from)));
  };
  std::vector<std::pair<int, int>> columns(static_cast<size_t>(fit.width));
  for (int x = 0; x < fit.width; ++x)
    columns[static_cast<size_t>(x)] = span(x, layout.width, fit.width);
  const bool same = fit.width == layout.width && fit.height == layout.height;
  for (int y = 0; y < fit.height; ++y) {
    if (same) {  // one layout pixel per output pixel
      const int32_t* src = member.data() + static_cast<size_t>(y) * layout.width;
      int32_t* dst = p.at.data() + static_cast<size_t>(y + fit.y) * w + fit.x;
      for (int x = 0; x < fit.width; ++x) {
        const int32_t m = src[x];
        if (m < 0 || static_cast<size_t>(m) >= components) continue;
        dst[x] = m;
        ++p.px[static_cast<size_t>(m)], ++p.foreground;
      }
      continue;
    }
    const auto [y0, y1] = span(y, layout.height, fit.height);
    for (int x = 0; x < fit.width; ++x) {
      const auto [x0, x1] = columns[static_cast<size_t>(x)];
      tally.clear();
      uint32_t total = 0;
      for (int ly = y0; ly < y1; ++ly)
        for (int lx = x0; lx < x1; ++lx) {
          ++total;
          const int32_t m = member[static_cast<size_t>(ly) * layout.width + lx];
          if (m < 0 || static_cast<size_t>(m) >= components) continue;
          auto it =
              std::find_if(tally.begin(), tally.end(), [m](const Tally& t) { return t.m == m; });
          if (it == tally.end())
            tally.push_back({m, 1});
          else
            ++it->n;
        }
      for (const Tally& t : tally)
        if (2 * t.n >= total) {
          p.at[static_cast<size_t>(y + fit.y) * w + x + fit.x] = t.m;
          ++p.px[static_cast<size_t>(t.m)], ++p.foreground;
          break;
        }
    }
  }
  p.large.assign(components, 0);
  for (size_t m = 0; m < components; ++m)
    p.large[m] = p.px[m] > 0 && 100 * static_cast<uint64_t>(p.px[m]) >= p.foreground;
  for (int y = 0; y < h && with_edge; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t i = static_cast<size_t>(y) * w + x;
      const int32_t m = p.at[i];
      if (m < 0 || !p.large[static_cast<size_t>(m)]) continue;
      const bool inner = x > 0 && y > 0 && x + 1 < w && y + 1 < h && p.at[i - 1] == m &&
                         p.at[i + 1] == m && p.at[i - w] == m && p.at[i + w] == m;
      if (!inner) p.edge.push_back(static_cast<uint32_t>(i));
    }
  return p;
}

// Per component: {boundary pixels, boundary pixels that see a colour change across the boundary
// within 1 px} of the large parts (scripts/quality.py's "not distinct" test; outside the picture
// white), zero for the others; or of the components whose boundary pixels `pixels` lists.
std::vector<std::array<uint32_t, 2>> boundaryChanges(
    const OutputParts& p, int w, int h, const std::vector<uint8_t>& black,
    const std::vector<uint32_t>* pixels = nullptr) {
  std::vector<std::array<uint32_t, 2>> edge(p.px.size(), {0, 0});
  auto comp = [&](int x, int y) {
    return x < 0 || y < 0 || x >= w || y >= h ? -1 : p.at[static_cast<size_t>(y) * w + x];
  };
  for (const uint32_t i : pixels ? *pixels : p.edge) {
    const int x = static_cast<int>(i % w), y = static_cast<int>(i / w);
    const int32_t m = p.at[i];
    bool in[2] = {false, false}, out[2] = {false, false};
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int qx = x + dx, qy = y + dy;
        const bool valid = qx >= 0 && qy >= 0 && qx < w && qy < h;
        const int c = valid ? black[static_cast<size_t>(qy) * w + qx] : 0;
        (comp(qx, qy) == m ? in : out)[c] = true;
      }
    auto& e = edge[static_cast<size_t>(m)];
    ++e[0], e[1] += (in[0] && out[1]) || (in[1] && out[0]);
  }
  return edge;
}

bool distinct(const std::array<uint32_t, 2>& e) {
  return !e[0] || 2 * e[1] >= e[0];
}

// D-quality-12: marks in `fixed` the output pixels of the components that the cleaning (`before`
// -> `after`) must leave alone (EncodeOptions::clean_keep_parts): the members of a class it set
// apart, and large parts (>= 1% of the foreground) whose black share it changed by more than half
// or that it made not distinct. Returns the bounding box of the pixels it newly marked (empty:
// none).
cv::Rect keepApartParts(const OutputParts& parts, int w, int h, const EncodeOptions& options,
                        const std::vector<uint8_t>& before, const std::vector<uint8_t>& after,
                        std::vector<uint8_t>* fixed) {
  const std::vector<uint32_t>& member_class = *options.member_class;
  const std::vector<int32_t>& at = parts.at;
  std::vector<std::array<uint32_t, 2>> count(member_class.size(), {0, 0});  // before, after
  for (size_t i = 0; i < at.size(); ++i) {
    if (at[i] < 0) continue;
    auto& c = count[static_cast<size_t>(at[i])];
    c[0] += before[i], c[1] += after[i];
  }
  struct Spread {
    double lo_b = 2, hi_b = -1, lo_a = 2, hi_a = -1;
  };
  std::vector<Spread> spread;
  std::vector<uint8_t> keep(count.size(), 0);
  for (size_t m = 0; m < count.size(); ++m) {
    const uint32_t px = parts.px[m];
    if (px < 4) continue;
    const double b = static_cast<double>(count[m][0]) / px,
                 a = static_cast<double>(count[m][1]) / px;
    if (largePart(parts, m) && std::abs(a - b) > 0.5) keep[m] = 1;
    const uint32_t k = member_class[m];
    if (k >= spread.size()) spread.resize(k + 1);
    Spread& s = spread[k];
    s.lo_b = std::min(s.lo_b, b), s.hi_b = std::max(s.hi_b, b);
    s.lo_a = std::min(s.lo_a, a), s.hi_a = std::max(s.hi_a, a);
  }
  for (size_t m = 0; m < count.size(); ++m) {
    const uint32_t k = member_class[m];
    if (k >= spread.size() || spread[k].hi_a < 0) continue;
    const Spread& s = spread[k];
    const double sa = s.hi_a - s.lo_a, sb = s.hi_b - s.lo_b;
    if (sa > options.alike_tolerance && sa > sb + 1e-9) keep[m] = 1;
  }
  // Large parts that were distinct and are not any more.
  const auto edge_before = boundaryChanges(parts, w, h, before);
  const auto edge_after = boundaryChanges(parts, w, h, after);
  for (size_t m = 0; m < count.size(); ++m)
    if (distinct(edge_before[m]) && !distinct(edge_after[m])) keep[m] = 1;
  if (fixed->empty()) fixed->assign(at.size(), 0);
  if (std::find(keep.begin(), keep.end(), 1) == keep.end()) return cv::Rect();
  int x0 = w, y0 = h, x1 = -1, y1 = -1;
  for (size_t i = 0; i < at.size(); ++i) {
    const int32_t m = at[i];
    if (m < 0 || !keep[static_cast<size_t>(m)] || (*fixed)[i]) continue;
    (*fixed)[i] = 1;
    const int x = static_cast<int>(i % w), y = static_cast<int>(i / w);
    x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
  return x1 < 0 ? cv::Rect() : cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
}

// D-quality-13 (EncodeOptions::equalise_classes): see encode.h. `cover` is the foreground share
// per output pixel; black pixels within `band` px of the background stay (the outline keeps the
// width of a stroke). Returns the pixels changed; marks in `changed_members` (resized to the
// picture) the pixels of the members it changed and in `changed_px` (CV_8U) the pixels it changed.
uint64_t equaliseClasses(const OutputParts& parts, int w, int h, const EncodeOptions& options,
                         const std::vector<uint8_t>& cover, int band, std::vector<uint8_t>* black,
                         std::vector<uint8_t>* changed_members, cv::Mat* changed_px) {
  const std::vector<uint32_t>& member_class = *options.member_class;
  const std::vector<uint8_t>& member_color = *options.member_color;
  const size_t nc = std::min(member_class.size(), member_color.size());
  const double tolerance = options.alike_tolerance;
  std::vector<uint32_t> ink(nc, 0);
  for (size_t i = 0; i < parts.at.size(); ++i)
    if (parts.at[i] >= 0 && static_cast<size_t>(parts.at[i]) < nc)
      ink[static_cast<size_t>(parts.at[i])] += (*black)[i];
  std::map<uint32_t, std::vector<uint32_t>> classes;  // visible members by class
  for (size_t m = 0; m < nc; ++m)
    if (parts.px[m] >= 4) classes[member_class[m]].push_back(static_cast<uint32_t>(m));
  auto share = [&](uint32_t m) { return static_cast<double>(ink[m]) / parts.px[m]; };
  auto spreadOf = [&](const std::vector<uint32_t>& ms) {
    double lo = 2, hi = -1;
    for (uint32_t m : ms) lo = std::min(lo, share(m)), hi = std::max(hi, share(m));
    return std::pair<double, double>(lo, hi);
  };
  std::vector<const std::vector<uint32_t>*> apart;
  std::vector<double> apart_spread;  // before the pass
  for (const auto& [k, ms] : classes) {
    if (ms.size() < 2) continue;
    const auto [lo, hi] = spreadOf(ms);
    if (hi - lo > tolerance) apart.push_back(&ms), apart_spread.push_back(hi - lo);
  }
  if (apart.empty()) return 0;
  // Pixels by component (counting sort), the silhouette's boundary, the parts' boundaries.
  std::vector<uint32_t> start(nc + 1, 0), order(parts.foreground);
  for (int32_t m : parts.at)
    if (m >= 0 && static_cast<size_t>(m) < nc) ++start[static_cast<size_t>(m) + 1];
  for (size_t m = 0; m < nc; ++m) start[m + 1] += start[m];
  {
    std::vector<uint32_t> next(start.begin(), start.end() - 1);
    for (size_t i = 0; i < parts.at.size(); ++i)
      if (parts.at[i] >= 0 && static_cast<size_t>(parts.at[i]) < nc)
        order[next[static_cast<size_t>(parts.at[i])]++] = static_cast<uint32_t>(i);
  }
  // The outline's band: pixels within `band` px (Chebyshev) of the background or the border.
  cv::Mat inner;
  {
    cv::Mat covered(h, w, CV_8U);
    for (size_t i = 0; i < cover.size(); ++i) covered.data[i] = cover[i] >= 128 ? 255 : 0;
    const int side = 2 * band + 1;
    cv::erode(covered, inner, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(side, side)),
              cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  }
  auto rim = [&](size_t i) { return inner.data[i] == 0; };
  // Watched: every part of at least kWatchPx output pixels (small parts set apart by a gap, e.g.
  // twins side by side, must not merge either), by their boundary pixels.
  constexpr uint32_t kWatchPx = 16;
  std::vector<uint32_t> watched;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t i = static_cast<size_t>(y) * w + x;
      const int32_t m = parts.at[i];
      if (m < 0 || parts.px[static_cast<size_t>(m)] < kWatchPx) continue;
      const bool interior = x > 0 && y > 0 && x + 1 < w && y + 1 < h && parts.at[i - 1] == m &&
                            parts.at[i + 1] == m && parts.at[i - w] == m && parts.at[i + w] == m;
      if (!interior) watched.push_back(static_cast<uint32_t>(i));
    }
  const auto edge_before = boundaryChanges(parts, w, h, *black, &watched);
  struct Piece {
    uint8_t colour;  // the colour it had
    std::vector<uint32_t> px;
    uint32_t member;
  };
  std::vector<Piece> taken;
  std::vector<uint8_t> seen(parts.at.size(), 0), blocked(parts.at.size(), 0);
  auto classPass = [&](const std::vector<uint32_t>& ms) {
    uint32_t black_px = 0, px = 0;  // the class's colour: its members' colour by pixels
    for (uint32_t m : ms) px += parts.px[m], black_px += member_color[m] ? parts.px[m] : 0;
    const uint8_t base = 2 * black_px >= px ? 1 : 0;
    for (size_t round = 0; round < ms.size(); ++round) {
      const auto [lo, hi] = spreadOf(ms);
      if (hi - lo <= tolerance) return;
      uint32_t m = ms[0];  // the member farthest from the class's colour
      for (uint32_t q : ms)
        if (base ? share(q) < share(m) : share(q) > share(m)) m = q;
      const double want = base ? hi - tolerance : lo + tolerance;
      // Pieces of the other colour inside m (4-connected), smallest first.
      std::vector<std::vector<uint32_t>> pieces;
      std::vector<uint32_t> stack;
      for (uint32_t s = start[m]; s < start[m + 1]; ++s) {
        const uint32_t i0 = order[s];
        if ((*black)[i0] == base || seen[i0] || blocked[i0] || (!base && rim(i0))) continue;
        pieces.emplace_back();
        stack.assign(1, i0);
        seen[i0] = 1;
        while (!stack.empty()) {
          const uint32_t i = stack.back();
          stack.pop_back();
          pieces.back().push_back(i);
          const int x = static_cast<int>(i % w), y = static_cast<int>(i / w);
          const int nx[4] = {x - 1, x + 1, x, x}, ny[4] = {y, y, y - 1, y + 1};
          for (int k = 0; k < 4; ++k) {
            if (nx[k] < 0 || ny[k] < 0 || nx[k] >= w || ny[k] >= h) continue;
            const uint32_t j = static_cast<uint32_t>(ny[k]) * w + nx[k];
            if (seen[j] || blocked[j] || parts.at[j] != static_cast<int32_t>(m) ||
                (*black)[j] == base || (!base && rim(j)))
              continue;
            seen[j] = 1;
            stack.push_back(j);
          }
        }
      }
      for (const auto& piece : pieces)
        for (uint32_t i : piece) seen[i] = 0;
      std::stable_sort(pieces.begin(), pieces.end(),
                       [](const auto& a, const auto& b) { return a.size() < b.size(); });
      for (auto& piece : pieces) {
        if (base ? share(m) >= want : share(m) <= want) break;
        for (uint32_t i : piece) (*black)[i] = base;
        ink[m] = base ? ink[m] + static_cast<uint32_t>(piece.size())
                      : ink[m] - static_cast<uint32_t>(piece.size());
        taken.push_back({static_cast<uint8_t>(1 - base), std::move(piece), m});
      }
      if (base ? share(m) < want : share(m) > want) return;  // nothing more to take in m
    }
  };
  for (const auto* ms : apart) classPass(*ms);
  // Put back the pieces next to a watched part that the pass left without a visible boundary.
  for (int guard = 0; guard < 4 && !taken.empty(); ++guard) {
    const auto edge_after = boundaryChanges(parts, w, h, *black, &watched);
    std::vector<uint8_t> lost(nc, 0);
    bool any = false;
    for (size_t m = 0; m < nc; ++m)
      if (distinct(edge_before[m]) && !distinct(edge_after[m])) lost[m] = 1, any = true;
    if (!any) break;
    auto touches = [&](const Piece& piece) {
      for (uint32_t i : piece.px) {
        const int x = static_cast<int>(i % w), y = static_cast<int>(i / w);
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int qx = x + dx, qy = y + dy;
            if (qx < 0 || qy < 0 || qx >= w || qy >= h) continue;
            const int32_t q = parts.at[static_cast<size_t>(qy) * w + qx];
            if (q >= 0 && static_cast<size_t>(q) < nc && lost[static_cast<size_t>(q)]) return true;
          }
      }
      return false;
    };
    std::vector<Piece> kept;
    for (Piece& piece : taken) {
      if (!touches(piece)) {
        kept.push_back(std::move(piece));
        continue;
      }
      for (uint32_t i : piece.px) (*black)[i] = piece.colour, blocked[i] = 1;
    }
    taken = std::move(kept);
  }
  // A class that the put-back pieces left further apart than before gets all of its pieces back.
  if (!taken.empty()) {
    std::fill(ink.begin(), ink.end(), 0);
    for (size_t i = 0; i < parts.at.size(); ++i)
      if (parts.at[i] >= 0 && static_cast<size_t>(parts.at[i]) < nc)
        ink[static_cast<size_t>(parts.at[i])] += (*black)[i];
    std::map<uint32_t, uint8_t> worse;
    for (size_t k = 0; k < apart.size(); ++k) {
      const auto [lo, hi] = spreadOf(*apart[k]);
      if (hi - lo > apart_spread[k] + 1e-9) worse[member_class[(*apart[k])[0]]] = 1;
    }
    if (!worse.empty()) {
      std::vector<Piece> kept;
      for (Piece& piece : taken) {
        if (!worse.count(member_class[piece.member])) {
          kept.push_back(std::move(piece));
          continue;
        }
        for (uint32_t i : piece.px) (*black)[i] = piece.colour;
      }
      taken = std::move(kept);
    }
  }
  uint64_t changed = 0;
  std::vector<uint8_t> members(nc, 0);
  *changed_px = cv::Mat(h, w, CV_8U, cv::Scalar(0));
  for (const Piece& piece : taken) {
    changed += piece.px.size();
    for (uint32_t i : piece.px) {
      members[static_cast<size_t>(parts.at[i])] = 1;
      changed_px->data[i] = 255;
    }
  }
  changed_members->assign(parts.at.size(), 0);
  for (size_t i = 0; i < parts.at.size(); ++i)
    if (parts.at[i] >= 0 && static_cast<size_t>(parts.at[i]) < nc)
      (*changed_members)[i] = members[static_cast<size_t>(parts.at[i])];
  return changed;
}

}  // namespace

namespace {

// cleanStrokes where only the residue within 2 disk diameters of the pixels changed since the
// picture was last cleaned can differ from what a cleaning left: `start` (CV_8U, non-zero at the
// changed pixels; null: the whole picture is new). Each later pass looks again only near the
// pixels the previous one changed (D-quality-14: what a pass left unchanged it would leave again).
uint64_t cleanStrokesIn(int width, int height, double diameter, const std::vector<uint8_t>& share,
                        std::vector<uint8_t>* black, int max_passes,
                        const std::vector<uint8_t>* fixed, bool drop_black, const cv::Mat* start) {
  assert(black->size() == static_cast<size_t>(width) * height && share.size() == black->size());
  assert(!fixed || fixed->size() == black->size());
  if (!(diameter >= 2) || !(diameter <= 64) || width <= 0 || height <= 0) return 0;
  const std::vector<cv::Point> disk = digitalDisk(diameter);
  const int n = static_cast<int>(std::floor(diameter));
  cv::Mat kernel(n, n, CV_8U, cv::Scalar(0)), reflected;
  for (const cv::Point& q : disk) kernel.at<uint8_t>(q.y, q.x) = 1;
  cv::flip(kernel, reflected, -1);
  const int a = n / 2;
  // Evidence in integer units (exact sums in any order): |share - 127.5| / 127.5 + 1e-3 per
  // changed pixel, times 255000 (a disk of up to 64 x 64 px sums below 2^31).
  constexpr int32_t kUnit = 255000;
  constexpr int32_t kUnknown = -1, kBlocked = -2;  // disk cost cache states
  uint8_t* const bits_data = black->data();
  auto evidence = [&](size_t i) -> int32_t {
    return std::abs(2 * int32_t{share[i]} - 255) * 1000 + 255;
  };
  // Every disk spans its full n x n block (its middle row and column are complete), so it lies in
  // the picture exactly when its block does; a disk reaching outside cannot be completed in black
  // (outside counts as white) and costs nothing outside for white.
  auto blockInside = [&](int ox, int oy) {
    return ox >= 0 && oy >= 0 && ox + n <= width && oy + n <= height;
  };
  // Cost of completing the disk at origin (ox, oy) in colour c over its pixels in the picture;
  // kBlocked when a fixed pixel of the other colour lies in it.
  auto diskCost = [&](int ox, int oy, uint8_t c) -> int32_t {
    int32_t cost = 0;
    const bool inside = blockInside(ox, oy);
    for (const cv::Point& q : disk) {
      const int x = ox + q.x, y = oy + q.y;
      if (!inside && (x < 0 || y < 0 || x >= width || y >= height)) continue;
      const size_t i = static_cast<size_t>(y) * width + x;
      if (bits_data[i] == c) continue;
      if (fixed && (*fixed)[i]) return kBlocked;
      cost += evidence(i);
    }
    return cost;
  };
  cv::Mat bits(height, width, CV_8U, bits_data);  // wraps *black

  // Work inside a region of interest: residue lies within n px of black pixels at first, and
  // within 2n px of the pixels changed by the previous pass after it.
  uint64_t changed = 0;
  const int pad = n;
  cv::Rect roi = start ? cv::boundingRect(*start) : cv::boundingRect(bits);
  int grow = start ? 2 * n : n + 1;
  cv::Mat moved = start ? *start : cv::Mat();  // changed before this pass (empty: everything)
  const cv::Mat near_kernel =
      cv::getStructuringElement(cv::MORPH_RECT, cv::Size(4 * n + 1, 4 * n + 1));
  const cv::Rect image(0, 0, width, height);
  // Disk costs by origin (origins range over the picture and n px around it) for the colour being
  // swept, computed when first asked and kept exact as pixels change. Entries set in a sweep are
  // reset after it.
  const int cw = width + 2 * n;
  std::vector<int32_t> disk_cost;
  std::vector<size_t> touched;
  auto slot = [&](int ox, int oy) { return static_cast<size_t>(oy + n) * cw + (ox + n); };
  for (int pass = 0; pass < max_passes && !roi.empty(); ++pass) {
    roi = cv::Rect(roi.x - grow, roi.y - grow, roi.width + 2 * grow, roi.height + 2 * grow) & image;
    const cv::Rect padded(roi.x - pad, roi.y - pad, roi.width + 2 * pad, roi.height + 2 * pad);
    const cv::Rect inside = padded & image;
    const int top = inside.y - padded.y, left = inside.x - padded.x;
    const int bottom = padded.br().y - inside.br().y, right = padded.br().x - inside.br().x;
    int cx0 = width, cy0 = height, cx1 = -1, cy1 = -1;  // pixels changed in this pass
    cv::Mat near;  // within 2n px of the pixels changed before this pass, over roi
    if (!moved.empty())
      cv::dilate(moved(padded & image), near, near_kernel, cv::Point(-1, -1), 1,
                 cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::Mat moving(height, width, CV_8U, cv::Scalar(0));
    for (uint8_t c : {uint8_t{0}, uint8_t{1}}) {
      // Pixels of colour c outside every disk of colour c: the residue of an opening, over the
      // region and pad pixels around it (outside the picture: white).
      cv::Mat own, mask, eroded, opened;
      cv::compare(bits(inside), c, own, cv::CMP_EQ);
      cv::copyMakeBorder(own, mask, top, bottom, left, right, cv::BORDER_CONSTANT, cv::Scalar(c ? 0 : 255));
      cv::erode(mask, eroded, kernel, cv::Point(a, a), 1, cv::BORDER_CONSTANT, cv::Scalar(c ? 0 : 255));
      cv::dilate(eroded, opened, reflected, cv::Point(n - 1 - a, n - 1 - a), 1, cv::BORDER_CONSTANT,
                 cv::Scalar(0));
      cv::Mat residue = mask & ~opened;
      const cv::Rect core(roi.x - padded.x, roi.y - padded.y, roi.width, roi.height);
      std::vector<cv::Point> points;
      if (near.empty()) {
        cv::findNonZero(residue(core), points);
      } else {
        const cv::Rect in_near(roi.x - inside.x, roi.y - inside.y, roi.width, roi.height);
        cv::findNonZero(residue(core) & near(in_near), points);
      }
      if (points.empty()) continue;
      if (disk_cost.empty()) disk_cost.assign(static_cast<size_t>(cw) * (height + 2 * n), kUnknown);
      auto set = [&](int qx, int qy, uint8_t v) {
        uint8_t& b = bits_data[static_cast<size_t>(qy) * width + qx];
        if (b == v) return;
        const int32_t e = evidence(static_cast<size_t>(qy) * width + qx);
        const int32_t delta = v == c ? -e : e;
        b = v;
        ++changed;
        moving.at<uint8_t>(qy, qx) = 255;
        cx0 = std::min(cx0, qx), cx1 = std::max(cx1, qx);
        cy0 = std::min(cy0, qy), cy1 = std::max(cy1, qy);
        for (const cv::Point& s : disk) {
          int32_t& k = disk_cost[slot(qx - s.x, qy - s.y)];
          if (k >= 0) k += delta;
        }
      };
      for (const cv::Point& pt : points) {
        const int x = pt.x + roi.x, y = pt.y + roi.y;
        const size_t i = static_cast<size_t>(y) * width + x;
        if (bits_data[i] != c) continue;  // changed earlier in this sweep
        if (fixed && (*fixed)[i]) continue;
        // The cheapest disk through (x, y) to complete (the first of the cheapest, in disk order).
        cv::Point origin;
        bool found = false;
        int32_t complete = 0;
        for (const cv::Point& s : disk) {
          const int ox = x - s.x, oy = y - s.y;
          if (c && !blockInside(ox, oy)) continue;  // black cannot reach outside
          const size_t at = slot(ox, oy);
          int32_t& k = disk_cost[at];
          if (k == kUnknown) k = diskCost(ox, oy, c), touched.push_back(at);
          if (k == kBlocked) continue;
          if (!found || k < complete) complete = k, origin = {ox, oy}, found = true;
        }
        if (found && complete == 0) continue;  // supported by now
        // White strokes (halos, lines, gaps between parts) are widened whenever possible; black
        // ones are widened up to one pixel of evidence more than removing them costs.
        if (found && (c == 0 || complete <= evidence(i) + kUnit)) {
          for (const cv::Point& q : disk) {
            const int qx = origin.x + q.x, qy = origin.y + q.y;
            if (qx < 0 || qy < 0 || qx >= width || qy >= height) continue;
            set(qx, qy, c);
          }
        } else if (c == 0 || drop_black) {
          set(x, y, c ? 0 : 1);
        }
      }
      for (size_t at : touched) disk_cost[at] = kUnknown;
      touched.clear();
    }
    roi = cx1 < 0 ? cv::Rect() : cv::Rect(cx0, cy0, cx1 - cx0 + 1, cy1 - cy0 + 1);
    grow = 2 * n;
    moved = moving;
  }
  return changed;
}

}  // namespace

uint64_t cleanStrokes(int width, int height, double diameter, const std::vector<uint8_t>& share,
                      std::vector<uint8_t>* black, int max_passes,
                      const std::vector<uint8_t>* fixed, bool drop_black) {
  return cleanStrokesIn(width, height, diameter, share, black, max_passes, fixed, drop_black,
                        nullptr);
}

FitRect fitLayout(int layout_width, int layout_height, int out_width, int out_height) {
  assert(layout_width > 0 && layout_height > 0 && out_width > 0 && out_height > 0);
  const double s = std::min(static_cast<double>(out_width) / layout_width,
                            static_cast<double>(out_height) / layout_height);
  FitRect r;
  r.width = std::clamp(static_cast<int>(std::lround(layout_width * s)), 1, out_width);
  r.height = std::clamp(static_cast<int>(std::lround(layout_height * s)), 1, out_height);
  r.x = (out_width - r.width) / 2;
  r.y = (out_height - r.height) / 2;
  return r;
}

Downsampled downsampleLayout(const LayoutImage& layout, int out_width, int out_height,
                             bool with_cover) {
  Downsampled d;
  if (!validSide(out_width) || !validSide(out_height) || layout.width <= 0 || layout.height <= 0 ||
      layout.pixels.size() != static_cast<size_t>(layout.width) * layout.height) {
    return d;
  }
  const FitRect fit = fitLayout(layout.width, layout.height, out_width, out_height);
  d.width = out_width;
  d.height = out_height;
  d.ink.assign(static_cast<size_t>(out_width) * out_height, 0);
  if (with_cover) d.cover.assign(d.ink.size(), 0);
  static constexpr uint8_t kInk[3] = {255, 0, 0}, kCover[3] = {255, 255, 0};  // by Pixel value
  auto value = [&](uint8_t pixel) { return std::min<uint8_t>(pixel, kPixBackground); };
  if (fit.width == layout.width && fit.height == layout.height) {
    // Same size: INTER_AREA would copy, so map the pixels directly.
    for (int y = 0; y < fit.height; ++y) {
      const uint8_t* src = layout.pixels.data() + static_cast<size_t>(y) * layout.width;
      const size_t row = static_cast<size_t>(y + fit.y) * out_width + fit.x;
      for (int x = 0; x < fit.width; ++x) {
        const uint8_t v = value(src[x]);
        d.ink[row + x] = kInk[v];
        if (with_cover) d.cover[row + x] = kCover[v];
      }
    }
    return d;
  }
  // One plane per wanted measure (ink, and cover when asked), then a single area resize; the
  // channels of INTER_AREA are independent, so one or two channels give the same ink.
  const int channels = with_cover ? 2 : 1;
  cv::Mat planes(layout.height, layout.width, with_cover ? CV_8UC2 : CV_8UC1);
  for (int y = 0; y < layout.height; ++y) {
    const uint8_t* src = layout.pixels.data() + static_cast<size_t>(y) * layout.width;
    uint8_t* dst = planes.ptr<uint8_t>(y);
    if (with_cover) {
      for (int x = 0; x < layout.width; ++x) {
        const uint8_t v = value(src[x]);
        dst[2 * x] = kInk[v];
        dst[2 * x + 1] = kCover[v];
      }
    } else {
      for (int x = 0; x < layout.width; ++x) dst[x] = kInk[value(src[x])];
    }
  }
  cv::Mat fitted;
  cv::resize(planes, fitted, cv::Size(fit.width, fit.height), 0, 0, cv::INTER_AREA);
  for (int y = 0; y < fit.height; ++y) {
    const uint8_t* src = fitted.ptr<uint8_t>(y);
    const size_t row = static_cast<size_t>(y + fit.y) * out_width + fit.x;
    for (int x = 0; x < fit.width; ++x) {
      d.ink[row + x] = src[channels * x];
      if (with_cover) d.cover[row + x] = src[channels * x + 1];
    }
  }
  return d;
}

namespace {

// The closed outline of D-quality-2 again: a silhouette pixel (covered, with an uncovered
// 4-neighbour or on the border) without black in its 3 x 3 turns black.
void closeOutline(const Downsampled& d, std::vector<uint8_t>* black) {
  const int w = d.width, h = d.height;
  auto blackAt = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < w && y < h && (*black)[static_cast<size_t>(y) * w + x];
  };
  for (int y = 0; y < h; ++y) {
    const uint8_t* c = d.cover.data() + static_cast<size_t>(y) * w;
    const uint8_t* up = y > 0 ? c - w : nullptr;
    const uint8_t* down = y + 1 < h ? c + w : nullptr;
    for (int x = 0; x < w; ++x) {
      if (c[x] < 128) continue;
      const bool rim = x == 0 || x + 1 == w || !up || !down || c[x - 1] < 128 || c[x + 1] < 128 ||
                       up[x] < 128 || down[x] < 128;
      if (!rim) continue;
      bool near = false;
      for (int dy = -1; dy <= 1 && !near; ++dy)
        for (int dx = -1; dx <= 1 && !near; ++dx) near = blackAt(x + dx, y + dy);
      if (!near) (*black)[static_cast<size_t>(y) * w + x] = 1;
    }
  }
}

}  // namespace

Result<std::vector<uint8_t>> encodePng(const LayoutImage& layout, const EncodeOptions& options) {
  if (Status s = validate(layout, options); !s) return Error(s.error());
  const bool white = options.background == Background::kWhite;
  const bool clean = options.clean_stroke_px >= 2 && white;
  const bool equalise = white && options.equalise_classes && options.member &&
                        options.member_class && options.member_color;
  const bool with_cover = options.invert || !white || clean || equalise;
  const Downsampled d = downsampleLayout(layout, options.width, options.height, with_cover);
  if (white) {
    cv::Mat grey(d.height, d.width, CV_8U);
    if (clean || equalise) {
      // D-quality-9 (with D-quality-12's guards) and the closed outline again, then D-quality-13
      // and the cleaning of what it cut, its members' pixels kept.
      const size_t count = static_cast<size_t>(d.width) * d.height;
      std::vector<uint8_t> share(count), black(count);
      for (size_t i = 0; i < count; ++i) {
        share[i] = blackShare(d, i, options.invert);
        black[i] = share[i] >= 128;
      }
      const bool keep = clean && options.clean_keep_parts && options.member && options.member_class;
      OutputParts parts;
      if (keep || equalise)
        parts = outputParts(layout, d.width, d.height, *options.member,
                            options.member_class->size(), clean);
      if (clean) {
        const std::vector<uint8_t> thresholded = keep ? black : std::vector<uint8_t>();
        cleanStrokes(d.width, d.height, options.clean_stroke_px, share, &black, 2, nullptr,
                     !options.clean_keep_parts);
        if (keep) {
          // D-quality-12: at most four more runs; D-quality-14: each one restores the parts it
          // keeps and cleans again around them only.
          std::vector<uint8_t> fixed;
          for (int run = 0; run < 4; ++run) {
            const cv::Rect box =
                keepApartParts(parts, d.width, d.height, options, thresholded, black, &fixed);
            if (box.empty()) break;
            cv::Mat restored(d.height, d.width, CV_8U, cv::Scalar(0));
            for (int y = box.y; y < box.br().y; ++y)
              for (int x = box.x; x < box.br().x; ++x) {
                const size_t i = static_cast<size_t>(y) * d.width + x;
                if (fixed[i] && black[i] != thresholded[i])
                  black[i] = thresholded[i], restored.at<uint8_t>(y, x) = 255;
              }
            if (cv::countNonZero(restored(box)) == 0) continue;
            cleanStrokesIn(d.width, d.height, options.clean_stroke_px, share, &black, 2, &fixed,
                           !options.clean_keep_parts, &restored);
          }
        }
        closeOutline(d, &black);
      }
      if (equalise) {
        const int band = clean ? static_cast<int>(std::floor(options.clean_stroke_px)) : 1;
        std::vector<uint8_t> members;
        cv::Mat box;
        const std::vector<uint8_t> before = black;
        if (equaliseClasses(parts, d.width, d.height, options, d.cover, band, &black, &members,
                            &box) &&
            clean) {
          // The stubs of the strokes cut at the members' boundaries are cleaned, the members'
          // pixels kept; unless that leaves a large part without a visible boundary; then the
          // classes that the cleaning set apart once more.
          std::vector<uint8_t> recleaned = black;
          cleanStrokesIn(d.width, d.height, options.clean_stroke_px, share, &recleaned, 2, &members,
                         !options.clean_keep_parts, &box);
          closeOutline(d, &recleaned);
          // Where it does, the cleaning's changes within 2 px of that part are undone.
          const auto edge_before = boundaryChanges(parts, d.width, d.height, before);
          bool lost = true;
          for (int round = 0; round < 3 && lost; ++round) {
            const auto edge_after = boundaryChanges(parts, d.width, d.height, recleaned);
            std::vector<uint8_t> gone(edge_before.size(), 0);
            lost = false;
            for (size_t m = 0; m < edge_before.size(); ++m)
              if (distinct(edge_before[m]) && !distinct(edge_after[m])) gone[m] = 1, lost = true;
            if (!lost) break;
            for (int y = 0; y < d.height; ++y)
              for (int x = 0; x < d.width; ++x) {
                const size_t i = static_cast<size_t>(y) * d.width + x;
                if (recleaned[i] == black[i]) continue;
                bool near = false;
                for (int dy = -2; dy <= 2 && !near; ++dy)
                  for (int dx = -2; dx <= 2 && !near; ++dx) {
                    const int qx = x + dx, qy = y + dy;
                    if (qx < 0 || qy < 0 || qx >= d.width || qy >= d.height) continue;
                    const int32_t q = parts.at[static_cast<size_t>(qy) * d.width + qx];
                    near = q >= 0 && gone[static_cast<size_t>(q)];
                  }
                if (near) recleaned[i] = black[i];
              }
          }
          if (!lost) {
            black = std::move(recleaned);
            equaliseClasses(parts, d.width, d.height, options, d.cover, band, &black, &members,
                            &box);
          }
        }
      }
      for (int y = 0; y < d.height; ++y) {
        uint8_t* row = grey.ptr<uint8_t>(y);
        for (int x = 0; x < d.width; ++x) row[x] = black[static_cast<size_t>(y) * d.width + x] ? 0 : 255;
      }
      return smallestPng(grey, /*bilevel=*/true);
    }
    for (int y = 0; y < d.height; ++y) {
      uint8_t* row = grey.ptr<uint8_t>(y);
      for (int x = 0; x < d.width; ++x) {
        row[x] =
            blackShare(d, static_cast<size_t>(y) * d.width + x, options.invert) >= 128 ? 0 : 255;
      }
    }
    return smallestPng(grey, /*bilevel=*/true);
  }
  // Transparent: three states (black, white, transparent) in 8-bit RGBA (D-encode-1).
  cv::Mat rgba(d.height, d.width, CV_8UC4);
  for (int y = 0; y < d.height; ++y) {
    cv::Vec4b* row = rgba.ptr<cv::Vec4b>(y);
    for (int x = 0; x < d.width; ++x) {
      const size_t i = static_cast<size_t>(y) * d.width + x;
      if (d.cover[i] < 128) {
        row[x] = cv::Vec4b(255, 255, 255, 0);
        continue;
      }
      const bool black = 2 * static_cast<int>(blackShare(d, i, options.invert)) >= d.cover[i];
      const uint8_t v = black ? 0 : 255;
      row[x] = cv::Vec4b(v, v, v, 255);
    }
  }
  return smallestPng(rgba, /*bilevel=*/false);
}

Result<std::vector<uint8_t>> encodeGray(const LayoutImage& layout, const EncodeOptions& options) {
  if (Status s = validate(layout, options); !s) return Error(s.error());
  const bool with_cover = options.invert || options.background != Background::kWhite;
  const Downsampled d = downsampleLayout(layout, options.width, options.height, with_cover);
  if (options.background == Background::kWhite) {
    cv::Mat grey(d.height, d.width, CV_8U);
    for (int y = 0; y < d.height; ++y) {
      uint8_t* row = grey.ptr<uint8_t>(y);
      for (int x = 0; x < d.width; ++x) {
        row[x] = static_cast<uint8_t>(
            255 - blackShare(d, static_cast<size_t>(y) * d.width + x, options.invert));
      }
    }
    return smallestPng(grey, /*bilevel=*/false);
  }
  cv::Mat rgba(d.height, d.width, CV_8UC4);
  for (int y = 0; y < d.height; ++y) {
    cv::Vec4b* row = rgba.ptr<cv::Vec4b>(y);
    for (int x = 0; x < d.width; ++x) {
      const size_t i = static_cast<size_t>(y) * d.width + x;
      const int cover = d.cover[i];
      if (cover == 0) {
        row[x] = cv::Vec4b(255, 255, 255, 0);
        continue;
      }
      // Un-premultiplied: the grey of the covered part.
      const int black = std::min<int>(blackShare(d, i, options.invert), cover);
      const uint8_t v = static_cast<uint8_t>(255 - (255 * black + cover / 2) / cover);
      row[x] = cv::Vec4b(v, v, v, static_cast<uint8_t>(cover));
    }
  }
  return smallestPng(rgba, /*bilevel=*/false);
}

PotraceParams potraceParams(double width_px, double scale) {
  PotraceParams p;
  const double w = std::max(1.0, width_px);
  // §6.3: nothing narrower than Width is meant to survive; a blob that fits inside a square of side
  // Width/2 is an aliasing speck (halo tips, corners of the disk union), not a feature.
  p.turdsize = std::max(2, static_cast<int>(std::floor((w / 2) * (w / 2))));
  // Potrace's corner test works on the pixel polygon and is already scale-free. 1.2 instead of its
  // default 1.0 (D-encode-6): staircase kinks of slanted edges stop becoming corners (2 anchors
  // each), 12-25% fewer anchors on the corpus, while box corners and halo ends stay sharp (at 1.33
  // the CesiumMilkTruck's box corners were visibly rounded).
  p.alphamax = 1.2;
  // Curve merging may deviate by a fifth of an output pixel, but never by more than Width/4 layout
  // pixels (so no band of width Width loses more than half its width to merging).
  const double per_output_px = scale > 0 ? 1.0 / scale : 1.0;
  p.opttolerance = std::clamp(0.2 * per_output_px, 0.2, std::max(0.2, w / 4));
  return p;
}

namespace {

struct PotraceStateDeleter {
  void operator()(potrace_state_t* s) const { potrace_state_free(s); }
};
struct PotraceParamDeleter {
  void operator()(potrace_param_t* p) const { potrace_param_free(p); }
};

// Appends v rounded to 2 decimals, shortest form ("1.5", "-0.25", "3").
void appendNumber(std::string* out, long hundredths) {
  if (hundredths < 0) {
    out->push_back('-');
    hundredths = -hundredths;
  }
  *out += std::to_string(hundredths / 100);
  const long frac = hundredths % 100;
  if (frac != 0) {
    out->push_back('.');
    out->push_back(static_cast<char>('0' + frac / 10));
    if (frac % 10 != 0) out->push_back(static_cast<char>('0' + frac % 10));
  }
}

// Writes Potrace paths as SVG path data. Image rows are stored top-down in the potrace bitmap, so
// potrace's y is the image row and maps straight to SVG y (orientation is irrelevant under the
// even-odd rule).
class PathWriter {
 public:
  PathWriter(double sx, double sy, double ox, double oy) : sx_(sx), sy_(sy), ox_(ox), oy_(oy) {}

  void write(const potrace_path_t* list, std::string* d, SvgStats* stats) {
    for (const potrace_path_t* p = list; p; p = p->next) {
      const potrace_curve_t& c = p->curve;
      if (c.n <= 0) continue;
      ++stats->paths;
      const Pt start = round(c.c[c.n - 1][2]);
      d->push_back('M');
      appendNumber(d, start.x);
      d->push_back(' ');
      appendNumber(d, start.y);
      cur_ = start;
      for (int i = 0; i < c.n; ++i) {
        if (c.tag[i] == POTRACE_CORNER) {
          d->push_back('l');
          rel(d, round(c.c[i][1]));
          d->push_back(' ');
          rel(d, round(c.c[i][2]));
          cur_ = round(c.c[i][2]);
          stats->anchors += 2;
        } else {
          const Pt base = cur_;
          d->push_back('c');
          relFrom(d, base, round(c.c[i][0]));
          d->push_back(' ');
          relFrom(d, base, round(c.c[i][1]));
          d->push_back(' ');
          relFrom(d, base, round(c.c[i][2]));
          cur_ = round(c.c[i][2]);
          stats->anchors += 1;
        }
      }
      d->push_back('z');
    }
  }

 private:
  struct Pt {
    long x = 0, y = 0;  // hundredths of an output pixel
  };
  Pt round(const potrace_dpoint_t& p) const {
    return {std::lround((ox_ + p.x * sx_) * 100.0), std::lround((oy_ + p.y * sy_) * 100.0)};
  }
  void relFrom(std::string* d, const Pt& base, const Pt& p) const {
    appendNumber(d, p.x - base.x);
    if (p.y - base.y >= 0) d->push_back(' ');  // a '-' separates by itself
    appendNumber(d, p.y - base.y);
  }
  // Relative to the current point, advancing it (consecutive lineto pairs).
  void rel(std::string* d, const Pt& p) {
    relFrom(d, cur_, p);
    cur_ = p;
  }

  double sx_, sy_, ox_, oy_;
  Pt cur_;
};

// Traces the pixels for which `select` is true; returns SVG path data.
template <class Select>
Result<std::string> tracePixels(const LayoutImage& layout, const PotraceParams& params,
                                const FitRect& fit, Select select, SvgStats* stats) {
  constexpr int kBits = static_cast<int>(sizeof(potrace_word) * 8);
  potrace_bitmap_t bm;
  bm.w = layout.width;
  bm.h = layout.height;
  bm.dy = (layout.width + kBits - 1) / kBits;
  std::vector<potrace_word> words(static_cast<size_t>(bm.dy) * bm.h, 0);
  bool any = false;
  for (int y = 0; y < layout.height; ++y) {
    potrace_word* line = words.data() + static_cast<size_t>(y) * bm.dy;  // scanline y = image row y
    const uint8_t* row = layout.pixels.data() + static_cast<size_t>(y) * layout.width;
    for (int x = 0; x < layout.width; ++x) {
      if (!select(row[x])) continue;
      line[x / kBits] |= potrace_word{1} << (kBits - 1 - x % kBits);  // MSB = leftmost
      any = true;
    }
  }
  if (!any) return std::string();
  bm.map = words.data();
  std::unique_ptr<potrace_param_t, PotraceParamDeleter> param(potrace_param_default());
  if (!param)
    return makeError(ErrorCode::kInternal, "vectorisation failed", "potrace_param_default");
  param->turdsize = params.turdsize;
  param->alphamax = params.alphamax;
  param->opttolerance = params.opttolerance;
  param->opticurve = 1;
  std::unique_ptr<potrace_state_t, PotraceStateDeleter> state(potrace_trace(param.get(), &bm));
  if (!state || state->status != POTRACE_STATUS_OK) {
    return makeError(ErrorCode::kInternal, "vectorisation failed", "potrace_trace");
  }
  std::string d;
  PathWriter writer(static_cast<double>(fit.width) / layout.width,
                    static_cast<double>(fit.height) / layout.height, fit.x, fit.y);
  writer.write(state->plist, &d, stats);
  return d;
}

}  // namespace

Result<std::string> encodeSvg(const LayoutImage& layout, const EncodeOptions& options) {
  return encodeSvg(layout, options, nullptr);
}

Result<std::string> encodeSvg(const LayoutImage& layout, const EncodeOptions& options,
                              SvgStats* stats) {
  if (Status s = validate(layout, options); !s) return Error(s.error());
  SvgStats local;
  SvgStats* st = stats ? stats : &local;
  *st = {};
  const FitRect fit = fitLayout(layout.width, layout.height, options.width, options.height);
  const PotraceParams params =
      potraceParams(options.width_px, static_cast<double>(fit.width) / layout.width);
  const uint8_t ink = options.invert ? kPixWhite : kPixBlack;

  std::string svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" +
                    std::to_string(options.width) + "\" height=\"" +
                    std::to_string(options.height) + "\" viewBox=\"0 0 " +
                    std::to_string(options.width) + " " + std::to_string(options.height) + "\">";
  if (options.background == Background::kWhite) {
    svg += "<rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>";
  } else {
    auto silhouette = tracePixels(
        layout, params, fit, [](uint8_t v) { return v != kPixBackground; }, st);
    if (!silhouette) return Error(silhouette.error());
    if (!silhouette->empty())
      svg += "<path fill=\"#fff\" fill-rule=\"evenodd\" d=\"" + *silhouette + "\"/>";
  }
  auto black = tracePixels(
      layout, params, fit, [ink](uint8_t v) { return v == ink; }, st);
  if (!black) return Error(black.error());
  if (!black->empty()) svg += "<path fill-rule=\"evenodd\" d=\"" + *black + "\"/>";
  svg += "</svg>\n";
  return svg;
}

}  // namespace bwthumb::engine
