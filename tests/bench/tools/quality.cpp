// SPDX-License-Identifier: GPL-3.0-or-later
// `bwthumb_benchtool quality` and `bwthumb_benchtool montage` (issue #12): picture-quality figures
// of the product's own thumbnails. Definitions (docs/perf/quality.md):
//  - outline: share of the true silhouette's boundary pixels (the foreground of the analysis
//    buffers resampled to the output grid with the encoder's rule: INTER_AREA into the FitRect,
//    >= 50% cover) that have a black output pixel within 1 px (3x3);
//  - not distinct: components covering >= 1% of the foreground (analysis pixels) whose output mask
//    (same rule) has fewer than half of its boundary pixels seeing a colour change across the
//    boundary within 1 px (an inside and an outside pixel of the 3x3 window differ; the
//    background counts as white);
//  - consistency: congruence classes with >= 2 visible members (output mask >= 4 px); by label:
//    every member's majority patch colour agrees; by pixels: the black shares of the members'
//    output masks lie within 0.25 of each other;
//  - clarity residue: output pixels removed by a morphological opening of the black mask and of
//    the white mask (disk of diameter = the stroke width in output px, outside the image white),
//    over the silhouette's output pixels (the digital disk: see openingResidue);
//  - bytes of the 1-bit PNG, halos and lines drawn, engine time (analyse + renderAll).
#include "quality.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "bwthumb/api/model_files.h"
#include "bwthumb/api/params.h"
#include "bwthumb/styles/bw/debug_images.h"
#include "bwthumb/styles/bw/encode.h"
#include "bwthumb/styles/bw/realise.h"
#include "bwthumb/engine.h"

namespace bwthumb::bench {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Output-grid mask (1 = inside) of the analysis pixels for which `inside` holds, by the encoder's
// down-sampling rule (engine::downsampleLayout, 50% threshold).
template <class Pred>
cv::Mat outputMask(const engine::PatchGraph& g, int out_w, int out_h, Pred inside) {
  engine::LayoutImage l;
  l.width = g.width;
  l.height = g.height;
  l.pixels.resize(g.labels.size());
  for (size_t i = 0; i < g.labels.size(); ++i)
    l.pixels[i] = inside(i) ? engine::kPixBlack : engine::kPixBackground;
  const engine::Downsampled d = engine::downsampleLayout(l, out_w, out_h, false);
  cv::Mat m(out_h, out_w, CV_8U);
  for (int y = 0; y < out_h; ++y)
    for (int x = 0; x < out_w; ++x) m.at<uint8_t>(y, x) = d.ink[static_cast<size_t>(y) * out_w + x] >= 128;
  return m;
}

bool at(const cv::Mat& m, int x, int y) {
  return x >= 0 && y >= 0 && x < m.cols && y < m.rows && m.at<uint8_t>(y, x);
}

bool isBoundary(const cv::Mat& m, int x, int y) {
  return at(m, x, y) && (!at(m, x - 1, y) || !at(m, x + 1, y) || !at(m, x, y - 1) || !at(m, x, y + 1));
}

// Share of m's boundary pixels with a colour change across the boundary within 1 px.
double distinctShare(const cv::Mat& m, const cv::Mat& black) {
  uint64_t total = 0, seen = 0;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      if (!isBoundary(m, x, y)) continue;
      ++total;
      bool in[2] = {false, false}, out[2] = {false, false};
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          const bool b = at(black, xx, yy);  // outside the image: white background
          (at(m, xx, yy) ? in : out)[b] = true;
        }
      if ((in[0] && out[1]) || (in[1] && out[0])) ++seen;
    }
  return total ? static_cast<double>(seen) / static_cast<double>(total) : 1.0;
}

