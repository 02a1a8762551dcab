// SPDX-License-Identifier: GPL-3.0-or-later
// Encoders (§8): bilevel and grey PNG, Potrace SVG; sizes, bit depths, transparency, inversion.
#include "bwthumb/styles/bw/encode.h"

#include <gtest/gtest.h>

#include <random>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <regex>

#include "test_paths.h"

namespace bwthumb::engine {
namespace {

// A w x h layout of one pixel value.
LayoutImage filledLayout(int w, int h, uint8_t value) {
  LayoutImage img;
  img.width = w;
  img.height = h;
  img.pixels.assign(static_cast<size_t>(w) * h, value);
  return img;
}

// A sample layout, 800 x 600: a black back body with a white halo cut around a black front disk,
// a white panel with a black feature-line-like bar, a white block near the top-left corner (so that
// flips show), and background margins.
LayoutImage sampleLayout() {
  LayoutImage img;
  img.width = 800;
  img.height = 600;
  img.pixels.assign(static_cast<size_t>(img.width) * img.height, kPixBackground);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      uint8_t v = kPixBackground;
      if (x >= 100 && x < 700 && y >= 150 && y < 450) v = kPixBlack;
      const double dx = x + 0.5 - 300, dy = y + 0.5 - 300, r2 = dx * dx + dy * dy;
      if (r2 <= 120 * 120)
        v = kPixBlack;
      else if (r2 <= 128 * 128 && v == kPixBlack)
        v = kPixWhite;  // halo
      if (x >= 480 && x < 660 && y >= 200 && y < 400)
        v = (y >= 296 && y < 304) ? kPixBlack : kPixWhite;
      if (x >= 120 && x < 180 && y >= 160 && y < 200)
        v = kPixWhite;  // breaks the vertical symmetry
      img.pixels[static_cast<size_t>(y) * img.width + x] = v;
    }
  return img;
}

struct Bbox {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  void extend(double x, double y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  }
};

// Pixel bbox of the layout's pixels equal to `value`, in layout coordinates [x0, x1+1).
Bbox pixelBbox(const LayoutImage& img, uint8_t value) {
  Bbox b;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (img.pixels[static_cast<size_t>(y) * img.width + x] == value) {
        b.extend(x, y);
        b.extend(x + 1, y + 1);
      }
  return b;
}

struct PngHeader {
  int width = 0, height = 0, bit_depth = 0, colour_type = -1;
};
PngHeader pngHeader(const std::vector<uint8_t>& png) {
  PngHeader h;
  if (png.size() < 33) return h;
  auto be32 = [&](size_t o) {
    return (png[o] << 24) | (png[o + 1] << 16) | (png[o + 2] << 8) | png[o + 3];
  };
  h.width = be32(16);
  h.height = be32(20);
  h.bit_depth = png[24];
  h.colour_type = png[25];
  return h;
}

cv::Mat decode(const std::vector<uint8_t>& png) {
  return cv::imdecode(png, cv::IMREAD_UNCHANGED);
}

EncodeOptions opts(int w, int h, Background bg = Background::kWhite, bool invert = false) {
  EncodeOptions o;
  o.width = w;
  o.height = h;
  o.background = bg;
  o.invert = invert;
  return o;
}

// Minimal reader of the SVGs we write: attributes and the points of every path.
struct ParsedSvg {
  int width = 0, height = 0;
  std::string view_box;
  bool has_rect = false;
  std::vector<std::string> fills;  // per path: fill attribute ("" when absent = black)
  std::vector<Bbox> bboxes;        // per path: over anchors and control points
  std::vector<std::vector<std::vector<cv::Point2d>>> polygons;  // per path: flattened subpaths
  size_t subpaths = 0;
};

ParsedSvg parseSvg(const std::string& svg) {
  ParsedSvg p;
  std::smatch m;
  if (std::regex_search(
          svg, m,
          std::regex("<svg[^>]* width=\"(\\d+)\" height=\"(\\d+)\" viewBox=\"([^\"]*)\""))) {
    p.width = std::stoi(m[1]);
    p.height = std::stoi(m[2]);
    p.view_box = m[3];
  }
  p.has_rect = svg.find("<rect") != std::string::npos;
  const std::regex path_re("<path( fill=\"([^\"]*)\")? fill-rule=\"evenodd\" d=\"([^\"]*)\"/>");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), path_re);
       it != std::sregex_iterator(); ++it) {
    p.fills.push_back((*it)[2]);
    const std::string d = (*it)[3];
    Bbox b;
    std::vector<std::vector<cv::Point2d>> polys;
    const char* s = d.c_str();
    char cmd = 0;
    double cx = 0, cy = 0, sx = 0, sy = 0;
    auto number = [&]() {
      char* end = nullptr;
      const double v = std::strtod(s, &end);
      EXPECT_NE(end, s) << "bad number at: " << s;
      s = end;
      return v;
    };
    while (*s) {
      if (*s == ' ') {
        ++s;
        continue;
      }
      if (std::isalpha(static_cast<unsigned char>(*s))) {
        cmd = *s++;
        if (cmd == 'z') {
          cx = sx;
          cy = sy;
        }
        if (cmd == 'M') {
          ++p.subpaths;
          polys.emplace_back();
        }
        continue;
      }
      if (cmd == 'M') {
        cx = sx = number();
        cy = sy = number();
        b.extend(cx, cy);
        polys.back().emplace_back(cx, cy);
      } else if (cmd == 'l') {
        cx += number();
        cy += number();
        b.extend(cx, cy);
        polys.back().emplace_back(cx, cy);
      } else if (cmd == 'c') {
        double pts[6];
        for (double& v : pts) v = number();
        for (int k = 0; k < 3; ++k) b.extend(cx + pts[2 * k], cy + pts[2 * k + 1]);
        for (int k = 1; k <= 16; ++k) {  // flatten the cubic
          const double t = k / 16.0, u = 1 - t;
          const double bx = 3 * u * u * t * pts[0] + 3 * u * t * t * pts[2] + t * t * t * pts[4];
          const double by = 3 * u * u * t * pts[1] + 3 * u * t * t * pts[3] + t * t * t * pts[5];
          polys.back().emplace_back(cx + bx, cy + by);
        }
        cx += pts[4];
        cy += pts[5];
      } else {
        ADD_FAILURE() << "unexpected command " << cmd;
        break;
      }
    }
    p.bboxes.push_back(b);
    p.polygons.push_back(std::move(polys));
  }
  return p;
}

