// SPDX-License-Identifier: GPL-3.0-or-later
// Scale-aware line drawing of an exoskeleton network (issue #16 items 5-6): curve visibility by
// Embree occlusion rays, silhouette from a primary-ray mask, anti-aliased raster with OpenCV
// imgproc at a supersampling factor, SVG text, PNG through png_io.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <string>

#include "bwthumb/styles/exo/draw.h"
#include "core/png_io.h"

namespace bwthumb::engine::exo {
namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

using P2 = std::array<double, 2>;

struct Widths {
  double silhouette, perceptual, normal;
};

// D-exo-9: widths grow with the square root of the output size, with floors that keep 64 px lines
// visible after downsampling.
Widths widthsFor(int width, int height, double scale) {
  const double s = std::sqrt(std::min(width, height) / 256.0);
  return {scale * std::max(1.6, 2.6 * s), scale * std::max(1.2, 1.8 * s), scale * std::max(0.9, 1.2 * s)};
}

// The sub-curve of b over [u0, u1] (de Casteljau).
Bezier subCurve(const Bezier& b, double u0, double u1) {
  auto split = [](const Bezier& c, double t, Bezier* left, Bezier* right) {
    const Vec3 a = c.p[0] + (c.p[1] - c.p[0]) * t, bb = c.p[1] + (c.p[2] - c.p[1]) * t,
               cc = c.p[2] + (c.p[3] - c.p[2]) * t;
    const Vec3 d = a + (bb - a) * t, e = bb + (cc - bb) * t;
    const Vec3 f = d + (e - d) * t;
    if (left) left->p = {c.p[0], a, d, f};
    if (right) right->p = {f, e, cc, c.p[3]};
  };
  Bezier right, mid;
  split(b, u0, nullptr, &right);
  if (u0 >= 1) return right;
  split(right, std::clamp((u1 - u0) / (1 - u0), 0.0, 1.0), &mid, nullptr);
  return mid;
}

bool project(const Camera& camera, const Vec3& p, P2* out) {
  double x, y;
  if (!camera.project(p, &x, &y)) return false;
  *out = {x, y};
  return true;
}

struct Sample {
  double arc = 0;  // arclength along the chain, normalised units
  bool visible = false;
};

}  // namespace