// Pixels of `mask` (0/1) removed by an opening with a disk of `diameter`; outside the image the
// mask is `outside` (0/1).
uint64_t openingResidue(const cv::Mat& mask, double diameter, uint8_t outside) {
  if (diameter < 2) return 0;
  const int pad = diameter;
  cv::Mat padded;
  cv::copyMakeBorder(mask, padded, pad, pad, pad, pad, cv::BORDER_CONSTANT, cv::Scalar(outside));
  // The digital disk of that diameter: the pixels of an n x n block (n = floor(diameter)) whose
  // centres lie within diameter / 2 of the block's centre (n = 2: a 2x2 square; 3: 3x3; 5: 5x5
  // without its corners). The opening does not depend on where the anchor is.
  const int n = static_cast<int>(std::floor(diameter));
  const double c = (n - 1) / 2.0;
  cv::Mat disk(n, n, CV_8U);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x)
      disk.at<uint8_t>(y, x) = (x - c) * (x - c) + (y - c) * (y - c) <= diameter * diameter / 4 + 1e-9;
  // Opening = erosion, then dilation by the reflected disk (OpenCV's MORPH_OPEN reuses the same
  // anchor for both, which shifts the result by a pixel for even-sized kernels).
  const int a = n / 2;
  cv::Mat eroded, opened, reflected;
  cv::erode(padded, eroded, disk, cv::Point(a, a), 1, cv::BORDER_CONSTANT, cv::Scalar(outside));
  cv::flip(disk, reflected, -1);
  cv::dilate(eroded, opened, reflected, cv::Point(n - 1 - a, n - 1 - a), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat removed = padded & ~opened;
  return static_cast<uint64_t>(cv::countNonZero(removed(cv::Rect(pad, pad, mask.cols, mask.rows))));
}

void writeBytes(const fs::path& path, const std::vector<uint8_t>& bytes) {
  if (FILE* f = std::fopen(path.c_str(), "wb")) {
    std::fwrite(bytes.data(), 1, bytes.size(), f);
    std::fclose(f);
  }
}

std::string jsonEscape(const std::string& s) {
  std::string o;
  for (unsigned char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (c >= 0x20) o += static_cast<char>(c);
  }
  return o;
}