// Rasterises path `index` of a parsed SVG (even-odd, as cv::fillPoly fills) into 255-on-0: drawn
// 4x supersampled, area-averaged and thresholded at half coverage like the bilevel PNG.
cv::Mat rasterisePath(const ParsedSvg& p, size_t index) {
  constexpr int kSuper = 4;
  cv::Mat big(p.height * kSuper, p.width * kSuper, CV_8U, cv::Scalar(0));
  std::vector<std::vector<cv::Point>> contours;
  for (const auto& poly : p.polygons[index]) {
    std::vector<cv::Point> c;
    for (const auto& q : poly) {
      c.emplace_back(cvRound((q.x * kSuper - 0.5) * 16), cvRound((q.y * kSuper - 0.5) * 16));
    }
    contours.push_back(std::move(c));
  }
  cv::fillPoly(big, contours, cv::Scalar(255), cv::LINE_8, 4);
  cv::Mat small, out;
  cv::resize(big, small, cv::Size(p.width, p.height), 0, 0, cv::INTER_AREA);
  cv::threshold(small, out, 127, 255, cv::THRESH_BINARY);
  return out;
}

const int kSizes[][2] = {{64, 64}, {256, 256}, {1024, 1024}, {100, 37}, {1, 1}, {37, 300}};

TEST(EncodeFit, CentresAndPreservesAspect) {
  const FitRect f = fitLayout(1600, 1200, 64, 64);
  EXPECT_EQ(f.x, 0);
  EXPECT_EQ(f.y, 8);
  EXPECT_EQ(f.width, 64);
  EXPECT_EQ(f.height, 48);
  const FitRect g = fitLayout(100, 1000, 64, 64);
  EXPECT_EQ(g.width, 6);
  EXPECT_EQ(g.height, 64);
  EXPECT_EQ(g.x, 29);
  const FitRect tiny = fitLayout(1000, 10, 16, 16);
  EXPECT_EQ(tiny.height, 1) << "never zero";
}

TEST(EncodeDownsample, AreaAveragesInkAndCover) {
  LayoutImage img;
  img.width = 4;
  img.height = 2;
  img.pixels = {kPixBlack, kPixBlack, kPixWhite, kPixBackground,  //
                kPixBlack, kPixWhite, kPixWhite, kPixBackground};
  const Downsampled d = downsampleLayout(img, 2, 2);
  ASSERT_EQ(d.width, 2);
  ASSERT_EQ(d.height, 2);
  // Fitted into 2 x 1 at the top (slack 1 row: top gets 0).
  EXPECT_NEAR(d.ink[0], 191, 1);  // 3 of 4 black
  EXPECT_NEAR(d.cover[0], 255, 0);
  EXPECT_NEAR(d.ink[1], 0, 0);
  EXPECT_NEAR(d.cover[1], 128, 1);  // 2 of 4 foreground
  EXPECT_EQ(d.ink[2], 0);
  EXPECT_EQ(d.cover[2], 0);
  EXPECT_EQ(downsampleLayout(img, 0, 5).width, 0);
}

TEST(EncodeDownsample, InkDoesNotDependOnCoverAndSameSizeIsACopy) {
  LayoutImage img;
  img.width = 97;
  img.height = 61;
  std::mt19937 rng(7);
  for (int i = 0; i < img.width * img.height; ++i)
    img.pixels.push_back(static_cast<uint8_t>(rng() % 3));
  // Non-integer ratio: the one-channel resize gives the ink of the two-channel one.
  const Downsampled both = downsampleLayout(img, 40, 40, /*with_cover=*/true);
  const Downsampled ink_only = downsampleLayout(img, 40, 40, /*with_cover=*/false);
  EXPECT_EQ(both.ink, ink_only.ink);
  EXPECT_TRUE(ink_only.cover.empty());
  EXPECT_EQ(both.cover.size(), both.ink.size());
  // Same size (centred in a taller box): ink and cover are the pixels themselves.
  const Downsampled same = downsampleLayout(img, 97, 71);
  const int top = (71 - 61) / 2;
  for (int y = 0; y < 71; ++y)
    for (int x = 0; x < 97; ++x) {
      const size_t o = static_cast<size_t>(y) * 97 + x;
      const int iy = y - top;
      const uint8_t p = iy >= 0 && iy < 61 ? img.pixels[static_cast<size_t>(iy) * 97 + x] : uint8_t{kPixBackground};
      ASSERT_EQ(same.ink[o], p == kPixBlack ? 255 : 0) << x << "," << y;
      ASSERT_EQ(same.cover[o], p == kPixBackground ? 0 : 255) << x << "," << y;
    }
}