namespace {

// The format-independent part of a drawing (visibility, pieces, silhouette), shared by the outputs
// of one request with the same camera and drawing options (renderRequest).
struct Layout {
  Drawing drawing;  // no bytes yet
  cv::Mat mask;     // primary-ray hit mask with a free border pixel (empty without silhouette)
  Widths widths{};
};

Result<Layout> layoutDrawing(const Network& network, const Model& model, const RayScene& scene,
                             const Camera& camera, const DrawOptions& options, const Deadline& deadline) {
  if (camera.width <= 0 || camera.height <= 0)
    return makeError(ErrorCode::kInvalidParameter, "the output size must be positive");
  if (camera.width > kMaxRenderSide || camera.height > kMaxRenderSide)
    return makeError(ErrorCode::kTooManyPixels, "the output is too large");
  if (options.format == Format::kGlb)
    return makeError(ErrorCode::kInvalidParameter, "format glb is not available for the exoskeleton style");
  Layout layout;
  Drawing& drawing = layout.drawing;
  drawing.format = options.format;
  drawing.width = camera.width;
  drawing.height = camera.height;
  layout.widths = widthsFor(camera.width, camera.height, options.line_scale);
  const Widths& widths = layout.widths;
  const double min_feature = options.min_feature > 0 ? options.min_feature : 4.0;
  const int short_side = std::min(camera.width, camera.height);
  const uint32_t budget = options.max_curves > 0 ? options.max_curves
                                                 : static_cast<uint32_t>(std::max(12, short_side / 3));
  // Pixel size in normalised units at the model centre, for sample spacing and the ray offset.
  P2 c0, c1;
  double pixel = 2.0 / short_side;
  if (project(camera, {0, 0, 0}, &c0) && project(camera, camera.right * 0.1, &c1)) {
    const double px = std::hypot(c1[0] - c0[0], c1[1] - c0[1]);
    if (px > 0) pixel = 0.1 / px;
  }
  const float offset = static_cast<float>(std::max(1e-3 * network.diagonal, 0.75 * pixel));

  // 1. Visibility of each curve's polyline samples (spacing <= 1 output pixel, <= 32 per edge).
  auto t0 = Clock::now();
  struct Candidate {
    uint32_t curve;
    double importance;
    double visible_px;
    std::vector<Sample> samples;
    std::vector<double> vertex_arc;
  };
  std::vector<Candidate> candidates;
  auto visible = [&](const Vec3& p) {
    Ray ray;
    if (camera.projection == Projection::kPerspective) {
      const Vec3 d = p - camera.eye;
      const double len = length(d);
      if (len <= 0) return false;
      ray = Ray{Vec3f::from(camera.eye), Vec3f::from(d / len), 0.0f, static_cast<float>(len) - offset};
    } else {
      const double depth = camera.depth(p);
      ray = Ray{Vec3f::from(p - camera.forward * depth), Vec3f::from(camera.forward), 0.0f,
                static_cast<float>(depth) - offset};
    }
    if (ray.t_far <= 0) return true;
    return !scene.occluded(ray);
  };
  for (uint32_t ci = 0; ci < network.curves.size(); ++ci) {
    if ((ci & 63) == 0 && deadline.expired())
      return makeError(ErrorCode::kDeadlineExceeded, "the job took too long");
    const Curve& curve = network.curves[ci];
    Candidate cand{ci, 0, 0, {}, {}};
    cand.vertex_arc.push_back(0);
    double visible_px = 0;
    P2 prev_px{};
    bool prev_ok = false, prev_vis = false;
    for (size_t i = 0; i + 1 < curve.vertices.size(); ++i) {
      const Vec3 a = model.vertices[curve.vertices[i]].toDouble(), b = model.vertices[curve.vertices[i + 1]].toDouble();
      const double len = length(b - a);
      P2 pa, pb;
      int steps = 1;
      if (project(camera, a, &pa) && project(camera, b, &pb))
        steps = std::clamp(static_cast<int>(std::ceil(std::hypot(pb[0] - pa[0], pb[1] - pa[1]))), 1, 32);
      for (int s = (i == 0 ? 0 : 1); s <= steps; ++s) {
        const double f = static_cast<double>(s) / steps;
        const Vec3 p = a + (b - a) * f;
        const bool vis = visible(p);
        cand.samples.push_back({cand.vertex_arc.back() + len * f, vis});
        P2 q{};
        const bool ok = project(camera, p, &q);
        if (ok && prev_ok && vis && prev_vis) visible_px += std::hypot(q[0] - prev_px[0], q[1] - prev_px[1]);
        prev_px = q;
        prev_ok = ok;
        prev_vis = vis;
      }
      cand.vertex_arc.push_back(cand.vertex_arc.back() + len);
    }
    // Isolated flips (one sample) are noise of grazing rays.
    for (size_t i = 1; i + 1 < cand.samples.size(); ++i)
      if (cand.samples[i - 1].visible == cand.samples[i + 1].visible)
        cand.samples[i].visible = cand.samples[i - 1].visible;
    cand.visible_px = visible_px;
    const bool perceptual = curve.type == CurveType::kPerceptual;
    cand.importance = visible_px * (perceptual ? 2.0 : 1.0) * (0.5 + curve.sharpness);
    if (visible_px >= 1.5 * min_feature || (options.hidden == Hidden::kDashed && curve.length / pixel >= 1.5 * min_feature))
      candidates.push_back(std::move(cand));
  }
  drawing.curves_considered = static_cast<uint32_t>(candidates.size());
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.importance > b.importance; });
  if (candidates.size() > budget && options.part_decay < 1) {
    // Diminishing returns per part (D-exo-9): each curve already kept on one of a candidate's parts
    // scales its importance by part_decay. Lazy greedy: scores only fall, so a candidate whose
    // rescored value still leads is the best.
    auto partsOf = [&](const Candidate& c) {
      std::array<uint32_t, 2> parts{kNone, kNone};
      const Curve& curve = network.curves[c.curve];
      for (int k = 0; k < 2; ++k)
        if (curve.patches[static_cast<size_t>(k)] != kNone && curve.patches[static_cast<size_t>(k)] < network.patches.size())
          parts[static_cast<size_t>(k)] = network.patches[curve.patches[static_cast<size_t>(k)]].part;
      return parts;
    };
    std::vector<uint32_t> kept_on(network.parts.size(), 0);
    auto score = [&](const Candidate& c) {
      uint32_t n = 0;
      for (uint32_t part : partsOf(c))
        if (part != kNone && part < kept_on.size()) n = std::max(n, kept_on[part]);
      return c.importance * std::pow(options.part_decay, n);
    };
    using Entry = std::pair<double, uint32_t>;  // (score, candidate index); ties: lower index first
    auto worse = [](const Entry& a, const Entry& b) { return a.first < b.first || (a.first == b.first && a.second > b.second); };
    std::vector<Entry> heap;
    for (uint32_t i = 0; i < candidates.size(); ++i) heap.push_back({candidates[i].importance, i});
    std::make_heap(heap.begin(), heap.end(), worse);
    std::vector<Candidate> kept;
    while (kept.size() < budget && !heap.empty()) {
      std::pop_heap(heap.begin(), heap.end(), worse);
      Entry e = heap.back();
      heap.pop_back();
      const double now = score(candidates[e.second]);
      if (now < e.first && !heap.empty() && now < heap.front().first) {
        heap.push_back({now, e.second});
        std::push_heap(heap.begin(), heap.end(), worse);
        continue;
      }
      for (uint32_t part : partsOf(candidates[e.second]))
        if (part != kNone && part < kept_on.size()) ++kept_on[part];
      kept.push_back(std::move(candidates[e.second]));
    }
    candidates = std::move(kept);
  }
  if (candidates.size() > budget) candidates.resize(budget);
  drawing.timings.push_back({"visibility", msSince(t0)});

  // 2. Visible and hidden runs mapped onto the Bézier pieces (chord-length parameters).
  t0 = Clock::now();
  for (const Candidate& cand : candidates) {
    const Curve& curve = network.curves[cand.curve];
    DrawnCurve drawn;
    drawn.curve = cand.curve;
    drawn.type = curve.type;
    drawn.width_px = curve.type == CurveType::kPerceptual ? widths.perceptual : widths.normal;
    size_t nvis = 0;
    for (const auto& s : cand.samples) nvis += s.visible;
    drawn.visible_share = cand.samples.empty() ? 0 : static_cast<double>(nvis) / static_cast<double>(cand.samples.size());
    size_t i = 0;
    while (i < cand.samples.size()) {
      size_t j = i;
      while (j + 1 < cand.samples.size() && cand.samples[j + 1].visible == cand.samples[i].visible) ++j;
      const bool vis = cand.samples[i].visible;
      // The run spans [arc_i - half gap, arc_j + half gap] so that visible and hidden runs meet.
      const double lo = i == 0 ? 0.0 : 0.5 * (cand.samples[i - 1].arc + cand.samples[i].arc);
      const double hi = j + 1 == cand.samples.size() ? cand.samples[j].arc : 0.5 * (cand.samples[j].arc + cand.samples[j + 1].arc);
      if ((vis || options.hidden == Hidden::kDashed) && hi > lo) {
        DrawnPiece piece;
        piece.visible = vis;
        for (const BezierPiece& bp : curve.beziers) {
          const double a0 = cand.vertex_arc[bp.first_sample], a1 = cand.vertex_arc[bp.last_sample];
          if (a1 <= lo || a0 >= hi || a1 <= a0) continue;
          const double u0 = std::clamp((lo - a0) / (a1 - a0), 0.0, 1.0), u1 = std::clamp((hi - a0) / (a1 - a0), 0.0, 1.0);
          if (u1 <= u0) continue;
          const Bezier sub = subCurve(bp.curve, u0, u1);
          Cubic2 c;
          bool ok = true;
          for (int k = 0; k < 4; ++k) ok = ok && project(camera, sub.p[static_cast<size_t>(k)], &c.p[static_cast<size_t>(k)]);
          if (ok) piece.cubics.push_back(c);
        }
        if (!piece.cubics.empty()) drawn.pieces.push_back(std::move(piece));
      }
      i = j + 1;
    }
    if (!drawn.pieces.empty()) drawing.curves.push_back(std::move(drawn));
  }
  drawing.timings.push_back({"pieces", msSince(t0)});

  // 3. Silhouette: primary-ray mask at a supersampling factor, outer and hole contours.
  t0 = Clock::now();
  const int mask_ss = std::clamp(512 / std::max(1, short_side), 1, 4);
  cv::Mat& mask = layout.mask;
  if (options.silhouette || options.format == Format::kGray) {
    const int mw = camera.width * mask_ss, mh = camera.height * mask_ss;
    mask = cv::Mat::zeros(mh + 2, mw + 2, CV_8UC1);  // one free pixel around for the contours
    std::vector<Ray> rays(static_cast<size_t>(mw));
    std::vector<RayHit> hits(rays.size());
    for (int y = 0; y < mh; ++y) {
      if ((y & 31) == 0 && deadline.expired())
        return makeError(ErrorCode::kDeadlineExceeded, "the job took too long");
      for (int x = 0; x < mw; ++x) {
        Vec3 o, d;
        camera.ray((x + 0.5) / mask_ss, (y + 0.5) / mask_ss, &o, &d);
        rays[static_cast<size_t>(x)] = Ray{Vec3f::from(o), Vec3f::from(d)};
      }
      scene.intersect(rays, hits);
      auto* row = mask.ptr<uint8_t>(y + 1);
      for (int x = 0; x < mw; ++x) row[x + 1] = hits[static_cast<size_t>(x)].hit() ? 255 : 0;
    }
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(mask, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);
    for (const auto& contour : contours) {
      if (contour.size() < 3) continue;
      std::vector<cv::Point> simple;
      cv::approxPolyDP(contour, simple, 0.5, true);
      std::vector<P2> outline;
      for (const auto& p : simple)
        outline.push_back({(p.x - 1 + 0.5) / mask_ss, (p.y - 1 + 0.5) / mask_ss});
      double area = 0;
      for (size_t k = 0; k < outline.size(); ++k) {
        const P2& a = outline[k];
        const P2& b = outline[(k + 1) % outline.size()];
        area += a[0] * b[1] - a[1] * b[0];
      }
      if (std::abs(area) * 0.5 < 1.0) continue;  // under one output pixel
      drawing.silhouette.push_back(std::move(outline));
    }
    drawing.silhouette_width_px = widths.silhouette;
  }
  drawing.timings.push_back({"silhouette", msSince(t0)});

  return layout;
}