int qualityOne(const fs::path& path, const std::string& name, const std::vector<int>& sizes,
               const api::KeyValues& extra, const fs::path& out_dir, bool paper) {
  engine::Limits limits;
  auto files = api::readModelFiles(path, limits.max_input_bytes);
  if (!files) return std::fprintf(stderr, "quality: cannot read %s\n", path.c_str()), 1;
  for (int size : sizes) {
    api::KeyValues kv = {{"size", std::to_string(size)}, {"format", "png"}};
    kv.insert(kv.end(), extra.begin(), extra.end());
    // --paper: the paper's path (min_feature 5, no size policy) at the policy's analysis resolution.
    if (paper) kv.push_back({"resolution", std::to_string(api::defaultInternalLongSide(static_cast<uint32_t>(size)))});
    auto params = api::parseRenderParams(kv);
    if (!params) return std::fprintf(stderr, "quality: %s\n", params.error().public_message.c_str()), 2;
    const uint32_t internal = api::internalLongSide(*params);
    engine::AnalysisOptions options = api::analysisOptions(*params);
    options.render.threads = 1;
    options.patches.threads = 1;
    options.render.normals = !out_dir.empty();
    const auto requests = api::outputRequests(*params, internal);
    const auto t0 = Clock::now();
    auto analysis = engine::Engine::analyse(files->input(), options, limits, engine::Deadline::never());
    if (!analysis) {
      std::printf("{\"model\": \"%s\", \"size\": %d, \"error\": \"%s\"}\n", jsonEscape(name).c_str(), size,
                  jsonEscape(analysis.error().public_message).c_str());
      continue;
    }
    auto outputs = engine::Engine::renderAll(*analysis, requests, limits, engine::Deadline::never());
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (!outputs) return std::fprintf(stderr, "quality: render failed\n"), 1;
    const engine::Output& out = outputs->front();
    const engine::Analysis& a = *analysis;
    const engine::PatchGraph& g = a.graph;
    const engine::PatchGraph& lg = out.layoutGraph(a);  // the graph of out.labels (D-quality-20)
    cv::Mat png = cv::imdecode(out.bytes, cv::IMREAD_GRAYSCALE);
    const int W = png.cols, H = png.rows;
    cv::Mat black = png == 0;
    black /= 255;
    const engine::FitRect fit = engine::fitLayout(g.width, g.height, W, H);
    const double stroke = out.request.width_px * fit.width / g.width;
    if (!out_dir.empty()) {
      fs::create_directories(out_dir);
      writeBytes(out_dir / (name + "-" + std::to_string(size) + ".png"), out.bytes);
      if (size == sizes.back()) writeBytes(out_dir / (name + "-shaded.png"), engine::shadedPng(a.buffers, a.camera));
    }

    // Outline.
    const cv::Mat sil = outputMask(g, W, H, [&](size_t i) { return g.labels[i] != engine::kBackground; });
    uint64_t sil_boundary = 0, sil_black = 0, sil_px = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        sil_px += at(sil, x, y);
        if (!isBoundary(sil, x, y)) continue;
        ++sil_boundary;
        bool b = false;
        for (int dy = -1; dy <= 1 && !b; ++dy)
          for (int dx = -1; dx <= 1 && !b; ++dx) b = at(black, x + dx, y + dy);
        sil_black += b;
      }
    const double outline = sil_boundary ? static_cast<double>(sil_black) / sil_boundary : 1.0;

    // Components: visible analysis pixels and patch colours by area.
    const size_t nc = a.model().components.size();
    std::vector<uint64_t> comp_px(nc, 0), comp_black_px(nc, 0);
    for (size_t i = 0; i < g.labels.size(); ++i) {
      const int32_t l = g.labels[i];
      if (l == engine::kBackground) continue;
      const uint32_t c = g.patches[static_cast<size_t>(l)].component;
      ++comp_px[c];
      comp_black_px[c] += out.labels.color[static_cast<size_t>(lg.labels[i])] == engine::kBlack;
    }
    std::map<uint32_t, cv::Mat> masks;
    auto maskOf = [&](uint32_t c) -> const cv::Mat& {
      auto it = masks.find(c);
      if (it != masks.end()) return it->second;
      return masks[c] = outputMask(g, W, H, [&](size_t i) {
               const int32_t l = g.labels[i];
               return l != engine::kBackground && g.patches[static_cast<size_t>(l)].component == c;
             });
    };
    int large = 0, not_distinct = 0;
    std::string nd_list;
    for (uint32_t c = 0; c < nc; ++c) {
      if (comp_px[c] == 0 || static_cast<double>(comp_px[c]) < 0.01 * static_cast<double>(g.foreground_px)) continue;
      ++large;
      if (distinctShare(maskOf(c), black) < 0.5) {
        ++not_distinct;
        nd_list += (nd_list.empty() ? "" : ",") + std::to_string(c);
      }
    }

    // Stages of the realisation, for the cause of an inconsistent class (issue #12 item 6): black
    // output masks of the colours alone, + halos, + lines, + outline (the product's own pixels).
    std::vector<cv::Mat> stage_black;
    auto stageBlack = [&]() {
      if (!stage_black.empty()) return;
      engine::Labels no_halo = out.labels;
      std::fill(no_halo.halo.begin(), no_halo.halo.end(), 0);
      std::vector<engine::FeatureLine> no_lines;
      const engine::LayoutImage imgs[3] = {
          engine::realiseLayout(lg, no_halo, no_lines, out.request.width_px),
          engine::realiseLayout(lg, out.labels, no_lines, out.request.width_px),
          engine::realiseLayout(lg, out.labels, out.feature_lines, out.request.width_px)};
      for (const engine::LayoutImage& l : imgs) {
        const engine::Downsampled d = engine::downsampleLayout(l, W, H, false);
        cv::Mat m(H, W, CV_8U);
        for (int y = 0; y < H; ++y)
          for (int x = 0; x < W; ++x) m.at<uint8_t>(y, x) = d.ink[static_cast<size_t>(y) * W + x] >= 128;
        stage_black.push_back(m);
      }
      stage_black.push_back(black);
    };

    // Consistency over congruence classes with >= 2 visible members.
    std::string inconsistent_why;  // per member: component:patches=colours/halos/lines/final black %
    int classes = 0, by_label = 0, by_pixels = 0;
    std::string inconsistent;  // per inconsistent class: component=black% list
    // Visible: at least 4 output pixels; analysis pixels first as a cheap filter.
    const double px_per_out = static_cast<double>(g.width) / std::max(1, fit.width);
    for (const auto& members : a.shapes().classes) {
      if (members.size() < 2) continue;
      std::vector<double> shares;
      std::vector<int> colours;
      std::vector<uint32_t> members_seen;
      for (uint32_t c : members) {
        if (c >= nc || static_cast<double>(comp_px[c]) < 2.0 * px_per_out * px_per_out) continue;
        const cv::Mat& m = maskOf(c);
        const int n = cv::countNonZero(m);
        if (n < 4) continue;
        shares.push_back(static_cast<double>(cv::countNonZero(m & black)) / n);
        members_seen.push_back(c);
        colours.push_back(2 * comp_black_px[c] >= comp_px[c] ? 0 : 1);
      }
      if (shares.size() < 2) continue;
      ++classes;
      by_label += std::all_of(colours.begin(), colours.end(), [&](int v) { return v == colours[0]; });
      const auto [lo, hi] = std::minmax_element(shares.begin(), shares.end());
      by_pixels += *hi - *lo <= 0.25;
      if (*hi - *lo > 0.25) {
        inconsistent += inconsistent.empty() ? "" : ";";
        for (size_t k = 0; k < shares.size(); ++k)
          inconsistent += (k ? "," : "") + std::to_string(members_seen[k]) + "=" +
                          std::to_string(static_cast<int>(std::lround(100 * shares[k])));
        stageBlack();
        inconsistent_why += inconsistent_why.empty() ? "" : ";";
        for (size_t k = 0; k < shares.size(); ++k) {
          const uint32_t c = members_seen[k];
          const cv::Mat& m = maskOf(c);
          const int n = cv::countNonZero(m);
          int patches = 0;
          for (const engine::Patch& p : g.patches) patches += p.component == c;
          inconsistent_why += (k ? "," : "") + std::to_string(c) + ":" + std::to_string(patches) + "=";
          for (size_t st = 0; st < stage_black.size(); ++st)
            inconsistent_why += (st ? "/" : "") + std::to_string(static_cast<int>(
                                    std::lround(100.0 * cv::countNonZero(m & stage_black[st]) / n)));
        }
      }
    }

    // Clarity residue.
    const double diameter = stroke;
    cv::Mat white = 1 - black;
    const uint64_t residue_black = openingResidue(black, diameter, 0);
    const uint64_t residue = residue_black + openingResidue(white, diameter, 1);
    const double clarity = sil_px ? static_cast<double>(residue) / static_cast<double>(sil_px) : 0.0;

    std::printf("{\"model\": \"%s\", \"size\": %d, \"internal\": %u, \"width_px\": %.3f, \"stroke\": %.3f, "
                "\"outline\": %.4f, \"large\": %d, \"not_distinct\": %d, \"not_distinct_components\": \"%s\", "
                "\"classes\": %d, \"consistent_label\": %d, \"consistent_pixels\": %d, \"inconsistent\": \"%s\", "
                "\"inconsistent_why\": \"%s\", \"clarity\": %.4f, \"clarity_black\": %.4f, "
                "\"bytes\": %zu, \"halos\": %u, \"lines\": %u, \"patches\": %zu, \"solver\": \"%s\", "
                "\"ms\": %.2f}\n",
                jsonEscape(name).c_str(), size, internal, out.request.width_px, stroke, outline, large,
                not_distinct, nd_list.c_str(), classes, by_label, by_pixels, inconsistent.c_str(), inconsistent_why.c_str(), clarity,
                sil_px ? static_cast<double>(residue_black) / static_cast<double>(sil_px) : 0.0, out.bytes.size(),
                out.halos_drawn, out.lines_drawn, g.patches.size(), out.labels.stats.solver.c_str(), ms);
    std::fflush(stdout);
  }
  return 0;
}