TEST(Encode, RejectsOutputSizesOutOfRange) {
  const LayoutImage img = sampleLayout();
  for (auto [w, h] : {std::pair{0, 64}, {64, 0}, {-3, 64}, {16385, 64}, {64, 16385}}) {
    auto png = encodePng(img, opts(w, h));
    ASSERT_FALSE(png.ok());
    EXPECT_EQ(png.error().code, ErrorCode::kInvalidParameter);
    auto gray = encodeGray(img, opts(w, h));
    ASSERT_FALSE(gray.ok());
    EXPECT_EQ(gray.error().code, ErrorCode::kInvalidParameter);
    auto svg = encodeSvg(img, opts(w, h));
    ASSERT_FALSE(svg.ok());
    EXPECT_EQ(svg.error().code, ErrorCode::kInvalidParameter);
  }
  EXPECT_TRUE(encodeSvg(img, opts(16384, 16384)).ok());
  LayoutImage empty;
  EXPECT_EQ(encodePng(empty, opts(64, 64)).error().code, ErrorCode::kInvalidParameter);
}

TEST(Encode, BilevelPngIsOneBitAtRequestedSize) {
  const LayoutImage img = sampleLayout();
  for (const auto& s : kSizes) {
    auto png = encodePng(img, opts(s[0], s[1]));
    ASSERT_TRUE(png.ok());
    const PngHeader h = pngHeader(*png);
    EXPECT_EQ(h.width, s[0]);
    EXPECT_EQ(h.height, s[1]);
    EXPECT_EQ(h.bit_depth, 1);
    EXPECT_EQ(h.colour_type, 0);  // greyscale
    const cv::Mat m = decode(*png);
    ASSERT_FALSE(m.empty());
    EXPECT_EQ(m.cols, s[0]);
    EXPECT_EQ(m.rows, s[1]);
    EXPECT_EQ(m.channels(), 1);
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        const uint8_t v = m.at<uint8_t>(y, x);
        ASSERT_TRUE(v == 0 || v == 255);
      }
  }
  const cv::Mat m = decode(*encodePng(img, opts(256, 256)));
  cv::imwrite((test::outputDir("realise") / "sample_bilevel_256.png").string(), m);
  // 800x600 -> 256x192 at y = 32; the body centre (disk centre at 300,300 -> 96,128) is black.
  EXPECT_EQ(m.at<uint8_t>(128, 96), 0);
  EXPECT_EQ(m.at<uint8_t>(5, 5), 255);
}

// True when every pixel of either colour lies in a 2 x 2 block of its own colour (outside: white).
bool strokesAtLeastTwo(int w, int h, const std::vector<uint8_t>& black) {
  auto colour = [&](int x, int y) -> int {
    return x < 0 || y < 0 || x >= w || y >= h ? 0 : black[static_cast<size_t>(y) * w + x];
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      bool ok = false;
      for (int oy = y - 1; oy <= y && !ok; ++oy)
        for (int ox = x - 1; ox <= x && !ok; ++ox)
          ok = colour(ox, oy) == colour(x, y) && colour(ox + 1, oy) == colour(x, y) &&
               colour(ox, oy + 1) == colour(x, y) && colour(ox + 1, oy + 1) == colour(x, y);
      if (!ok) return false;
    }
  return true;
}

// D-quality-9: a 1-px white gap between two black blocks is widened (not filled), a 1-px black
// line with some ink beside it is widened, an isolated faint black speck is removed; diameter < 2
// changes nothing.
TEST(Encode, CleanStrokesWidensThinStrokesAndDropsSpecks) {
  const int w = 24, h = 12;
  std::vector<uint8_t> share(static_cast<size_t>(w) * h, 0);
  auto set = [&](int x, int y, uint8_t v) { share[static_cast<size_t>(y) * w + x] = v; };
  for (int y = 2; y < 10; ++y) {
    for (int x = 1; x < 6; ++x) set(x, y, 255);    // block A
    set(6, y, 100);                                // 1-px gap, 39% ink
    for (int x = 7; x < 12; ++x) set(x, y, 255);   // block B
    set(16, y, 200);                               // 1-px black line
    set(17, y, 100);                               // with some ink beside it
  }
  set(21, 5, 140);  // faint speck
  std::vector<uint8_t> black(share.size());
  for (size_t i = 0; i < share.size(); ++i) black[i] = share[i] >= 128;
  std::vector<uint8_t> same = black;
  EXPECT_EQ(cleanStrokes(w, h, 1.5, share, &same), 0u);
  EXPECT_EQ(same, black);
  EXPECT_FALSE(strokesAtLeastTwo(w, h, black));
  EXPECT_GT(cleanStrokes(w, h, 2.0, share, &black), 0u);
  EXPECT_TRUE(strokesAtLeastTwo(w, h, black));
  auto at = [&](int x, int y) { return black[static_cast<size_t>(y) * w + x]; };
  for (int y = 2; y < 10; ++y) {
    EXPECT_EQ(at(6, y), 0) << y;   // the gap stays white ...
    EXPECT_EQ(at(3, y), 1) << y;   // ... between two black blocks
    EXPECT_EQ(at(9, y), 1) << y;
    EXPECT_EQ(at(16, y), 1) << y;  // the line stays, 2 px wide
    EXPECT_EQ(at(15, y) + at(17, y), 1) << y;
  }
  EXPECT_EQ(at(21, 5), 0);
}