// 4. Bytes of `options.format` from a layout.
Status encodeDrawing(Layout& layout, const Camera& camera, const DrawOptions& options) {
  Drawing& drawing = layout.drawing;
  drawing.format = options.format;
  const Widths& widths = layout.widths;
  const cv::Mat& mask = layout.mask;
  const auto t0 = Clock::now();
  if (options.format == Format::kSvg) {
    std::string svg;
    char buf[160];
    auto num = [&](double v) {
      std::snprintf(buf, sizeof buf, "%.2f", v);
      std::string s = buf;
      while (!s.empty() && s.back() == '0') s.pop_back();
      if (!s.empty() && s.back() == '.') s.pop_back();
      return s == "-0" ? std::string("0") : s;
    };
    std::snprintf(buf, sizeof buf,
                  "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\">\n",
                  camera.width, camera.height, camera.width, camera.height);
    svg += buf;
    svg += "<rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>\n";
    svg += "<g fill=\"none\" stroke=\"#000\" stroke-linecap=\"round\" stroke-linejoin=\"round\">\n";
    if (options.silhouette && !drawing.silhouette.empty()) {
      svg += "<g id=\"silhouette\" stroke-width=\"" + num(widths.silhouette) + "\">\n";
      for (const auto& outline : drawing.silhouette) {
        std::string d = "M" + num(outline[0][0]) + " " + num(outline[0][1]);
        for (size_t k = 1; k < outline.size(); ++k) d += "L" + num(outline[k][0]) + " " + num(outline[k][1]);
        svg += "<path d=\"" + d + "Z\"/>\n";
      }
      svg += "</g>\n";
    }
    for (int group = 0; group < 2; ++group) {
      const CurveType type = group == 0 ? CurveType::kPerceptual : CurveType::kNormalBased;
      svg += std::string("<g id=\"") + (group == 0 ? "perceptual" : "normal-based") + "\" stroke-width=\"" +
             num(group == 0 ? widths.perceptual : widths.normal) + "\">\n";
      for (int pass = 0; pass < 2; ++pass) {  // visible pieces, then hidden (dashed) ones
        for (const DrawnCurve& c : drawing.curves) {
          if (c.type != type) continue;
          std::string d;
          for (const DrawnPiece& piece : c.pieces) {
            if (piece.visible != (pass == 0)) continue;
            d += "M" + num(piece.cubics[0].p[0][0]) + " " + num(piece.cubics[0].p[0][1]);
            for (const Cubic2& cu : piece.cubics)
              d += "C" + num(cu.p[1][0]) + " " + num(cu.p[1][1]) + " " + num(cu.p[2][0]) + " " +
                   num(cu.p[2][1]) + " " + num(cu.p[3][0]) + " " + num(cu.p[3][1]);
          }
          if (d.empty()) continue;
          if (pass == 0) svg += "<path d=\"" + d + "\"/>\n";
          else
            svg += "<path class=\"hidden\" stroke-width=\"" + num(0.6 * c.width_px) + "\" stroke-dasharray=\"" +
                   num(3 * c.width_px) + " " + num(2 * c.width_px) + "\" d=\"" + d + "\"/>\n";
        }
      }
      svg += "</g>\n";
    }
    svg += "</g>\n</svg>\n";
    drawing.bytes.assign(svg.begin(), svg.end());
  } else if (options.format == Format::kPng || options.format == Format::kGray) {
    // Supersampled raster, then an area-averaging downsample: anti-aliasing and fractional widths.
    const int ss = std::clamp(8192 / std::max(camera.width, camera.height), 1, 4);
    cv::Mat canvas(camera.height * ss, camera.width * ss, CV_8UC1, cv::Scalar(255));
    constexpr int kShift = 4;
    const double fix = ss * (1 << kShift);
    auto pt = [&](const P2& p) {
      return cv::Point(static_cast<int>(std::lround(p[0] * fix)), static_cast<int>(std::lround(p[1] * fix)));
    };
    if (options.format == Format::kGray && !mask.empty()) {
      cv::Mat inner = mask(cv::Rect(1, 1, mask.cols - 2, mask.rows - 2));
      cv::Mat big;
      cv::resize(inner, big, canvas.size(), 0, 0, cv::INTER_LINEAR);
      canvas.setTo(cv::Scalar(228), big > 127);
    }
    auto thickness = [&](double w) { return std::max(1, static_cast<int>(std::lround(w * ss))); };
    if (options.silhouette)
      for (const auto& outline : drawing.silhouette) {
        std::vector<cv::Point> poly;
        for (const P2& p : outline) poly.push_back(pt(p));
        cv::polylines(canvas, std::vector<std::vector<cv::Point>>{poly}, true, cv::Scalar(0),
                      thickness(widths.silhouette), cv::LINE_AA, kShift);
      }
    auto flatten = [&](const Cubic2& c, std::vector<P2>* out) {
      const double len = std::hypot(c.p[1][0] - c.p[0][0], c.p[1][1] - c.p[0][1]) +
                         std::hypot(c.p[2][0] - c.p[1][0], c.p[2][1] - c.p[1][1]) +
                         std::hypot(c.p[3][0] - c.p[2][0], c.p[3][1] - c.p[2][1]);
      const int n = std::clamp(static_cast<int>(len / 1.5), 1, 256);
      for (int k = out->empty() ? 0 : 1; k <= n; ++k) {
        const double t = static_cast<double>(k) / n, s = 1 - t;
        const double b0 = s * s * s, b1 = 3 * s * s * t, b2 = 3 * s * t * t, b3 = t * t * t;
        out->push_back({b0 * c.p[0][0] + b1 * c.p[1][0] + b2 * c.p[2][0] + b3 * c.p[3][0],
                        b0 * c.p[0][1] + b1 * c.p[1][1] + b2 * c.p[2][1] + b3 * c.p[3][1]});
      }
    };
    for (int pass = 1; pass >= 0; --pass)  // hidden (dashed) first, visible on top
      for (const DrawnCurve& c : drawing.curves)
        for (const DrawnPiece& piece : c.pieces) {
          if (piece.visible != (pass == 0)) continue;
          std::vector<P2> line;
          for (const Cubic2& cu : piece.cubics) flatten(cu, &line);
          if (piece.visible) {
            std::vector<cv::Point> poly;
            for (const P2& p : line) poly.push_back(pt(p));
            cv::polylines(canvas, std::vector<std::vector<cv::Point>>{poly}, false, cv::Scalar(0),
                          thickness(c.width_px), cv::LINE_AA, kShift);
          } else {
            // Dashes of 3 w, gaps of 2 w, in mid grey and at 0.6 w.
            const double dash = 3 * c.width_px, gap = 2 * c.width_px;
            double along = 0;
            for (size_t k = 1; k < line.size(); ++k) {
              const double seg = std::hypot(line[k][0] - line[k - 1][0], line[k][1] - line[k - 1][1]);
              if (std::fmod(along, dash + gap) < dash)
                cv::line(canvas, pt(line[k - 1]), pt(line[k]), cv::Scalar(96), thickness(0.6 * c.width_px),
                         cv::LINE_AA, kShift);
              along += seg;
            }
          }
        }
    cv::Mat out;
    if (ss > 1) cv::resize(canvas, out, cv::Size(camera.width, camera.height), 0, 0, cv::INTER_AREA);
    else out = canvas;
    if (!encodePngMat(out, 6, kPngDefault, false, &drawing.bytes))
      return makeError(ErrorCode::kInternal, "internal encoding error", "exo: PNG encoding failed");
  }
  drawing.timings.push_back({"encode", msSince(t0)});
  return Ok{};
}