// Why each boundary between two patches of different components got no halo (issue #12 item 1):
// the rule of Eq. 6-11 / §6.2 that decided, counted over the boundaries, and listed for the
// longest ones.
const char* haloReason(const engine::PatchGraph& g, const engine::Labels& labels, uint32_t b,
                       const engine::TripletScores& s, double width_px) {
  const engine::Boundary& bd = g.boundaries[b];
  const double dmin = std::min(g.patches[bd.front].max_dt_px, g.patches[bd.back].max_dt_px);
  const bool same = labels.color[bd.front] == labels.color[bd.back];
  if (labels.halo[b]) return "halo enabled";
  if (!same) return s.contrast > 0 ? "contrast (colours differ)" : "colours differ without contrast score";
  if (dmin <= width_px) return "merged: min D(P) <= Width (Eq. 7)";
  if (!(bd.depth_diff > 0)) return "merged: d(B) = 0 (Eq. 6)";
  return "merged: s_halo <= s_merge";
}

int whyOne(const fs::path& path, const std::string& name, int size, const api::KeyValues& extra, int top) {
  engine::Limits limits;
  auto files = api::readModelFiles(path, limits.max_input_bytes);
  if (!files) return 1;
  api::KeyValues kv = {{"size", std::to_string(size)}, {"format", "png"}};
  kv.insert(kv.end(), extra.begin(), extra.end());
  auto params = api::parseRenderParams(kv);
  if (!params) return 2;
  const uint32_t internal = api::internalLongSide(*params);
  engine::AnalysisOptions options = api::analysisOptions(*params);
  options.render.threads = 1;
  options.patches.threads = 1;
  const auto requests = api::outputRequests(*params, internal);
  auto analysis = engine::Engine::analyse(files->input(), options, limits, engine::Deadline::never());
  if (!analysis) return 1;
  auto outputs = engine::Engine::renderAll(*analysis, requests, limits, engine::Deadline::never());
  if (!outputs) return 1;
  const engine::Output& out = outputs->front();
  const engine::PatchGraph& g = out.layoutGraph(*analysis);  // with masses, the regrouped graph
  engine::LayoutOptions lo = out.request.layout;
  lo.width_px = out.request.width_px;
  std::map<std::string, int> count;
  std::vector<std::pair<double, uint32_t>> order;
  for (uint32_t b = 0; b < g.boundaries.size(); ++b) {
    const engine::Boundary& bd = g.boundaries[b];
    if (g.patches[bd.front].component == g.patches[bd.back].component) continue;
    order.push_back({-bd.length_px, b});
  }
  std::sort(order.begin(), order.end());
  std::printf("== %s @%d px: internal %u, Width %.2f px, %zu patches, %zu boundaries (%zu between components), "
              "%u halos drawn, solver %s\n",
              name.c_str(), size, internal, lo.width_px, g.patches.size(), g.boundaries.size(), order.size(),
              out.halos_drawn, out.labels.stats.solver.c_str());
  int shown = 0;
  for (const auto& [neg, b] : order) {
    const engine::Boundary& bd = g.boundaries[b];
    const engine::TripletScores s = engine::tripletScores(g, b, lo);
    const char* why = haloReason(g, out.labels, b, s, lo.width_px);
    ++count[why];
    if (shown++ >= top) continue;
    const engine::Patch& f = g.patches[bd.front];
    const engine::Patch& k = g.patches[bd.back];
    std::printf("  B%u %u(c%u %s D=%.1f a=%.3f) -> %u(c%u %s D=%.1f a=%.3f) len=%.0f b=%.3f d=%.3f "
                "s_con=%.4f s_halo=%.4f : %s\n",
                b, bd.front, f.component, out.labels.color[bd.front] ? "W" : "B", f.max_dt_px, f.area, bd.back,
                k.component, out.labels.color[bd.back] ? "W" : "B", k.max_dt_px, k.area, -neg, bd.length,
                bd.depth_diff, s.contrast, s.halo, why);
  }
  for (const auto& [why, n] : count) std::printf("  %4d  %s\n", n, why.c_str());
  // Feature lines (§6.1): runs, chains, and why they were not kept.
  const double need = out.request.feature_lines.w_f * lo.width_px;
  int kept = 0, short_runs = 0, thin_patch = 0;
  double longest = 0, longest_chain = 0;
  for (const engine::FeatureLine& l : out.feature_lines) {
    longest = std::max(longest, l.length_px);
    longest_chain = std::max(longest_chain, l.chain_length_px);
    if (l.kept) ++kept;
    else if (!(l.chain_length_px > need)) ++short_runs;
    else ++thin_patch;
  }
  std::printf("  lines: %zu runs, longest %.0f px, longest chain %.0f px, need > %.1f px (W_F*Width); kept %d, "
              "too short %d, patch D(P) <= Width %d\n",
              out.feature_lines.size(), longest, longest_chain, need, kept, short_runs, thin_patch);
  return 0;
}
}  // namespace