// D-quality-12: the contract of cleanStrokes evaluated directly (every disk re-summed, the residue
// over the whole picture each sweep), for comparison with its cached disk costs and regions.
std::vector<uint8_t> cleanStrokesDirect(int w, int h, double diameter,
                                        const std::vector<uint8_t>& share,
                                        std::vector<uint8_t> black, int passes) {
  const int n = static_cast<int>(std::floor(diameter));
  const double c0 = (n - 1) / 2.0;
  std::vector<std::pair<int, int>> disk;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x)
      if ((x - c0) * (x - c0) + (y - c0) * (y - c0) <= diameter * diameter / 4 + 1e-9)
        disk.emplace_back(x, y);
  const int64_t inf = int64_t{1} << 40;
  auto cost = [&](int x, int y, uint8_t c) -> int64_t {
    if (x < 0 || y < 0 || x >= w || y >= h) return c ? inf : 0;
    const size_t i = static_cast<size_t>(y) * w + x;
    return black[i] == c ? 0 : std::abs(2 * int64_t{share[i]} - 255) * 1000 + 255;
  };
  for (int pass = 0; pass < passes; ++pass)
    for (uint8_t c : {uint8_t{0}, uint8_t{1}}) {
      std::vector<size_t> residue;
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          if (black[static_cast<size_t>(y) * w + x] != c) continue;
          bool held = false;
          for (const auto& s : disk) {
            bool all = true;
            for (const auto& q : disk)
              all = all && cost(x - s.first + q.first, y - s.second + q.second, c) == 0;
            held = held || all;
          }
          if (!held) residue.push_back(static_cast<size_t>(y) * w + x);
        }
      for (size_t i : residue) {
        const int x = static_cast<int>(i % w), y = static_cast<int>(i / w);
        if (black[i] != c) continue;
        int64_t best = inf;
        int bx = 0, by = 0;
        for (const auto& s : disk) {
          int64_t k = 0;
          for (const auto& q : disk) k += cost(x - s.first + q.first, y - s.second + q.second, c);
          if (k < best) best = k, bx = x - s.first, by = y - s.second;
        }
        if (best == 0) continue;
        const int64_t drop = cost(x, y, c ? 0 : 1);
        if (best < inf && (c == 0 || best <= drop + 255000)) {
          for (const auto& q : disk) {
            const int qx = bx + q.first, qy = by + q.second;
            if (qx >= 0 && qy >= 0 && qx < w && qy < h) black[static_cast<size_t>(qy) * w + qx] = c;
          }
        } else {
          black[i] = c ? 0 : 1;
        }
      }
    }
  return black;
}

// D-quality-12: cleanStrokes (disk costs cached and updated as pixels change, work restricted to a
// region around the changes) gives exactly the pixels of its contract evaluated directly, on noisy
// pictures with blobs, thin strokes and specks, for the size policy's diameters 2, 2.5, 3 and 5.
TEST(Encode, CleanStrokesCachedCostsMatchTheDirectEvaluation) {
  std::mt19937 rng(12);
  for (double diameter : {2.0, 2.5, 3.0, 5.0})
    for (int trial = 0; trial < 6; ++trial) {
      const int w = 37 + trial * 3, h = 29 + trial;
      std::vector<uint8_t> share(static_cast<size_t>(w) * h, 0);
      std::uniform_int_distribution<int> px(0, w - 1), py(0, h - 1), rad(0, 4), v(0, 255);
      cv::Mat m(h, w, CV_8U, share.data());
      for (int k = 0; k < 8; ++k)
        cv::circle(m, {px(rng), py(rng)}, rad(rng), cv::Scalar(v(rng)), -1);
      for (int k = 0; k < 5; ++k)
        cv::line(m, {px(rng), py(rng)}, {px(rng), py(rng)}, cv::Scalar(v(rng)), 1);
      for (int k = 0; k < 40; ++k)
        share[static_cast<size_t>(py(rng)) * w + px(rng)] = static_cast<uint8_t>(v(rng));
      std::vector<uint8_t> black(share.size());
      for (size_t i = 0; i < share.size(); ++i) black[i] = share[i] >= 128;
      const std::vector<uint8_t> direct = cleanStrokesDirect(w, h, diameter, share, black, 2);
      const uint64_t changed = cleanStrokes(w, h, diameter, share, &black, 2);
      EXPECT_EQ(black, direct) << "diameter " << diameter << " trial " << trial;
      EXPECT_GT(changed, 0u) << "diameter " << diameter << " trial " << trial;
    }
}

