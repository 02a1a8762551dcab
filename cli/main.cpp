// SPDX-License-Identifier: GPL-3.0-or-later
// bwthumb: command-line front end of the engine.
//   bwthumb inspect MODEL [--scene N]
//   bwthumb render MODEL [-o OUT] [render options] [--debug-buffers DIR]
//   bwthumb batch INDIR OUTDIR [--sizes 64,256] [--formats png,svg] [-j N] [render options]
//   bwthumb batch --list FILE [--root DIR] [--shard I/N] OUTDIR ...  (outputs by file, or by path under DIR)
//   bwthumb batch --queue redis://HOST:PORT/KEY --root DIR OUTDIR ...  (a Redis work queue)
//   bwthumb queue push|status redis://HOST:PORT/KEY ...
// `bwthumb COMMAND --help` prints the command's usage. Exit 0 on success; otherwise non-zero with
// one line on stderr saying what is wrong.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "args.h"
#include "batch.h"
#include "bwthumb/api/json_view.h"
#include "bwthumb/api/model_files.h"
#include "bwthumb/api/params.h"
#include "bwthumb/api/process.h"
#include "bwthumb/core/load_model.h"
#include "bwthumb/engine.h"
#include "gallery.h"
#include "job.h"
#include "usage.h"

namespace fs = std::filesystem;
using namespace bwthumb;
using namespace bwthumb::cli;

