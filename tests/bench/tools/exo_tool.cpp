// SPDX-License-Identifier: GPL-3.0-or-later
// bwthumb_exotool: the exoskeleton style over a model corpus (issue #16): per model the network's
// measures (curve count, fragmentation, orthogonality, sharp-edge coverage), per-stage times, and
// drawings at the given sizes; a markdown table and contact sheets for docs/.
//
//   bwthumb_exotool --corpus ../shared/corpus/valid --out /tmp/exo [--sizes 64,256,1024]
//                   [--order extremities|core] [--budget N] [--only NAME] [--table FILE.md]
//                   [--sheet FILE.png] [--sheet-large FILE.png] [--large NAME,...]
//                   [--formats png,svg,gray] [--hidden omit|dashed] [--part-patches N]
//                   [--max-curves N] [--simplify FILE.md] [--glb DIR]
// Inward-facing shells (sky boxes) are removed as Engine::prepare does (D-quality-3).
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "bwthumb/api/model_files.h"
#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/camera.h"
#include "bwthumb/core/render.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/sharp_edges.h"
#include "bwthumb/styles/exo/draw.h"
#include "bwthumb/styles/exo/network.h"
#include "bwthumb/styles/exo/simplify.h"

namespace fs = std::filesystem;
using namespace bwthumb;
using namespace bwthumb::engine;
using Clock = std::chrono::steady_clock;