// D-quality-12: fixed pixels keep their colour; without drop_black a thin black stroke that
// cannot be widened cheaply is left instead of removed.
TEST(Encode, CleanStrokesKeepsFixedPixelsAndBlackWhenAsked) {
  const int w = 30, h = 20;
  std::vector<uint8_t> share(static_cast<size_t>(w) * h, 0);
  for (int y = 3; y < 17; ++y) share[static_cast<size_t>(y) * w + 10] = 255;  // a 1-px black line
  share[5 * w + 22] = 200;                                                    // a black speck
  std::vector<uint8_t> black(share.size());
  for (size_t i = 0; i < share.size(); ++i) black[i] = share[i] >= 128;
  std::vector<uint8_t> dropped = black;
  cleanStrokes(w, h, 3.0, share, &dropped);
  EXPECT_EQ(dropped[5 * w + 22], 0);  // removed by default
  for (int y = 3; y < 17; ++y) EXPECT_EQ(dropped[static_cast<size_t>(y) * w + 10], 0) << y;
  std::vector<uint8_t> kept = black;
  cleanStrokes(w, h, 3.0, share, &kept, 2, nullptr, /*drop_black=*/false);
  EXPECT_EQ(kept[5 * w + 22], 1);
  for (int y = 3; y < 17; ++y) EXPECT_EQ(kept[static_cast<size_t>(y) * w + 10], 1) << y;
  std::vector<uint8_t> fixed(share.size(), 0), part = black;
  for (int y = 3; y < 17; ++y) fixed[static_cast<size_t>(y) * w + 10] = 1;
  cleanStrokes(w, h, 3.0, share, &part, 2, &fixed);
  for (int y = 3; y < 17; ++y) EXPECT_EQ(part[static_cast<size_t>(y) * w + 10], 1) << y;
  EXPECT_EQ(part[5 * w + 22], 0);  // not fixed: removed
}

// D-quality-12: at a 5-px stroke the plain cleaning (D-quality-9) removes two 3-px black bars
// (components 1 and 2, one congruence class) from a white plate; with clean_keep_parts they stay.
TEST(Encode, CleanKeepPartsLeavesThinBarsAtFivePx) {
  const int w = 60, h = 40;
  LayoutImage img = filledLayout(w, h, kPixWhite);
  std::vector<int32_t> member(img.pixels.size(), 0);
  for (int y = 8; y < 32; ++y)
    for (int x : {14, 15, 16, 40, 41, 42}) {
      img.pixels[static_cast<size_t>(y) * w + x] = kPixBlack;
      member[static_cast<size_t>(y) * w + x] = x < 30 ? 1 : 2;
    }
  const std::vector<uint32_t> member_class = {0, 1, 1};
  EncodeOptions o = opts(w, h);
  o.clean_stroke_px = 5;
  auto black_at = [&](const EncodeOptions& eo, int x, int y) {
    const cv::Mat m = decode(*encodePng(img, eo));
    return m.at<uint8_t>(y, x) == 0;
  };
  EXPECT_FALSE(black_at(o, 15, 20));
  EXPECT_FALSE(black_at(o, 41, 20));
  o.clean_keep_parts = true;
  o.member = &member;
  o.member_class = &member_class;
  for (int x : {14, 15, 16, 40, 41, 42}) EXPECT_TRUE(black_at(o, x, 20)) << x;
}

// D-quality-13: two congruent black boxes, one crossed by a white line (a crease visible on one
// member only): the line inside the outlying member takes the class's colour.
TEST(Encode, EqualiseClassesDropsStrokesOfTheOutlyingMember) {
  const int w = 60, h = 40;
  LayoutImage img = filledLayout(w, h, kPixBackground);
  std::vector<int32_t> member(img.pixels.size(), -1);
  for (int y = 10; y < 30; ++y)
    for (int x = 5; x < 55; ++x) {
      if (x >= 25 && x < 35) continue;
      const size_t i = static_cast<size_t>(y) * w + x;
      const bool cross = x >= 35 && ((x >= 43 && x < 47) || (y >= 18 && y < 22));
      img.pixels[i] = cross ? kPixWhite : kPixBlack;
      member[i] = x < 25 ? 0 : 1;
    }
  const std::vector<uint32_t> member_class = {0, 0};
  const std::vector<uint8_t> member_color = {1, 1};
  EncodeOptions o = opts(w, h);
  auto black_at = [&](const EncodeOptions& eo, int x, int y) {
    const cv::Mat m = decode(*encodePng(img, eo));
    return m.at<uint8_t>(y, x) == 0;
  };
  EXPECT_FALSE(black_at(o, 44, 12));
  EXPECT_FALSE(black_at(o, 40, 19));
  o.member = &member;
  o.member_class = &member_class;
  o.member_color = &member_color;
  o.equalise_classes = true;
  EXPECT_TRUE(black_at(o, 44, 12));
  EXPECT_TRUE(black_at(o, 40, 19));
  EXPECT_TRUE(black_at(o, 10, 12));
  // Within the tolerance nothing changes: a short notch of 4 x 4 px (4% of the member).
  for (size_t i = 0; i < img.pixels.size(); ++i)
    if (img.pixels[i] == kPixWhite) img.pixels[i] = kPixBlack;
  for (int y = 10; y < 14; ++y)
    for (int x = 43; x < 47; ++x) img.pixels[static_cast<size_t>(y) * w + x] = kPixWhite;
  EXPECT_FALSE(black_at(o, 44, 11));
}