bool sameCamera(const Camera& a, const Camera& b) {
  return a.projection == b.projection && a.eye == b.eye && a.forward == b.forward && a.right == b.right &&
         a.up == b.up && a.x0 == b.x0 && a.x1 == b.x1 && a.y0 == b.y0 && a.y1 == b.y1 && a.width == b.width &&
         a.height == b.height;
}

// Outputs that may share a layout: everything but the format, and a mask when the format needs one.
bool sameLayout(const Camera& a, const DrawOptions& da, const Camera& b, const DrawOptions& db) {
  const bool mask_a = da.silhouette || da.format == Format::kGray, mask_b = db.silhouette || db.format == Format::kGray;
  return sameCamera(a, b) && da.hidden == db.hidden && da.silhouette == db.silhouette && da.part_decay == db.part_decay &&
         da.min_feature == db.min_feature && da.max_curves == db.max_curves && da.line_scale == db.line_scale &&
         (mask_a || !mask_b);
}

}  // namespace

Result<Drawing> drawNetwork(const Network& network, const Model& model, const RayScene& scene,
                            const Camera& camera, const DrawOptions& options,
                            const Deadline& deadline) {
  auto layout = layoutDrawing(network, model, scene, camera, options, deadline);
  if (!layout) return std::move(layout).error();
  if (auto ok = encodeDrawing(*layout, camera, options); !ok) return std::move(ok).error();
  return std::move(layout->drawing);
}