namespace {
double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string x; std::getline(ss, x, ',');)
    if (!x.empty()) out.push_back(x);
  return out;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  fs::path corpus = "../shared/corpus/valid", out = "/tmp/exo-out";
  std::vector<int> sizes{64, 256, 1024};
  std::vector<std::string> formats{"png", "svg"};
  std::string only, table, sheet, sheet_large;
  std::vector<std::string> large{"2CylinderEngine", "CesiumMilkTruck", "Duck", "Fox", "SheenChair", "LightsPunctualLamp"};
  exo::NetworkOptions nopt;
  bool hidden = false;
  uint32_t max_curves = 0;
  std::string simplify_table;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--corpus") corpus = v;
    else if (a == "--out") out = v;
    else if (a == "--sizes") {
      sizes.clear();
      for (const auto& s : split(v)) sizes.push_back(std::stoi(s));
    } else if (a == "--formats") formats = split(v);
    else if (a == "--order") nopt.order = v == "core" ? exo::Order::kCore : exo::Order::kExtremities;
    else if (a == "--budget") nopt.patch_budget = static_cast<uint32_t>(std::stoul(v));
    else if (a == "--only") only = v;
    else if (a == "--hidden") hidden = v == "dashed";
    else if (a == "--table") table = v;
    else if (a == "--sheet") sheet = v;
    else if (a == "--sheet-large") sheet_large = v;
    else if (a == "--large") large = split(v);
    else if (a == "--part-patches") nopt.svsa.max_patches = std::stoi(v);
    else if (a == "--max-curves") max_curves = static_cast<uint32_t>(std::stoul(v));
    else if (a == "--network-curves") nopt.max_curves = static_cast<uint32_t>(std::stoul(v));
    else if (a == "--simplify") simplify_table = v;
    else {
      std::fprintf(stderr, "unknown option %s\n", a.c_str());
      return 2;
    }
  }
  fs::create_directories(out);
  std::ostringstream md;
  md << "| model | triangles | parts | patches | curves (perc./normal) | fragmented ends | crossing median ° | "
        "sharp covered | S-VSA iterations | BVH ms | parts ms | harmonic ms | S-VSA ms | curves ms | network ms | draw 256 ms |\n"
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  struct Cell {
    std::string name;
    std::vector<cv::Mat> images;  // per size
  };
  std::vector<Cell> cells;
  std::ostringstream sd;
  sd << "| model | input triangles | exoskeleton triangles | anchors | empty patches | Hausdorff | "
        "meshopt_simplify triangles | its Hausdorff | meshopt sloppy triangles | its Hausdorff | simplify ms | "
        "Hausdorff ms |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& path : api::pickModelVariants(corpus)) {
    const std::string name = path.parent_path().parent_path().filename().string();
    if (!only.empty() && name != only) continue;
    auto files = api::readModelFiles(path, Limits{}.max_input_bytes);
    if (!files) continue;
    auto soup = loadGltf(files->input(), {}, Limits{});
    if (!soup) {
      std::fprintf(stderr, "%s: %s\n", name.c_str(), soup.error().public_message.c_str());
      continue;
    }
    if (const auto shells = enclosingShells(*soup); !shells.empty() && shells.size() < soup->instances.size())
      removeInstanceTriangles(&*soup, shells);
    auto model = buildModel(*soup, {});
    if (!model) continue;
    const auto sharp = findSharpEdges(*model, {});
    auto t0 = Clock::now();
    auto scene = RayScene::build(*model, {}, Deadline::never());
    const double bvh_ms = msSince(t0);
    if (!scene) continue;
    t0 = Clock::now();
    auto net = exo::buildNetwork(*model, ShapeGraph{}, sharp, *scene, nopt, Deadline::never());
    const double net_ms = msSince(t0);
    if (!net) {
      std::fprintf(stderr, "%s: %s\n", name.c_str(), net.error().public_message.c_str());
      continue;
    }
    const auto m = exo::measureNetwork(*net, *model, sharp);
    auto stage = [&](const char* s) {
      for (const auto& t : net->timings)
        if (t.name == s) return t.ms;
      return 0.0;
    };
    Cell cell{name, {}};
    double draw256 = 0;
    for (int size : sizes) {
      auto camera = makeCamera(ViewParams{}, *model, size, size);
      if (!camera) continue;
      for (const auto& f : formats) {
        exo::DrawOptions d;
        d.format = *formatByName(f);
        if (hidden) d.hidden = exo::Hidden::kDashed;
        d.max_curves = max_curves;
        t0 = Clock::now();
        auto drawing = exo::drawNetwork(*net, *model, *scene, *camera, d, Deadline::never());
        const double ms = msSince(t0);
        if (!drawing) {
          std::fprintf(stderr, "%s %d %s: %s\n", name.c_str(), size, f.c_str(), drawing.error().public_message.c_str());
          continue;
        }
        if (size == 256 && f == "png") draw256 = ms;
        const fs::path file = out / (name + "-" + std::to_string(size) + "." + std::string(fileExtension(d.format)));
        std::ofstream(file, std::ios::binary).write(reinterpret_cast<const char*>(drawing->bytes.data()),
                                                   static_cast<std::streamsize>(drawing->bytes.size()));
        if (f == "png") cell.images.push_back(cv::imdecode(drawing->bytes, cv::IMREAD_GRAYSCALE));
      }
    }
    cells.push_back(std::move(cell));
    if (!simplify_table.empty()) {
      t0 = Clock::now();
      auto mesh = exo::simplifyNetwork(*net, *model, {}, Deadline::never());
      const double simplify_ms = msSince(t0);
      if (mesh) {
        t0 = Clock::now();
        const auto r = exo::compareSimplification(*model, *mesh, {});
        const double compare_ms = msSince(t0);
        auto glb = exo::writeSimplifiedGlb(*mesh, *model, &r);
        if (glb)
          std::ofstream(out / (name + ".exo.glb"), std::ios::binary)
              .write(reinterpret_cast<const char*>(glb->data()), static_cast<std::streamsize>(glb->size()));
        char srow[512];
        std::snprintf(srow, sizeof srow,
                      "| %s | %u | %u | %u | %u | %.2f%% | %u | %.2f%% | %u | %.2f%% | %.0f | %.0f |\n", name.c_str(),
                      r.input_triangles, r.triangles, r.anchors, mesh->empty_patches, 100 * r.hausdorff,
                      r.meshopt_triangles, 100 * r.meshopt_hausdorff, r.sloppy_triangles, 100 * r.sloppy_hausdorff,
                      simplify_ms, compare_ms);
        sd << srow;
        std::fputs(srow, stdout);
      }
    }
    char row[512];
    std::snprintf(row, sizeof row,
                  "| %s | %zu | %zu | %zu | %u (%u/%u) | %u/%u | %.0f | %.0f%% | %d | %.0f | %.0f | %.0f | %.0f | %.0f | %.0f | %.0f |\n",
                  name.c_str(), model->triangles.size(), net->parts.size(), net->patches.size(), m.curves, m.perceptual,
                  m.normal_based, m.fragmented_ends, m.normal_ends, median(m.crossing_deg),
                  m.sharp_length > 0 ? 100.0 * m.sharp_covered / m.sharp_length : 100.0, net->svsa_iterations, bvh_ms, stage("parts"),
                  stage("harmonic"), stage("svsa"), stage("curves"), net_ms, draw256);
    md << row;
    std::fputs(row, stdout);
    std::fflush(stdout);
  }
  if (!table.empty()) std::ofstream(table) << md.str();
  if (!simplify_table.empty()) std::ofstream(simplify_table) << sd.str();
  // Contact sheet: columns of (64 | 256) cells with the model name; the large sheet puts the
  // largest size of the first six models in a 3 x 2 grid.
  if (!sheet.empty() && !cells.empty()) {
    const int cols = 4, pad = 8, label = 18;
    int cw = 0, ch = 0;
    for (const auto& c : cells) {
      int w = 0, h = 0;
      for (size_t k = 0; k < c.images.size() && k < 2; ++k) {
        w += c.images[k].cols + pad;
        h = std::max(h, c.images[k].rows);
      }
      cw = std::max(cw, w);
      ch = std::max(ch, h + label);
    }
    const int rows = static_cast<int>((cells.size() + cols - 1) / cols);
    cv::Mat img(rows * (ch + pad) + pad, cols * (cw + pad) + pad, CV_8UC1, cv::Scalar(255));
    for (size_t i = 0; i < cells.size(); ++i) {
      const int x0 = pad + static_cast<int>(i % cols) * (cw + pad), y0 = pad + static_cast<int>(i / cols) * (ch + pad);
      cv::putText(img, cells[i].name, {x0, y0 + 13}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0), 1, cv::LINE_AA);
      int x = x0;
      for (size_t k = 0; k < cells[i].images.size() && k < 2; ++k) {
        const cv::Mat& im = cells[i].images[k];
        im.copyTo(img(cv::Rect(x, y0 + label, im.cols, im.rows)));
        cv::rectangle(img, cv::Rect(x - 1, y0 + label - 1, im.cols + 2, im.rows + 2), cv::Scalar(200));
        x += im.cols + pad;
      }
    }
    cv::imwrite(sheet, img);
  }
  if (!sheet_large.empty() && !cells.empty()) {
    std::vector<cv::Mat> big;
    for (const auto& c : cells)
      if (c.images.size() >= 3 && big.size() < 6 && std::find(large.begin(), large.end(), c.name) != large.end()) {
        cv::Mat im = c.images[2].clone();
        cv::putText(im, c.name, {12, 36}, cv::FONT_HERSHEY_SIMPLEX, 1.0, cv::Scalar(0), 2, cv::LINE_AA);
        cv::rectangle(im, cv::Rect(0, 0, im.cols, im.rows), cv::Scalar(200), 2);
        big.push_back(im);
      }
    if (!big.empty()) {
      const int s = big[0].cols;
      cv::Mat img(s * ((static_cast<int>(big.size()) + 2) / 3), s * std::min<int>(3, static_cast<int>(big.size())), CV_8UC1, cv::Scalar(255));
      for (size_t i = 0; i < big.size(); ++i)
        big[i].copyTo(img(cv::Rect(static_cast<int>(i % 3) * s, static_cast<int>(i / 3) * s, s, s)));
      cv::imwrite(sheet_large, img);
    }
  }
  return 0;
}