// D-quality-13: the white band that sets a small part apart from the large part around it stays
// even though its congruent twin (on the background) has none: taking it would merge the parts.
TEST(Encode, EqualiseClassesKeepsTheBandThatSetsALargePartApart) {
  const int w = 80, h = 40;
  LayoutImage img = filledLayout(w, h, kPixBackground);
  std::vector<int32_t> member(img.pixels.size(), -1);
  auto put = [&](int x, int y, uint8_t v, int32_t m) {
    img.pixels[static_cast<size_t>(y) * w + x] = v;
    member[static_cast<size_t>(y) * w + x] = m;
  };
  for (int y = 2; y < 38; ++y)
    for (int x = 2; x < 38; ++x) put(x, y, kPixBlack, 0);
  for (int y = 12; y < 28; ++y)
    for (int x = 12; x < 28; ++x) {
      const bool ring = x < 15 || x >= 25 || y < 15 || y >= 25;
      put(x, y, ring ? kPixWhite : kPixBlack, 1);
      put(x + 38, y, kPixBlack, 2);
    }
  const std::vector<uint32_t> member_class = {0, 1, 1};
  const std::vector<uint8_t> member_color = {1, 1, 1};
  EncodeOptions o = opts(w, h);
  o.member = &member;
  o.member_class = &member_class;
  o.member_color = &member_color;
  o.equalise_classes = true;
  const cv::Mat m = decode(*encodePng(img, o));
  EXPECT_EQ(m.at<uint8_t>(13, 13), 255);
  EXPECT_EQ(m.at<uint8_t>(20, 13), 255);
  EXPECT_EQ(m.at<uint8_t>(20, 20), 0);
  EXPECT_EQ(m.at<uint8_t>(5, 5), 0);
}

TEST(Encode, GrayPngIsEightBitAntiAliased) {
  const LayoutImage img = sampleLayout();
  for (const auto& s : kSizes) {
    auto png = encodeGray(img, opts(s[0], s[1]));
    ASSERT_TRUE(png.ok());
    const PngHeader h = pngHeader(*png);
    EXPECT_EQ(h.width, s[0]);
    EXPECT_EQ(h.height, s[1]);
    EXPECT_EQ(h.bit_depth, 8);
    EXPECT_EQ(h.colour_type, 0);
    const cv::Mat m = decode(*png);
    ASSERT_EQ(m.type(), CV_8UC1);
    EXPECT_EQ(m.cols, s[0]);
    EXPECT_EQ(m.rows, s[1]);
  }
  const cv::Mat m = decode(*encodeGray(img, opts(256, 256)));
  cv::imwrite((test::outputDir("realise") / "sample_gray_256.png").string(), m);
  int intermediate = 0;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      intermediate += m.at<uint8_t>(y, x) > 0 && m.at<uint8_t>(y, x) < 255;
  EXPECT_GT(intermediate, 50) << "edges are anti-aliased";
  EXPECT_EQ(m.at<uint8_t>(128, 96), 0);
}

TEST(Encode, GrayPngIsTheSmallestOverZlibStrategies) {
  const LayoutImage img = sampleLayout();
  for (int size : {64, 256}) {
    auto png = encodeGray(img, opts(size, size));
    ASSERT_TRUE(png.ok());
    const cv::Mat m = decode(*png);
    for (int strategy : {cv::IMWRITE_PNG_STRATEGY_DEFAULT, cv::IMWRITE_PNG_STRATEGY_FILTERED,
                         cv::IMWRITE_PNG_STRATEGY_RLE, cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY}) {
      std::vector<uint8_t> other;
      ASSERT_TRUE(cv::imencode(
          ".png", m, other, {cv::IMWRITE_PNG_COMPRESSION, 9, cv::IMWRITE_PNG_STRATEGY, strategy}));
      EXPECT_LE(png->size(), other.size()) << "strategy " << strategy << " at " << size;
    }
  }
}

TEST(Encode, TransparentBackgroundHasZeroAlphaOutsideTheModel) {
  const LayoutImage img = sampleLayout();
  for (bool gray : {false, true}) {
    auto png = gray ? encodeGray(img, opts(256, 256, Background::kTransparent))
                    : encodePng(img, opts(256, 256, Background::kTransparent));
    ASSERT_TRUE(png.ok());
    const cv::Mat m = decode(*png);
    ASSERT_EQ(m.type(), CV_8UC4);
    ASSERT_EQ(m.cols, 256);
    ASSERT_EQ(m.rows, 256);
    // Model footprint in the output: x in [32, 224), y in [32 + 48, 32 + 144) for the body.
    for (int y = 0; y < 256; ++y)
      for (int x = 0; x < 256; ++x) {
        const bool outside = y < 32 + 36 || y >= 32 + 156 || x < 28 || x >= 228;
        if (outside) {
          ASSERT_EQ(m.at<cv::Vec4b>(y, x)[3], 0) << x << "," << y;
        }
      }
    const cv::Vec4b centre = m.at<cv::Vec4b>(128, 96);
    EXPECT_EQ(centre[3], 255);
    EXPECT_EQ(centre[0], 0);
    const cv::Vec4b panel = m.at<cv::Vec4b>(32 + 80, 180);  // white panel, layout (562, 250)
    EXPECT_EQ(panel[3], 255);
    EXPECT_EQ(panel[0], 255);
    if (!gray) {
      for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) {
          const cv::Vec4b v = m.at<cv::Vec4b>(y, x);
          ASSERT_TRUE(v[3] == 0 || v[3] == 255);
          ASSERT_TRUE(v[0] == 0 || v[0] == 255);
        }
    }
  }
}