namespace {

int cmdInspect(int argc, char** argv) {
  auto args = parseArgs(argc, argv, 2);
  if (wantsHelp(args, kInspectUsage)) return 0;
  if (!args) return fail(args.error());
  if (args->positional.size() != 1) return fail("inspect takes exactly one MODEL");
  auto params = api::parseRenderParams(args->params);
  if (!params) return fail(params.error());
  engine::Limits limits;
  auto files = api::readModelFiles(args->positional[0], limits.max_input_bytes);
  if (!files) return fail(files.error());
  engine::LoadOptions lo;
  lo.scene = params->scene;
  lo.format_hint = files->format_hint;
  auto t0 = std::chrono::steady_clock::now();
  auto soup = engine::loadModel(files->input(), lo, limits);
  if (!soup) return fail(soup.error());
  auto model = engine::buildModel(*soup, {});
  if (!model) return fail(model.error());
  auto shapes = engine::findCongruentComponents(*model, {}, engine::Deadline::never());
  auto j = api::inspectJson(soup->report, *model, &shapes);
  // The view a render with these options would use (up=format, view=fixed by default).
  engine::ViewParams view = api::analysisOptions(*params).view;
  engine::RayScene scene;
  if (view.auto_azimuth || view.auto_elevation) {
    engine::RaySceneOptions so;
    so.quality = engine::BuildQuality::kMedium;
    auto built = engine::RayScene::build(*model, so, engine::Deadline::never());
    if (!built) return fail(built.error());
    scene = *built;
  }
  engine::ViewChoice choice;
  auto resolved = engine::resolveView(*model, soup->report.format, scene, view, {},
                                      engine::Deadline::never(), &choice);
  if (!resolved) return fail(resolved.error());
  j["view"] = api::viewChoiceJson(choice);
  j["file"] = args->positional[0];
  j["input_bytes"] = files->total_bytes;
  j["load_ms"] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::cout << j.dump(2) << "\n";
  return 0;
}

int cmdRender(int argc, char** argv) {
  auto args = parseArgs(argc, argv, 2);
  if (wantsHelp(args, renderUsage().c_str())) return 0;
  if (!args) return fail(args.error());
  if (args->positional.size() != 1) return fail("render takes exactly one MODEL");
  if (args->output.empty() && args->debug_dir.empty()) return fail("render needs -o OUT or --debug-buffers DIR");
  auto params = api::parseRenderParams(args->params);
  if (!params) return fail(params.error());
  if (params->formats.empty()) {
    if (args->output.empty()) params->formats.push_back(engine::Format::kPng);
    else if (auto f = formatFromPath(args->output)) params->formats.push_back(*f);
    else return fail("cannot tell the format from '" + args->output + "': use --format png|gray|svg|json|glb");
  }
  // The same rule as the format parameter's (api/src/param_table.cpp), for a format taken from -o.
  if (params->style != api::Style::kFill && params->style != api::Style::kExoskeleton &&
      std::find(params->formats.begin(), params->formats.end(), engine::Format::kGlb) != params->formats.end())
    return fail("a .glb output is made only by --style fill and --style exoskeleton");
  Job job;
  job.model = args->positional[0];
  if (!args->output.empty()) {
    job.requests = api::outputRequests(*params, api::internalLongSide(*params));
    for (const auto& r : job.requests)
      job.outputs.push_back(numberedOutput(args->output, r, job.requests.size() > 1));
  }
  engine::Limits limits;
  auto files = api::readModelFiles(job.model, limits.max_input_bytes);
  if (!files) return fail(files.error());
  JobStats stats;
  auto ok = runJob(job, *files, *params, 0, args->debug_dir, args->timings ? &stats : nullptr);
  if (!ok) return fail(ok.error());
  if (args->timings) {
    std::string line = "{\"triangles\": " + std::to_string(stats.triangles) +
                       ", \"patches\": " + std::to_string(stats.patches) + ", \"internal\": [" +
                       std::to_string(stats.internal_width) + ", " + std::to_string(stats.internal_height) +
                       "], \"timings_ms\": {";
    char buf[64];
    for (size_t i = 0; i < stats.timings.size(); ++i) {
      std::snprintf(buf, sizeof buf, "%s\"%s\": %.3f", i ? ", " : "", stats.timings[i].name.c_str(),
                    stats.timings[i].ms);
      line += buf;
    }
    std::fprintf(stderr, "%s}}\n", line.c_str());
  }
  return 0;
}

int cmdGallery(int argc, char** argv) {
  auto args = parseArgs(argc, argv, 2);
  if (wantsHelp(args, kGalleryUsage)) return 0;
  if (!args) return fail(args.error());
  if (args->positional.size() != 2) return fail("gallery takes CORPUS OUTDIR");
  auto params = api::parseRenderParams(args->params);
  if (!params) return fail(params.error());
  std::vector<int> sizes = params->sizes.empty() ? std::vector<int>{64, 128, 256} : params->sizes;
  std::sort(sizes.begin(), sizes.end());
  params->sizes.clear();
  return cli::runGallery(args->positional[0], args->positional[1], sizes, *params);
}

std::string usage() {
  return std::string(kInspectUsage) + renderUsage() + kBatchUsage + kQueueUsage + kGalleryUsage;
}

}  // namespace

int main(int argc, char** argv) {
  // One arena: `render` runs one job whose helper threads (congruence beside the render, patch
  // bands) should allocate from the pre-grown main heap. `batch -j N` raises it to N.
  bwthumb::api::tuneAllocator({.max_arenas = 1});
  try {
    if (argc < 2) return fail("missing command (bwthumb --help lists the commands)");
    std::string cmd = argv[1];
    if (cmd == "inspect") return cmdInspect(argc, argv);
    if (cmd == "render") return cmdRender(argc, argv);
    if (cmd == "batch") return cmdBatch(argc, argv);
    if (cmd == "queue") return cmdQueue(argc, argv);
    if (cmd == "gallery") return cmdGallery(argc, argv);
    if (cmd == "--help" || cmd == "-h" || cmd == "help") {
      std::fputs(usage().c_str(), stdout);
      return 0;
    }
    return fail("unknown command '" + cmd + "' (bwthumb --help lists the commands)");
  } catch (const std::bad_alloc&) {
    return fail("out of memory", 1);
  } catch (const std::exception& e) {
    return fail(std::string("internal error: ") + e.what(), 1);
  }
}
