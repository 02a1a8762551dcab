// SPDX-License-Identifier: GPL-3.0-or-later
// Measurement and gallery helper for the fill style (docs/perf/fill.md, docs/fill-contact-sheet.png;
// not part of the product):
//
//   bwthumb_filltool MODEL OUTDIR [key=value ...]
//       keys: pattern=auto|<name>  resolution=N  printable=0|1  seed=N  size=PX  thumb=0|1
//             threads=N (OpenVDB's TBB arena; 1 as in a server job, 0 all cores)
//             band=N (distance band in voxels; 0: the pattern's, D-fill-11)
//             synthetic=TRIANGLES (ignore MODEL; a sphere-and-boxes scene of about that many
//             triangles)
//       Loads MODEL, runs buildModel + findCongruentComponents + fill::stylize, writes
//       OUTDIR/<stem>-<pattern>.glb and (thumb=1) OUTDIR/<stem>-<pattern>.png, the stylized
//       model through the B&W style at size px, plus OUTDIR/<stem>-input.png. Prints one JSON line:
//       {model, triangles, segments, patterns, stages: {name: [wall ms, process CPU ms]}, stylize_ms, glb_bytes,
//       output_triangles, peak_rss_mb}.
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include "bwthumb/api/model_files.h"
#include "bwthumb/engine.h"
#include "bwthumb/styles/fill/fill.h"

namespace {

using namespace bwthumb;
using namespace bwthumb::engine;
using Clock = std::chrono::steady_clock;

void writeFile(const std::filesystem::path& p, const std::vector<uint8_t>& bytes) {
  std::ofstream(p, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

// A synthetic model of about `triangles` triangles: a fine sphere, a long box and a cylinder.
MeshSoup syntheticSoup(size_t triangles) {
  MeshSoup soup;
  auto add = [&](const Vec3& p, uint32_t inst) { soup.positions.push_back(Vec3f::from(p)); (void)inst; };
  auto tri = [&](const Vec3& a, const Vec3& b, const Vec3& c, uint32_t inst) {
    add(a, inst);
    add(b, inst);
    add(c, inst);
    soup.triangles.push_back({inst, 0});
  };
  for (uint32_t i = 0; i < 3; ++i) {
    MeshInstance m;
    m.node = static_cast<int32_t>(i);
    m.mesh = static_cast<int32_t>(i);
    soup.instances.push_back(m);
  }
  // Sphere (instance 0) with most of the triangles.
  const int rings = std::max(8, static_cast<int>(std::sqrt(static_cast<double>(triangles) * 0.8 / 4)));
  const int sectors = 2 * rings;
  auto sp = [&](int r, int s) {
    const double phi = std::numbers::pi * r / rings, th = 2 * std::numbers::pi * s / sectors;
    return Vec3{std::sin(phi) * std::cos(th), std::cos(phi), std::sin(phi) * std::sin(th)};
  };
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < sectors; ++s) {
      if (r > 0) tri(sp(r, s), sp(r, s + 1), sp(r + 1, s), 0);
      if (r + 1 < rings) tri(sp(r, s + 1), sp(r + 1, s + 1), sp(r + 1, s), 0);
    }
  // Cylinder (instance 1) along y at x = 2.5.
  const int sides = std::max(16, static_cast<int>(static_cast<double>(triangles) * 0.2 / 4));
  for (int s = 0; s < sides; ++s) {
    const double a0 = 2 * std::numbers::pi * s / sides, a1 = 2 * std::numbers::pi * (s + 1) / sides;
    const Vec3 p0{2.5 + 0.5 * std::cos(a0), -1.5, 0.5 * std::sin(a0)}, p1{2.5 + 0.5 * std::cos(a1), -1.5, 0.5 * std::sin(a1)};
    const Vec3 q0 = p0 + Vec3{0, 3, 0}, q1 = p1 + Vec3{0, 3, 0};
    tri(p0, q1, p1, 1);
    tri(p0, q0, q1, 1);
    tri(Vec3{2.5, -1.5, 0}, p0, p1, 1);
    tri(Vec3{2.5, 1.5, 0}, q1, q0, 1);
  }
  // Long box (instance 2).
  const Vec3 lo{-4, -0.4, -0.4}, hi{-1.5, 0.4, 0.4};
  Vec3 c[8];
  for (int i = 0; i < 8; ++i) c[i] = {i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z};
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& t : f) tri(c[t[0]], c[t[1]], c[t[2]], 2);
  return soup;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: bwthumb_filltool MODEL OUTDIR [key=value ...]\n");
    return 2;
  }
  const std::filesystem::path model_path = argv[1], out_dir = argv[2];
  fill::FillOptions options;
  std::string pattern_name = "auto";
  int size = 256;
  bool thumb = true;
  size_t synthetic = 0;
  for (int i = 3; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto eq = arg.find('=');
    if (eq == std::string::npos) return 2;
    const std::string key = arg.substr(0, eq), value = arg.substr(eq + 1);
    if (key == "pattern") {
      pattern_name = value;
      if (value != "auto") {
        auto p = fill::patternByName(value);
        if (!p) {
          std::fprintf(stderr, "unknown pattern %s\n", value.c_str());
          return 2;
        }
        options.pattern = *p;
      }
    } else if (key == "resolution") {
      options.resolution = static_cast<uint32_t>(std::stoul(value));
    } else if (key == "printable") {
      options.printable = value == "1";
    } else if (key == "band") {
      options.band_voxels = static_cast<uint32_t>(std::stoul(value));
    } else if (key == "threads") {
      options.threads = static_cast<unsigned>(std::stoul(value));
    } else if (key == "seed") {
      options.seed = std::stoull(value);
    } else if (key == "size") {
      size = std::stoi(value);
    } else if (key == "thumb") {
      thumb = value == "1";
    } else if (key == "synthetic") {
      synthetic = std::stoull(value);
    } else {
      std::fprintf(stderr, "unknown key %s\n", key.c_str());
      return 2;
    }
  }
  std::filesystem::create_directories(out_dir);
  const std::string stem = synthetic ? "synthetic" + std::to_string(synthetic) : model_path.parent_path().parent_path().filename().string();