TEST(Encode, InvertSwapsInkButNotBackground) {
  const LayoutImage img = sampleLayout();
  for (bool gray : {false, true}) {
    auto normal = gray ? encodeGray(img, opts(256, 256)) : encodePng(img, opts(256, 256));
    auto inverted = gray ? encodeGray(img, opts(256, 256, Background::kWhite, true))
                         : encodePng(img, opts(256, 256, Background::kWhite, true));
    ASSERT_TRUE(normal.ok() && inverted.ok());
    const cv::Mat a = decode(*normal), b = decode(*inverted);
    EXPECT_EQ(a.at<uint8_t>(128, 96), 0);
    EXPECT_EQ(b.at<uint8_t>(128, 96), 255);
    EXPECT_EQ(a.at<uint8_t>(32 + 80, 180), 255);
    EXPECT_EQ(b.at<uint8_t>(32 + 80, 180), 0);
    EXPECT_EQ(a.at<uint8_t>(5, 5), 255);
    EXPECT_EQ(b.at<uint8_t>(5, 5), 255);
  }
  auto t = encodePng(img, opts(256, 256, Background::kTransparent, true));
  ASSERT_TRUE(t.ok());
  const cv::Mat m = decode(*t);
  EXPECT_EQ(m.at<cv::Vec4b>(128, 96)[0], 255);
  EXPECT_EQ(m.at<cv::Vec4b>(128, 96)[3], 255);
  EXPECT_EQ(m.at<cv::Vec4b>(5, 5)[3], 0);
}

void expectBboxMatches(const Bbox& svg, const Bbox& layout, const LayoutImage& img, int w, int h) {
  const FitRect f = fitLayout(img.width, img.height, w, h);
  const double sx = static_cast<double>(f.width) / img.width,
               sy = static_cast<double>(f.height) / img.height;
  // 2% of the box, but never below the 0.01 rounding of the coordinates (1-px boxes).
  const double tx = std::max(0.02 * w, 0.05), ty = std::max(0.02 * h, 0.05);
  EXPECT_NEAR(svg.x0, f.x + layout.x0 * sx, tx);
  EXPECT_NEAR(svg.x1, f.x + layout.x1 * sx, tx);
  EXPECT_NEAR(svg.y0, f.y + layout.y0 * sy, ty);
  EXPECT_NEAR(svg.y1, f.y + layout.y1 * sy, ty);
}

TEST(Encode, SvgHasRequestedBoxAndPathMatchingInk) {
  const LayoutImage img = sampleLayout();
  const Bbox ink = pixelBbox(img, kPixBlack);
  for (const auto& s : kSizes) {
    SvgStats stats;
    auto svg = encodeSvg(img, opts(s[0], s[1]), &stats);
    ASSERT_TRUE(svg.ok());
    const ParsedSvg p = parseSvg(*svg);
    EXPECT_EQ(p.width, s[0]);
    EXPECT_EQ(p.height, s[1]);
    EXPECT_EQ(p.view_box, "0 0 " + std::to_string(s[0]) + " " + std::to_string(s[1]));
    EXPECT_TRUE(p.has_rect);
    ASSERT_EQ(p.fills.size(), 1u);
    EXPECT_EQ(p.fills[0], "");
    EXPECT_GE(p.subpaths, 3u) << "outer body, halo ring hole, disk, panel, bar";
    EXPECT_EQ(stats.paths, p.subpaths);
    EXPECT_GT(stats.anchors, 8u);
    expectBboxMatches(p.bboxes[0], ink, img, s[0], s[1]);
  }
  test::writeFileBytes(test::outputDir("realise") / "sample_256.svg", [&] {
    auto svg = *encodeSvg(img, opts(256, 256));
    return std::vector<uint8_t>(svg.begin(), svg.end());
  }());
}

TEST(Encode, SvgRendersLikeTheBilevelPng) {
  const LayoutImage img = sampleLayout();
  for (int size : {256, 1024}) {
    auto svg = encodeSvg(img, opts(size, size));
    auto png = encodePng(img, opts(size, size));
    ASSERT_TRUE(svg.ok() && png.ok());
    const ParsedSvg p = parseSvg(*svg);
    ASSERT_EQ(p.polygons.size(), 1u);
    const cv::Mat drawn = rasterisePath(p, 0);
    cv::Mat ink, inter, uni, diff;
    cv::compare(decode(*png), cv::Scalar(0), ink, cv::CMP_EQ);
    cv::bitwise_and(drawn, ink, inter);
    cv::bitwise_or(drawn, ink, uni);
    cv::bitwise_xor(drawn, ink, diff);
    const double iou = static_cast<double>(cv::countNonZero(inter)) / cv::countNonZero(uni);
    EXPECT_GT(iou, 0.97) << size;
    if (size == 256) {
      cv::Mat view;
      cv::bitwise_not(drawn, view);
      cv::imwrite((test::outputDir("realise") / "sample_svg_rendered_256.png").string(), view);
      cv::imwrite((test::outputDir("realise") / "sample_svg_xor_256.png").string(), diff);
    }
  }
}

