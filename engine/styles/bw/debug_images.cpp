// SPDX-License-Identifier: GPL-3.0-or-later
#include "bwthumb/styles/bw/debug_images.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <opencv2/core.hpp>

#include "core/png_io.h"

namespace bwthumb::engine {
namespace {

struct Bgr {
  uint8_t b, g, r;
};

// 32-bit integer mix (finaliser of a multiplicative hash): neighbouring ids get unrelated colours.
uint32_t mix(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}

// Id -> colour with every channel in [30, 230] and at least one channel below 150, so a colour
// is never confused with the white background.
Bgr idColour(uint32_t id) {
  const uint32_t h = mix(id + 1);
  Bgr c{static_cast<uint8_t>(30 + (h & 0xFF) * 200 / 255),
        static_cast<uint8_t>(30 + ((h >> 8) & 0xFF) * 200 / 255),
        static_cast<uint8_t>(30 + ((h >> 16) & 0xFF) * 200 / 255)};
  uint8_t* ch[3] = {&c.b, &c.g, &c.r};
  uint8_t* lowest = *std::min_element(std::begin(ch), std::end(ch),
                                      [](const uint8_t* a, const uint8_t* b) { return *a < *b; });
  *lowest = std::min<uint8_t>(*lowest, 140);
  return c;
}

std::vector<uint8_t> pngBytes(const cv::Mat& image) {
  std::vector<uint8_t> png;
  if (!encodePngMat(image, 1, kPngRle, false, &png)) png.clear();
  return png;
}

template <class PixelFn>
std::vector<uint8_t> encode(const RenderBuffers& buffers, PixelFn pixel) {
  assert(buffers.triangle.size() == static_cast<size_t>(buffers.width) * buffers.height);
  cv::Mat image(buffers.height, buffers.width, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int y = 0; y < buffers.height; ++y) {
    auto* row = image.ptr<cv::Vec3b>(y);
    for (int x = 0; x < buffers.width; ++x) {
      const size_t i = static_cast<size_t>(y) * buffers.width + x;
      if (!buffers.hit(i)) continue;
      const Bgr c = pixel(i, x, y);
      row[x] = cv::Vec3b(c.b, c.g, c.r);
    }
  }
  return pngBytes(image);
}

uint8_t toByte(double v) { return static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

}  // namespace

std::vector<uint8_t> triangleIdPng(const RenderBuffers& buffers) {
  return encode(buffers, [&](size_t i, int, int) { return idColour(buffers.triangle[i]); });
}

std::vector<uint8_t> componentIdPng(const RenderBuffers& buffers) {
  return encode(buffers,
                [&](size_t i, int, int) { return idColour(buffers.component[i] * 7919u + 13u); });
}

std::vector<uint8_t> depthPng(const RenderBuffers& buffers) {
  float lo = INFINITY, hi = -INFINITY;
  for (size_t i = 0; i < buffers.depth.size(); ++i)
    if (buffers.hit(i)) {
      lo = std::min(lo, buffers.depth[i]);
      hi = std::max(hi, buffers.depth[i]);
    }
  const double range = hi > lo ? hi - lo : 1.0;
  return encode(buffers, [&](size_t i, int, int) {
    const uint8_t g = toByte(20 + 200 * (buffers.depth[i] - lo) / range);
    return Bgr{g, g, g};
  });
}

std::vector<uint8_t> normalPng(const RenderBuffers& buffers) {
  if (buffers.normal.size() != buffers.triangle.size()) return {};
  return encode(buffers, [&](size_t i, int, int) {
    const Vec3f& n = buffers.normal[i];
    return Bgr{toByte(255 * (0.5 + 0.5 * n.z)), toByte(255 * (0.5 + 0.5 * n.y)),
               toByte(255 * (0.5 + 0.5 * n.x))};
  });
}

std::vector<uint8_t> shadedPng(const RenderBuffers& buffers, const Camera& camera) {
  if (buffers.normal.size() != buffers.triangle.size()) return {};
  return encode(buffers, [&](size_t i, int x, int y) {
    Vec3 origin, dir;
    camera.ray(x + 0.5, y + 0.5, &origin, &dir);
    const double lambert = std::abs(dot(buffers.normal[i].toDouble(), dir));
    const uint8_t g = toByte(30 + 195 * (0.15 + 0.85 * lambert));
    return Bgr{g, g, g};
  });
}

std::vector<uint8_t> patchPng(const PatchGraph& graph) {
  cv::Mat image(graph.height, graph.width, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int y = 0; y < graph.height; ++y) {
    auto* row = image.ptr<cv::Vec3b>(y);
    for (int x = 0; x < graph.width; ++x) {
      const size_t i = static_cast<size_t>(y) * graph.width + x;
      const int32_t label = graph.labels[i];
      if (label == kBackground) continue;
      const bool edge = (x + 1 < graph.width && graph.labels[i + 1] != label) ||
                        (y + 1 < graph.height && graph.labels[i + graph.width] != label);
      const Bgr c = edge ? Bgr{0, 0, 0} : idColour(static_cast<uint32_t>(label) * 104729u + 7u);
      row[x] = cv::Vec3b(c.b, c.g, c.r);
    }
  }
  return pngBytes(image);
}

}  // namespace bwthumb::engine