  Limits limits;
  MeshSoup soup;
  api::ModelFiles files;
  if (synthetic) {
    soup = syntheticSoup(synthetic);
  } else {
    auto f = api::readModelFiles(model_path, limits.max_input_bytes);
    if (!f.ok()) {
      std::fprintf(stderr, "%s\n", f.error().public_message.c_str());
      return 1;
    }
    files = std::move(f).value();
    auto s = loadGltf(files.input(), {}, limits);
    if (!s.ok()) {
      std::fprintf(stderr, "%s\n", s.error().public_message.c_str());
      return 1;
    }
    soup = std::move(s).value();
  }
  const auto t0 = Clock::now();
  auto model = buildModel(soup, {});
  if (!model.ok()) return 1;
  const auto t1 = Clock::now();
  auto shapes = findCongruentComponents(*model, {}, Deadline::never());
  const auto t2 = Clock::now();
  auto stylized = fill::stylize(*model, shapes, options, Deadline::never());
  const auto t3 = Clock::now();
  if (!stylized.ok()) {
    std::fprintf(stderr, "stylize: %s (%s)\n", stylized.error().public_message.c_str(),
                 stylized.error().internal_message.c_str());
    return 1;
  }
  auto glb = fill::writeGlb(*stylized);
  if (!glb.ok()) return 1;
  const std::string name = stem + "-" + pattern_name + (options.printable ? "-printable" : "");
  writeFile(out_dir / (name + ".glb"), *glb);

  auto ms = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
  };
  if (thumb) {
    auto render = [&](const ModelInput& input, const std::filesystem::path& out) {
      AnalysisOptions ao;
      ao.internal_long_side = 800;
      auto a = Engine::analyse(input, ao, limits, Deadline::never());
      if (!a.ok()) return;
      OutputRequest r;
      r.format = Format::kPng;
      r.width = r.height = size;
      r.width_px = widthForSize(static_cast<uint32_t>(size), 800, 5);
      auto o = Engine::renderOutput(*a, r, limits, Deadline::never());
      if (o.ok()) writeFile(out, o->bytes);
    };
    render(ModelInput{ByteView(glb->data(), glb->size()), {}}, out_dir / (name + ".png"));
    if (!synthetic && !std::filesystem::exists(out_dir / (stem + "-input.png")))
      render(files.input(), out_dir / (stem + "-input.png"));
  }
  size_t out_tris = stylized->combined.triangles.size();
  std::string patterns;
  for (const auto& s : stylized->segments) {
    out_tris += s.mesh.triangles.size();
    if (!patterns.empty()) patterns += ",";
    patterns += "\"" + std::string(fill::patternName(s.params.pattern)) + "\"";
  }
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  std::printf("{\"model\": \"%s\", \"triangles\": %zu, \"segments\": %zu, \"patterns\": [%s], "
              "\"model_ms\": %.1f, \"congruence_ms\": %.1f, \"stages\": {",
              name.c_str(), model->triangles.size(), stylized->segments.size(), patterns.c_str(),
              ms(t0, t1), ms(t1, t2));
  for (size_t i = 0; i < stylized->timings.size(); ++i)
    std::printf("%s\"%s\": [%.1f, %.1f]", i ? ", " : "", stylized->timings[i].stage.c_str(),
                stylized->timings[i].ms, stylized->timings[i].cpu_ms);
  const double cpu_s = static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
                       static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
  std::printf("}, \"stylize_ms\": %.1f, \"glb_bytes\": %zu, \"output_triangles\": %zu, "
              "\"pieces\": %u, \"process_cpu_s\": %.2f, \"peak_rss_mb\": %.1f}\n",
              ms(t2, t3), glb->size(), out_tris, stylized->pieces, cpu_s,
              static_cast<double>(u.ru_maxrss) / 1024.0);
  return 0;
}