TEST(Encode, SvgInvertTracesWhiteAndTransparentAddsSilhouette) {
  const LayoutImage img = sampleLayout();
  auto inv = encodeSvg(img, opts(512, 512, Background::kWhite, true));
  ASSERT_TRUE(inv.ok());
  const ParsedSvg pi = parseSvg(*inv);
  ASSERT_EQ(pi.bboxes.size(), 1u);
  expectBboxMatches(pi.bboxes[0], pixelBbox(img, kPixWhite), img, 512, 512);

  auto tr = encodeSvg(img, opts(512, 512, Background::kTransparent));
  ASSERT_TRUE(tr.ok());
  const ParsedSvg pt = parseSvg(*tr);
  EXPECT_FALSE(pt.has_rect);
  ASSERT_EQ(pt.fills.size(), 2u);
  EXPECT_EQ(pt.fills[0], "#fff");
  EXPECT_EQ(pt.fills[1], "");
  Bbox fg;
  for (uint8_t v : {kPixBlack, kPixWhite}) {
    const Bbox b = pixelBbox(img, v);
    fg.extend(b.x0, b.y0);
    fg.extend(b.x1, b.y1);
  }
  expectBboxMatches(pt.bboxes[0], fg, img, 512, 512);
  expectBboxMatches(pt.bboxes[1], pixelBbox(img, kPixBlack), img, 512, 512);
}

TEST(Encode, SvgDropsSpecksBelowTurdsize) {
  EXPECT_EQ(potraceParams(5, 1).turdsize, 6);
  EXPECT_EQ(potraceParams(35, 1).turdsize, 306);
  EXPECT_DOUBLE_EQ(potraceParams(5, 1).opttolerance, 0.2);
  EXPECT_DOUBLE_EQ(potraceParams(5, 0.04).opttolerance, 1.25);
  LayoutImage img;
  img.width = img.height = 100;
  img.pixels.assign(100 * 100, kPixWhite);
  auto set = [&](int x0, int y0, int x1, int y1) {
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) img.pixels[y * 100 + x] = kPixBlack;
  };
  set(10, 10, 12, 12);  // 4 px speck
  set(40, 40, 70, 70);  // 30 x 30 square
  SvgStats stats;
  EncodeOptions o = opts(100, 100);
  ASSERT_TRUE(encodeSvg(img, o, &stats).ok());
  EXPECT_EQ(stats.paths, 1u);
  o.width_px = 1;  // turdsize 2: the speck survives
  ASSERT_TRUE(encodeSvg(img, o, &stats).ok());
  EXPECT_EQ(stats.paths, 2u);
  // An all-white layout has no black path at all.
  img.pixels.assign(100 * 100, kPixWhite);
  auto svg = encodeSvg(img, opts(100, 100), &stats);
  ASSERT_TRUE(svg.ok());
  EXPECT_EQ(stats.paths, 0u);
  EXPECT_EQ(svg->find("<path"), std::string::npos);
}

TEST(Encode, SampleSizesPerFormat) {
  const LayoutImage img = sampleLayout();
  for (int s : {64, 256, 1024}) {
    SvgStats stats;
    const size_t png = encodePng(img, opts(s, s))->size();
    const size_t gray = encodeGray(img, opts(s, s))->size();
    const size_t svg = encodeSvg(img, opts(s, s), &stats)->size();
    const size_t png_t = encodePng(img, opts(s, s, Background::kTransparent))->size();
    const size_t gray_t = encodeGray(img, opts(s, s, Background::kTransparent))->size();
    std::cout << "[ sizes    ] " << s << "px: png " << png << " B, gray " << gray << " B, svg "
              << svg << " B (" << stats.anchors << " anchors), transparent png " << png_t
              << " B, gray " << gray_t << " B\n";
    EXPECT_LT(png, gray + 1) << "bilevel is never larger than grey";
  }
}


// D-encode-6: with alphamax 1.2 a square keeps its four corners and a disk gets none.
TEST(Encode, SvgKeepsSquareCornersAndAddsNoneToDisks) {
  auto layoutOf = [](auto inside) {
    LayoutImage img;
    img.width = img.height = 400;
    img.pixels.assign(400 * 400, kPixBackground);
    for (int y = 0; y < 400; ++y)
      for (int x = 0; x < 400; ++x)
        if (inside(x + 0.5, y + 0.5)) img.pixels[static_cast<size_t>(y) * 400 + x] = kPixBlack;
    return img;
  };
  auto anchorsOf = [](const LayoutImage& img) {
    SvgStats stats;
    EncodeOptions o = opts(200, 200);
    o.width_px = 4;
    EXPECT_TRUE(encodeSvg(img, o, &stats).ok());
    return stats.anchors;
  };
  // An axis-aligned square: four corner segments, 2 anchors each.
  EXPECT_EQ(anchorsOf(layoutOf([](double x, double y) { return x > 100 && x < 300 && y > 100 && y < 300; })), 8u);
  // A disk: smooth, a handful of Bezier segments and no corner.
  EXPECT_LE(anchorsOf(layoutOf([](double x, double y) { return std::hypot(x - 200, y - 200) < 120; })), 8u);
}

}  // namespace
}  // namespace bwthumb::engine