int cmdQuality(int argc, char** argv) {
  // quality PATH [--sizes 64,128,256,1024] [--only A,B] [--out DIR] [key=value ...]
  if (argc < 3) return 2;
  const fs::path root = argv[2];
  std::vector<int> sizes = {64, 128, 256, 1024};
  std::vector<std::string> only;
  fs::path out_dir;
  bool paper = false;
  api::KeyValues extra;
  for (int i = 3; i < argc; ++i) {
    const std::string arg = argv[i];
    auto list = [&](auto add) {
      if (i + 1 >= argc) return false;
      std::string v = argv[++i];
      for (size_t p = 0; p <= v.size();) {
        size_t q = v.find(',', p);
        if (q == std::string::npos) q = v.size();
        if (q > p) add(v.substr(p, q - p));
        p = q + 1;
      }
      return true;
    };
    if (arg == "--sizes") {
      sizes.clear();
      if (!list([&](const std::string& s) { sizes.push_back(std::atoi(s.c_str())); })) return 2;
    } else if (arg == "--only") {
      if (!list([&](const std::string& s) { only.push_back(s); })) return 2;
    } else if (arg == "--paper") {
      paper = true;
    } else if (arg == "--out" && i + 1 < argc) {
      out_dir = argv[++i];
    } else if (const size_t eq = arg.find('='); eq != std::string::npos) {
      extra.emplace_back(arg.substr(0, eq), arg.substr(eq + 1));
    } else {
      return 2;
    }
  }
  std::vector<std::pair<fs::path, std::string>> models;
  if (fs::is_directory(root)) {
    for (const fs::path& p : api::pickModelVariants(root))
      models.emplace_back(p, p.parent_path().parent_path().filename().string());
  } else {
    models.emplace_back(root, root.stem().string());
  }
  int rc = 0;
  for (const auto& [path, name] : models) {
    if (!only.empty() && std::find(only.begin(), only.end(), name) == only.end()) continue;
    rc = std::max(rc, qualityOne(path, name, sizes, extra, out_dir, paper));
  }
  return rc;
}

