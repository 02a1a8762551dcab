// SPDX-License-Identifier: GPL-3.0-or-later
// `bwthumb gallery CORPUS OUTDIR`: every model of a corpus at three sizes beside a plain shaded
// render of the same view, as an HTML contact sheet and one PNG montage.
#include "gallery.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <opencv2/imgproc.hpp>
#include <png.h>

#include "bwthumb/api/errors.h"
#include "bwthumb/api/params.h"
#include "bwthumb/styles/bw/debug_images.h"
#include "bwthumb/engine.h"
#include "bwthumb/api/model_files.h"

namespace bwthumb::cli {

namespace fs = std::filesystem;

namespace {

// PNG through libpng's simplified API (not OpenCV imgcodecs, whose dependencies slow every start-up).
cv::Mat decodePng(const std::vector<uint8_t>& bytes) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&image, bytes.data(), bytes.size())) return {};
  image.format = PNG_FORMAT_BGR;
  cv::Mat img(static_cast<int>(image.height), static_cast<int>(image.width), CV_8UC3);
  png_color white{255, 255, 255};
  if (!png_image_finish_read(&image, &white, img.data, static_cast<png_int_32>(img.step[0]), nullptr)) {
    png_image_free(&image);
    return {};
  }
  return img;
}

bool writePng(const std::string& path, const cv::Mat& bgr) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(bgr.cols);
  image.height = static_cast<png_uint_32>(bgr.rows);
  image.format = PNG_FORMAT_BGR;
  return png_image_write_to_file(&image, path.c_str(), 0, bgr.data, static_cast<png_int_32>(bgr.step[0]),
                                 nullptr) != 0;
}

void pasteCentred(cv::Mat& canvas, const cv::Mat& img, int x, int y, int cell) {
  if (img.empty()) return;
  cv::Mat src = img;
  if (img.cols > cell || img.rows > cell) {
    double f = std::min(static_cast<double>(cell) / img.cols, static_cast<double>(cell) / img.rows);
    cv::resize(img, src, cv::Size(), f, f, cv::INTER_AREA);
  }
  const int ox = x + (cell - src.cols) / 2, oy = y + (cell - src.rows) / 2;
  src.copyTo(canvas(cv::Rect(ox, oy, src.cols, src.rows)));
}

std::string htmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else if (c == '"') out += "&quot;";
    else out += c;
  }
  return out;
}

}  // namespace

int runGallery(const fs::path& corpus, const fs::path& out_dir, const std::vector<int>& sizes,
               const api::RenderParams& params) {
  const auto models = api::pickModelVariants(corpus);
  if (models.empty()) {
    std::fprintf(stderr, "bwthumb: no .gltf/.glb models under %s\n", corpus.string().c_str());
    return 2;
  }
  fs::create_directories(out_dir / "img");
  constexpr int kCell = 256, kLabel = 22, kPad = 6;
  const int columns = 1 + static_cast<int>(sizes.size());
  cv::Mat montage(static_cast<int>(models.size()) * (kCell + kLabel + kPad) + kPad,
                  columns * (kCell + kPad) + kPad, CV_8UC3, cv::Scalar(235, 235, 235));
  std::string html =
      "<!doctype html><meta charset=utf-8><title>bwthumb gallery</title><style>body{font:14px sans-serif;"
      "background:#eee}td{background:#fff;padding:6px;text-align:center;vertical-align:middle}"
      "img{image-rendering:pixelated}</style><h1>bwthumb gallery</h1><table><tr><th>model</th><th>shaded</th>";
  for (int s : sizes) html += "<th>" + std::to_string(s) + " px</th>";
  html += "<th>svg " + std::to_string(sizes.back()) + "</th><th>stats</th></tr>\n";

  int failures = 0;
  for (size_t row = 0; row < models.size(); ++row) {
    const fs::path& path = models[row];
    const std::string name = path.parent_path().parent_path().filename().string();
    const int y = kPad + static_cast<int>(row) * (kCell + kLabel + kPad);
    cv::putText(montage, name, cv::Point(kPad, y + 16), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    html += "<tr><td>" + htmlEscape(name) + "<br><small>" + htmlEscape(path.parent_path().filename().string()) +
            "</small></td>";
    engine::Limits limits;
    auto files = api::readModelFiles(path, limits.max_input_bytes);
    engine::AnalysisOptions options = api::analysisOptions(params);
    options.render.normals = true;  // the shaded column
    engine::Result<engine::Analysis> analysis =
        files ? engine::Engine::analyse(files->input(), options, limits, engine::Deadline::never())
              : engine::Result<engine::Analysis>(files.error());
    if (!analysis) {
      ++failures;
      std::fprintf(stderr, "gallery: %s: %s\n", name.c_str(), analysis.error().public_message.c_str());
      html += "<td colspan=9>failed: " + htmlEscape(analysis.error().public_message) + "</td></tr>\n";
      continue;
    }
    const auto shaded = engine::shadedPng(analysis->buffers, analysis->camera);
    const std::string shaded_name = "img/" + name + "-shaded.png";
    std::ofstream(out_dir / shaded_name, std::ios::binary).write(reinterpret_cast<const char*>(shaded.data()),
                                                                  static_cast<std::streamsize>(shaded.size()));
    pasteCentred(montage, decodePng(shaded), kPad, y + kLabel, kCell);
    html += "<td><img src=\"" + shaded_name + "\" width=256></td>";

    api::RenderParams p = params;
    p.sizes = sizes;
    p.formats = {engine::Format::kPng, engine::Format::kSvg};
    const auto requests = api::outputRequests(p, api::internalLongSide(p));
    auto outputs = engine::Engine::renderAll(*analysis, requests, limits, engine::Deadline::never());
    if (!outputs) {
      ++failures;
      html += "<td colspan=9>failed: " + htmlEscape(outputs.error().public_message) + "</td></tr>\n";
      continue;
    }
    std::string stats = std::to_string(analysis->model().components.size()) + " components, " +
                        std::to_string(analysis->graph.patches.size()) + " patches";
    int col = 1;
    for (const auto& o : *outputs) {
      const std::string file = "img/" + name + "-" + std::to_string(o.request.width) + api::formatExtension(o.request.format);
      std::ofstream(out_dir / file, std::ios::binary).write(reinterpret_cast<const char*>(o.bytes.data()),
                                                             static_cast<std::streamsize>(o.bytes.size()));
      if (o.request.format == engine::Format::kPng) {
        pasteCentred(montage, decodePng(o.bytes), kPad + col * (kCell + kPad), y + kLabel, kCell);
        html += "<td><img src=\"" + file + "\"></td>";
        stats += "<br>" + std::to_string(o.request.width) + " px: " + std::to_string(o.halos_drawn) + " halos, " +
                 std::to_string(o.lines_drawn) + " lines, " + o.labels.stats.solver + ", " +
                 std::to_string(o.bytes.size()) + " B";
        ++col;
      } else if (o.request.width == sizes.back()) {
        html += "<td><img src=\"" + file + "\" width=256></td>";
      }
    }
    html += "<td><small>" + stats + "</small></td></tr>\n";
    std::fprintf(stderr, "gallery: %s ok\n", name.c_str());
  }
  html += "</table>\n";
  std::ofstream(out_dir / "index.html") << html;
  writePng((out_dir / "montage.png").string(), montage);
  std::fprintf(stderr, "gallery: %zu models, %d failed -> %s/index.html, %s/montage.png\n", models.size(), failures,
               out_dir.string().c_str(), out_dir.string().c_str());
  return failures == 0 ? 0 : 1;
}

}  // namespace bwthumb::cli
