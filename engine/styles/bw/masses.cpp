// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `masses` (D-quality-20): clusters of sub-Width patches merged into one patch.
#include "bwthumb/styles/bw/masses.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace bwthumb::engine {

Result<std::optional<Masses>> formMasses(const PatchGraph& graph, const RenderBuffers& buffers,
                                         const std::vector<uint8_t>& fixed_component,
                                         const std::vector<uint32_t>& component_class,
                                         uint32_t first_mass_component, const MassOptions& options,
                                         const PatchOptions& patch_options,
                                         const Deadline& deadline) {
  const int w = graph.width, h = graph.height;
  const uint32_t np = static_cast<uint32_t>(graph.patches.size());
  if (!(options.width_px > 0) || !std::isfinite(options.width_px) || w <= 0 || h <= 0 ||
      graph.labels.size() != static_cast<size_t>(w) * static_cast<size_t>(h))
    return std::optional<Masses>{};
  auto isFixed = [&](uint32_t c) { return c < fixed_component.size() && fixed_component[c]; };
  // Components left out of the members (rounds below): classes that masses would split.
  std::vector<uint8_t> excluded;
  cv::Mat cluster;
  std::vector<int32_t> mass_of;
  std::vector<uint8_t> member(np, 0);
  int wx0 = 0, wy0 = 0, ww = 0, wh = 0;
  Masses out;
  for (int round = 0;; ++round) {
    std::fill(member.begin(), member.end(), 0);
    uint32_t members = 0;
    int x0 = w, y0 = h, x1 = -1, y1 = -1;
    for (uint32_t p = 0; p < np; ++p) {
      const Patch& patch = graph.patches[p];
      if (isFixed(patch.component) ||
          (patch.component < excluded.size() && excluded[patch.component]) ||
          !(patch.max_dt_px < options.member_max_d * options.width_px))
        continue;
      member[p] = 1;
      ++members;
      x0 = std::min(x0, patch.bbox[0]);
      y0 = std::min(y0, patch.bbox[1]);
      x1 = std::max(x1, patch.bbox[2]);
      y1 = std::max(y1, patch.bbox[3]);
    }
    if (members < std::max(options.min_members, 2u)) {
      out = Masses{};
      break;
    }

    // The closing's window: the members' box grown by the disk radius and one pixel of zero rim
    // (the image border counts as outside, as for D(P)).
    const int pad = static_cast<int>(std::ceil(options.width_px / 2)) + 1;
    wx0 = x0 - pad;
    wy0 = y0 - pad;
    ww = x1 - x0 + 1 + 2 * pad;
    wh = y1 - y0 + 1 + 2 * pad;
    cv::Mat mask(wh, ww, CV_8U, cv::Scalar(0)), foreground(wh, ww, CV_8U, cv::Scalar(0));
    for (int y = std::max(0, wy0); y < std::min(h, wy0 + wh); ++y) {
      const int32_t* row = graph.labels.data() + static_cast<size_t>(y) * w;
      uint8_t* m = mask.ptr<uint8_t>(y - wy0);
      uint8_t* f = foreground.ptr<uint8_t>(y - wy0);
      for (int x = std::max(0, wx0); x < std::min(w, wx0 + ww); ++x) {
        const int32_t l = row[x];
        if (l == kBackground) continue;
        f[x - wx0] = 1;
        m[x - wx0] = member[static_cast<size_t>(l)];
      }
    }
    if (deadline.expired())
      return makeError(ErrorCode::kDeadlineExceeded, "the job took too long",
                       "deadline expired in formMasses");
    // Closing by the disk of diameter Width, by two exact Euclidean distance transforms (the cost
    // does not grow with Width): dilated = within Width / 2 of a member pixel; closed = pixels whose
    // distance to the outside of `dilated` exceeds Width / 2.
    const double radius = options.width_px / 2;
    cv::Mat not_member = mask == 0, to_member, dilated, to_outside, closed;
    cv::distanceTransform(not_member, to_member, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    dilated = to_member <= radius;
    cv::distanceTransform(dilated, to_outside, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    closed = (to_outside > radius) & foreground;  // 0 / 1: foreground holds 0 / 1
    // The window's rim is zero: outside it no pixel is closed (members lie >= pad inside).
    closed.row(0).setTo(0);
    closed.row(wh - 1).setTo(0);
    closed.col(0).setTo(0);
    closed.col(ww - 1).setTo(0);
    for (int y = 0; y < wh; ++y)  // the image border is outside
      for (int x = 0; x < ww; ++x)
        if (wx0 + x < 0 || wy0 + y < 0 || wx0 + x >= w || wy0 + y >= h) closed.at<uint8_t>(y, x) = 0;

    // The mass is the part of the closing at least Width wide: its opening by the same disk (the
    // pixels within Width / 2 of a pixel whose distance to the outside exceeds Width / 2). Thinner
    // arms (a bridge, a single rod) stay with their own patches.
    cv::Mat in_closed, to_eroded, core;
    cv::distanceTransform(closed, in_closed, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    const cv::Mat not_eroded = in_closed <= radius;
    cv::distanceTransform(not_eroded, to_eroded, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    core = (to_eroded <= radius) & closed;
    const int nclusters = cv::connectedComponents(core, cluster, 4, CV_32S);
    cv::Mat dist;
    cv::distanceTransform(core, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    std::vector<float> max_d(static_cast<size_t>(nclusters), 0.f);
    std::vector<std::vector<uint32_t>> cluster_members(static_cast<size_t>(nclusters));
    std::vector<int32_t> last_member(static_cast<size_t>(nclusters), -1);
    for (int y = 0; y < wh; ++y) {
      const int32_t* c = cluster.ptr<int32_t>(y);
      const float* d = dist.ptr<float>(y);
      for (int x = 0; x < ww; ++x) {
        const int32_t k = c[x];
        if (k <= 0) continue;
        max_d[k] = std::max(max_d[k], d[x]);
        const int32_t l = graph.labels[static_cast<size_t>(wy0 + y) * w + (wx0 + x)];
        if (member[static_cast<size_t>(l)] && last_member[k] != l) {
          cluster_members[k].push_back(static_cast<uint32_t>(l));
          last_member[k] = l;
        }
      }
    }
    // Masses in cluster order (raster order of the clusters' first pixels).
    mass_of.assign(static_cast<size_t>(nclusters), -1);
    out = Masses{};
    for (int k = 1; k < nclusters; ++k) {
      auto& m = cluster_members[k];
      std::sort(m.begin(), m.end());
      m.erase(std::unique(m.begin(), m.end()), m.end());
      if (m.size() < options.min_members || !(max_d[k] >= options.mass_min_d * options.width_px))
        continue;
      mass_of[k] = static_cast<int32_t>(out.count++);
      out.members += static_cast<uint32_t>(m.size());
    }
    if (out.count == 0) break;

    // D-quality-20, congruent parts alike: a class of which fewer than three in four members would
    // end up in masses loses its members, and the masses are formed once more.
    if (component_class.empty() || round >= 1) break;
    const size_t nc = component_class.size();
    std::vector<uint64_t> px(nc, 0), in(nc, 0);
    for (const Patch& p : graph.patches)
      if (p.component < nc) px[p.component] += p.pixels;
    for (int y = 0; y < wh; ++y) {
      const int32_t* c = cluster.ptr<int32_t>(y);
      for (int x = 0; x < ww; ++x) {
        if (c[x] <= 0 || mass_of[c[x]] < 0) continue;
        const int32_t l = graph.labels[static_cast<size_t>(wy0 + y) * w + (wx0 + x)];
        const uint32_t comp = graph.patches[static_cast<size_t>(l)].component;
        if (comp < nc) ++in[comp];
      }
    }
    // Per class: members mostly in masses, and visible members mostly outside.
    std::vector<uint32_t> class_in, class_out;
    for (size_t c = 0; c < nc; ++c) {
      if (px[c] == 0) continue;
      const uint32_t k = component_class[c];
      if (k >= class_in.size()) {
        class_in.resize(k + 1, 0);
        class_out.resize(k + 1, 0);
      }
      ++(2 * in[c] >= px[c] ? class_in : class_out)[k];
    }
    bool changed = false;
    excluded.resize(nc, 0);
    for (size_t c = 0; c < nc; ++c) {
      const uint32_t k = component_class[c];
      // Unless at least three in four are in masses, they would set the class apart.
      if (px[c] && class_in[k] && class_in[k] < 3 * class_out[k] && !excluded[c]) {
        excluded[c] = 1;
        changed = true;
      }
    }
    if (!changed) break;
  }
  if (out.count == 0) return std::optional<Masses>{};

  std::vector<int32_t> labels = graph.labels;
  std::vector<uint32_t> component(np + out.count);
  std::vector<uint8_t> mergeable(np + out.count, 0);
  for (uint32_t p = 0; p < np; ++p) component[p] = graph.patches[p].component;
  for (uint32_t k = 0; k < out.count; ++k) component[np + k] = first_mass_component + k;
  for (int y = 0; y < wh; ++y) {
    const int32_t* c = cluster.ptr<int32_t>(y);
    for (int x = 0; x < ww; ++x) {
      if (c[x] <= 0 || mass_of[c[x]] < 0) continue;
      int32_t& l = labels[static_cast<size_t>(wy0 + y) * w + (wx0 + x)];
      mergeable[static_cast<size_t>(l)] = 1;  // what is left of it may be a tiny fragment now
      out.gap_px += !member[static_cast<size_t>(l)];
      l = static_cast<int32_t>(np) + mass_of[c[x]];
    }
  }
  auto regrouped =
      regroupPatchGraph(graph, buffers, labels, component, mergeable, patch_options, deadline);
  if (!regrouped) return std::move(regrouped).error();
  out.graph = std::move(regrouped).value();
  for (Patch& p : out.graph.patches) p.mass = p.component >= first_mass_component;
  return std::optional<Masses>(std::move(out));
}

}  // namespace bwthumb::engine