Result<Drawing> drawRequest(const Network& network, const Model& model, const RayScene& scene,
                            const OutputRequest& request, const Deadline& deadline) {
  auto camera = makeCamera(request.view, model, request.width, request.height);
  if (!camera) return std::move(camera).error();
  DrawOptions options = request.draw;
  options.format = request.format;
  return drawNetwork(network, model, scene, *camera, options, deadline);
}

Result<Rendered> renderRequest(const Model& model, const ShapeGraph& shapes,
                               const std::vector<SharpEdge>& sharp_edges, const RayScene& scene,
                               const Request& request, const Deadline& deadline) {
  auto network = buildNetwork(model, shapes, sharp_edges, scene, request.network, deadline);
  if (!network) return std::move(network).error();
  Rendered rendered;
  rendered.network = std::make_shared<const Network>(std::move(network).value());
  struct CachedLayout {
    Camera camera;
    DrawOptions options;
    std::shared_ptr<const Layout> layout;
  };
  std::vector<CachedLayout> layouts;
  for (const OutputRequest& o : request.outputs) {
    if (o.format == Format::kGlb) {
      Output out;
      out.request = o;
      out.drawing.format = Format::kGlb;
      out.drawing.width = o.width;
      out.drawing.height = o.height;
      if (!rendered.simplified) {
        auto t0 = Clock::now();
        auto mesh = simplifyNetwork(*rendered.network, model, request.simplify, deadline);
        if (!mesh) return std::move(mesh).error();
        rendered.simplified = std::make_shared<const SimplifiedMesh>(std::move(mesh).value());
        out.drawing.timings.push_back({"simplify", msSince(t0)});
        if (request.simplify.compare) {
          auto report = compareSimplification(model, *rendered.simplified, request.simplify);
          out.drawing.timings.insert(out.drawing.timings.end(), report.timings.begin(), report.timings.end());
          rendered.simplify_report = std::make_shared<const SimplifyReport>(std::move(report));
        }
      }
      auto t0 = Clock::now();
      auto glb = writeSimplifiedGlb(*rendered.simplified, model, rendered.simplify_report.get());
      if (!glb) return std::move(glb).error();
      out.bytes = std::move(glb).value();
      out.drawing.timings.push_back({"glb", msSince(t0)});
      rendered.outputs.push_back(std::move(out));
      continue;
    }
    // One layout per camera and drawing options: png, svg, gray and json of a size share it.
    auto camera = makeCamera(o.view, model, o.width, o.height);
    if (!camera) return std::move(camera).error();
    DrawOptions options = o.draw;
    options.format = o.format;
    const CachedLayout* cached = nullptr;
    for (const auto& c : layouts)
      if (sameLayout(c.camera, c.options, *camera, options)) cached = &c;
    Layout layout;
    if (cached) {
      layout.drawing = cached->layout->drawing;
      layout.drawing.timings = {{"layout_shared", 0.0}};
      layout.mask = cached->layout->mask;  // shared pixels, read only
      layout.widths = cached->layout->widths;
    } else {
      auto made = layoutDrawing(*rendered.network, model, scene, *camera, options, deadline);
      if (!made) return std::move(made).error();
      layout = std::move(made).value();
      auto keep = std::make_shared<Layout>(layout);
      keep->drawing.timings.clear();
      layouts.push_back({*camera, options, std::move(keep)});
    }
    if (auto ok = encodeDrawing(layout, *camera, options); !ok) return std::move(ok).error();
    Output out;
    out.request = o;
    out.bytes = std::move(layout.drawing.bytes);
    out.drawing = std::move(layout.drawing);
    rendered.outputs.push_back(std::move(out));
  }
  return rendered;
}

}  // namespace bwthumb::engine::exo