int cmdWhy(int argc, char** argv) {
  // why MODEL SIZE [TOP] [key=value ...]
  if (argc < 4) return 2;
  const fs::path path = argv[2];
  const int size = std::atoi(argv[3]);
  int top = 12;
  api::KeyValues extra;
  for (int i = 4; i < argc; ++i) {
    const std::string arg = argv[i];
    const size_t eq = arg.find('=');
    if (eq == std::string::npos) top = std::atoi(arg.c_str());
    else extra.emplace_back(arg.substr(0, eq), arg.substr(eq + 1));
  }
  return whyOne(path, path.parent_path().parent_path().filename().string(), size, extra, top);
}

int cmdMontage(int argc, char** argv) {
  // montage OUT.png CELL ROW... where ROW = "label|a.png|b.png|..." (missing files leave a blank)
  if (argc < 5) return 2;
  const int cell = std::max(16, std::atoi(argv[3]));
  constexpr int kPad = 4, kLabel = 16;
  std::vector<std::vector<std::string>> rows;
  size_t cols = 0;
  for (int i = 4; i < argc; ++i) {
    std::vector<std::string> r;
    std::string s = argv[i];
    for (size_t p = 0; p <= s.size();) {
      size_t q = s.find('|', p);
      if (q == std::string::npos) q = s.size();
      r.push_back(s.substr(p, q - p));
      p = q + 1;
    }
    cols = std::max(cols, r.size() - 1);
    rows.push_back(std::move(r));
  }
  const int cw = cell + kPad;
  cv::Mat canvas(static_cast<int>(rows.size()) * (cell + kLabel + kPad) + kPad,
                 static_cast<int>(cols) * cw + kPad, CV_8UC3, cv::Scalar(200, 200, 200));
  for (size_t r = 0; r < rows.size(); ++r) {
    const int y = kPad + static_cast<int>(r) * (cell + kLabel + kPad);
    cv::putText(canvas, rows[r][0], cv::Point(kPad, y + 12), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    for (size_t c = 1; c < rows[r].size(); ++c) {
      cv::Mat img = rows[r][c].empty() ? cv::Mat() : cv::imread(rows[r][c], cv::IMREAD_COLOR);
      if (img.empty()) continue;
      // Small thumbnails are shown with nearest-neighbour magnification (whole multiples), so their
      // pixels stay visible; larger ones are reduced by area.
      cv::Mat fitted;
      const int longest = std::max(img.cols, img.rows);
      if (longest <= cell) {
        const int k = std::max(1, cell / longest);
        cv::resize(img, fitted, cv::Size(), k, k, cv::INTER_NEAREST);
      } else {
        const double f = static_cast<double>(cell) / longest;
        cv::resize(img, fitted, cv::Size(), f, f, cv::INTER_AREA);
      }
      const int x0 = kPad + static_cast<int>(c - 1) * cw + (cell - fitted.cols) / 2;
      const int y0 = y + kLabel + (cell - fitted.rows) / 2;
      fitted.copyTo(canvas(cv::Rect(x0, y0, fitted.cols, fitted.rows)));
    }
  }
  return cv::imwrite(argv[2], canvas) ? 0 : 1;
}

}  // namespace bwthumb::bench
