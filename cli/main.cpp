// SPDX-License-Identifier: GPL-3.0-or-later
// bwthumb: command-line front end of the engine.
//   bwthumb inspect MODEL [--scene N]
//   bwthumb render MODEL [-o OUT] [render options] [--debug-buffers DIR]
//   bwthumb batch INDIR OUTDIR [--sizes 64,256] [--formats png,svg] [-j N] [render options]
//   bwthumb batch --list FILE [--root DIR] OUTDIR ...  (outputs named by file, or by path under DIR)
// Exit 0 on success; otherwise non-zero with one line on stderr saying what is wrong.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "bwthumb/api/process.h"
#include "bwthumb/api/errors.h"
#include "bwthumb/api/json_view.h"
#include "bwthumb/api/params.h"
#include "bwthumb/debug_images.h"
#include "bwthumb/engine.h"
#include "gallery.h"
#include "bwthumb/api/model_files.h"

namespace fs = std::filesystem;
using namespace bwthumb;

namespace {

constexpr const char* kUsage =
    "usage: bwthumb inspect MODEL [--scene N]\n"
    "       bwthumb render MODEL [-o OUT] [--size N[,N..] | --width W --height H | --scale S]\n"
    "              [--min-feature PX] [--format png|gray|svg|json[,..]] [--azimuth D] [--elevation D]\n"
    "              [--roll D] [--projection perspective|orthographic] [--up y|z] [--scene N]\n"
    "              [--background white|transparent] [--invert] [--fix COMPONENT=black|white ...]\n"
    "              [--resolution PX] [--debug-buffers DIR] [--timings]\n"
    "       bwthumb batch INDIR|--list FILE [--root DIR] OUTDIR [--sizes 64,256] [--formats png,svg] [-j N]\n"
    "              [options]\n"
    "       bwthumb gallery CORPUS OUTDIR [--sizes 64,128,256] [view options]\n";

int fail(const std::string& message, int code = 2) {
  std::fprintf(stderr, "bwthumb: %s\n", message.c_str());
  return code;
}

int fail(const engine::Error& e) { return fail(e.public_message, api::exitCodeFor(e.code)); }

struct Args {
  std::vector<std::string> positional;
  api::KeyValues params;       // render parameters (same names as the HTTP query)
  std::string output;          // -o
  std::string debug_dir;       // --debug-buffers
  std::string list_file;       // --list (batch)
  std::string root;            // --root (batch --list): outputs mirror the model paths under it
  int jobs = 1;                // -j (batch)
  bool timings = false;        // --timings (render): one JSON line of stage times on stderr
};

bool takesNoValue(const std::string& name) { return name == "invert" || name == "timings"; }

// Maps --kebab-case options to the parameter names of api/params.h.
engine::Result<Args> parseArgs(int argc, char** argv, int first) {
  Args a;
  for (int i = first; i < argc; ++i) {
    std::string arg = argv[i];
    auto need = [&](const std::string& name) -> engine::Result<std::string> {
      if (i + 1 >= argc) return engine::makeError(engine::ErrorCode::kInvalidParameter, "option " + name + " needs a value");
      return std::string(argv[++i]);
    };
    if (arg == "-o" || arg == "-j") {
      auto v = need(arg);
      if (!v) return std::move(v).error();
      if (arg == "-o") {
        a.output = *v;
      } else {
        try {
          a.jobs = std::stoi(*v);
        } catch (...) {
          a.jobs = 0;
        }
        if (a.jobs < 1 || a.jobs > 256)
          return engine::makeError(engine::ErrorCode::kInvalidParameter, "-j must be within [1, 256]");
      }
      continue;
    }
    if (arg.rfind("--", 0) != 0 || arg.size() == 2) {
      a.positional.push_back(arg);
      continue;
    }
    std::string name = arg.substr(2), value;
    bool has_value = false;
    if (auto eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      has_value = true;
    }
    for (char& c : name)
      if (c == '-') c = '_';
    if (name == "sizes") name = "size";
    if (name == "formats") name = "format";
    if (!has_value && !takesNoValue(name)) {
      auto v = need("--" + name);
      if (!v) return std::move(v).error();
      value = *v;
    }
    if (name == "debug_buffers") a.debug_dir = value;
    else if (name == "timings") a.timings = true;
    else if (name == "list") a.list_file = value;
    else if (name == "root") a.root = value;
    else a.params.emplace_back(name, value);
  }
  return a;
}

std::optional<engine::Format> formatFromPath(const std::string& path) {
  auto ends = [&](const char* s) {
    std::string e(s);
    return path.size() >= e.size() && path.compare(path.size() - e.size(), e.size(), e) == 0;
  };
  if (ends(".gray.png")) return engine::Format::kGray;
  if (ends(".png")) return engine::Format::kPng;
  if (ends(".svg")) return engine::Format::kSvg;
  if (ends(".json")) return engine::Format::kJson;
  return std::nullopt;
}

bool writeBytes(const fs::path& path, const std::string& bytes) {
  std::error_code ec;
  if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
  fs::path tmp = path;
  tmp += ".part";
  {
    std::ofstream out(tmp, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) return false;
  }
  fs::rename(tmp, path, ec);  // complete files only: a crash never leaves a truncated output
  return !ec;
}

std::string outputBytes(const engine::Analysis& analysis, const engine::Output& out) {
  if (out.request.format == engine::Format::kJson) return api::layoutJson(analysis, out).dump(1) + "\n";
  return std::string(out.bytes.begin(), out.bytes.end());
}

// What --timings reports about one job.
struct JobStats {
  std::vector<engine::StageTime> timings;
  size_t triangles = 0, patches = 0;
  int internal_width = 0, internal_height = 0;
};

struct Job {
  fs::path model;
  std::vector<engine::OutputRequest> requests;
  std::vector<fs::path> outputs;  // one per request
};

// Loads, analyses and writes every output of one model. Returns an error for the model.
engine::Status runJob(const Job& job, const api::RenderParams& params, unsigned render_threads,
                      const std::string& debug_dir, JobStats* stats) {
  engine::Limits limits;
  auto files = api::readModelFiles(job.model, limits.max_input_bytes);
  if (!files) return std::move(files).error();
  engine::AnalysisOptions options = api::analysisOptions(params);
  options.render.threads = render_threads;
  options.patches.threads = render_threads;
  options.render.normals = !debug_dir.empty();  // the normal and shaded debug images
  auto analysis = engine::Engine::analyse(files->input(), options, limits, engine::Deadline::never());
  if (!analysis) return std::move(analysis).error();
  for (const auto& w : analysis->report.warnings) std::fprintf(stderr, "bwthumb: warning: %s\n", w.c_str());
  if (!debug_dir.empty()) {
    const fs::path dir(debug_dir);
    const std::string stem = job.model.stem().string();
    const auto& b = analysis->buffers;
    const std::pair<const char*, std::vector<uint8_t>> images[] = {
        {"-triangles.png", engine::triangleIdPng(b)}, {"-components.png", engine::componentIdPng(b)},
        {"-depth.png", engine::depthPng(b)},          {"-normals.png", engine::normalPng(b)},
        {"-shaded.png", engine::shadedPng(b, analysis->camera)}, {"-patches.png", engine::patchPng(analysis->graph)},
    };
    for (const auto& [suffix, png] : images)
      if (!writeBytes(dir / (stem + suffix), std::string(png.begin(), png.end())))
        return engine::makeError(engine::ErrorCode::kInternal, "cannot write " + (dir / (stem + suffix)).string());
  }
  if (job.requests.empty()) return engine::Ok{};
  auto outputs = engine::Engine::renderAll(*analysis, job.requests, limits, engine::Deadline::never());
  if (!outputs) return std::move(outputs).error();
  if (stats) {
    stats->timings = analysis->timings;
    for (const auto& o : *outputs) stats->timings.insert(stats->timings.end(), o.timings.begin(), o.timings.end());
    stats->triangles = analysis->model.triangles.size();
    stats->patches = analysis->graph.patches.size();
    stats->internal_width = analysis->buffers.width;
    stats->internal_height = analysis->buffers.height;
  }
  for (size_t i = 0; i < outputs->size(); ++i)
    if (!writeBytes(job.outputs[i], outputBytes(*analysis, (*outputs)[i])))
      return engine::makeError(engine::ErrorCode::kInternal, "cannot write " + job.outputs[i].string());
  return engine::Ok{};
}

fs::path numberedOutput(const fs::path& base, const engine::OutputRequest& r, bool several) {
  if (!several) return base;
  std::string stem = base.string();
  if (auto f = formatFromPath(stem)) {
    std::string ext = api::formatExtension(*f);
    stem = stem.substr(0, stem.size() - ext.size());
  }
  std::string box = r.width == r.height ? std::to_string(r.width)
                                        : std::to_string(r.width) + "x" + std::to_string(r.height);
  return fs::path(stem + "-" + box + api::formatExtension(r.format));
}

int cmdInspect(int argc, char** argv) {
  auto args = parseArgs(argc, argv, 2);
  if (!args) return fail(args.error());
  if (args->positional.size() != 1) return fail("inspect takes exactly one MODEL");
  auto params = api::parseRenderParams(args->params);
  if (!params) return fail(params.error());
  engine::Limits limits;
  auto files = api::readModelFiles(args->positional[0], limits.max_input_bytes);
  if (!files) return fail(files.error());
  engine::LoadOptions lo;
  lo.scene = params->scene;
  auto t0 = std::chrono::steady_clock::now();
  auto soup = engine::loadGltf(files->input(), lo, limits);
  if (!soup) return fail(soup.error());
  auto model = engine::buildModel(*soup, {});
  if (!model) return fail(model.error());
  auto shapes = engine::findCongruentComponents(*model, {}, engine::Deadline::never());
  auto j = api::inspectJson(soup->report, *model, &shapes);
  j["file"] = args->positional[0];
  j["input_bytes"] = files->total_bytes;
  j["load_ms"] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::cout << j.dump(2) << "\n";
  return 0;
}

int cmdRender(int argc, char** argv) {
  auto args = parseArgs(argc, argv, 2);
  if (!args) return fail(args.error());
  if (args->positional.size() != 1) return fail("render takes exactly one MODEL");
  if (args->output.empty() && args->debug_dir.empty()) return fail("render needs -o OUT or --debug-buffers DIR");
  auto params = api::parseRenderParams(args->params);
  if (!params) return fail(params.error());
  if (params->formats.empty()) {
    if (args->output.empty()) params->formats.push_back(engine::Format::kPng);
    else if (auto f = formatFromPath(args->output)) params->formats.push_back(*f);
    else return fail("cannot tell the format from '" + args->output + "': use --format png|gray|svg|json");
  }
  Job job;
  job.model = args->positional[0];
  if (!args->output.empty()) {
    job.requests = api::outputRequests(*params, api::internalLongSide(*params));
    for (const auto& r : job.requests)
      job.outputs.push_back(numberedOutput(args->output, r, job.requests.size() > 1));
  }
  JobStats stats;
  auto ok = runJob(job, *params, 0, args->debug_dir, args->timings ? &stats : nullptr);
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

int cmdBatch(int argc, char** argv) {
  auto args = parseArgs(argc, argv, 2);
  if (!args) return fail(args.error());
  std::vector<fs::path> models;
  fs::path in_root, out_root;
  if (!args->list_file.empty()) {
    if (args->positional.size() != 1) return fail("batch --list FILE takes exactly one OUTDIR");
    out_root = args->positional[0];
    std::ifstream list(args->list_file);
    if (!list) return fail("cannot read list file " + args->list_file);
    for (std::string line; std::getline(list, line);) {
      while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
      if (!line.empty() && line[0] != '#') models.emplace_back(line);
    }
  } else {
    if (args->positional.size() != 2) return fail("batch takes INDIR OUTDIR");
    in_root = args->positional[0];
    out_root = args->positional[1];
    std::error_code ec;
    if (!fs::is_directory(in_root, ec)) return fail("not a folder: " + in_root.string());
    for (auto it = fs::recursive_directory_iterator(in_root, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec)) {
      auto ext = it->path().extension().string();
      if (it->is_regular_file() && (ext == ".gltf" || ext == ".glb")) models.push_back(it->path());
    }
    std::sort(models.begin(), models.end());
  }
  auto params = api::parseRenderParams(args->params);
  if (!params) return fail(params.error());
  if (params->formats.empty()) params->formats.push_back(engine::Format::kPng);
  if (params->sizes.empty() && !params->width && !params->scale) params->sizes = {256};
  const auto requests = api::outputRequests(*params, api::internalLongSide(*params));

  if (!args->root.empty() && args->list_file.empty()) return fail("--root goes with batch --list");
  const fs::path list_root = args->root.empty() ? fs::path() : fs::absolute(args->root).lexically_normal();
  // Output base per model: OUTDIR/<path under INDIR or --root, or the file name> without the
  // extension. Two models must never share one (Box.gltf and Box.glb, or one name in two folders):
  // that is refused before any work, naming both.
  std::vector<fs::path> bases;
  std::map<std::string, fs::path> owner;
  for (const auto& m : models) {
    fs::path rel;
    if (!in_root.empty()) {
      rel = fs::relative(m, in_root);
    } else if (!list_root.empty()) {
      rel = fs::absolute(m).lexically_normal().lexically_relative(list_root);
      if (rel.empty() || *rel.begin() == "..") return fail(m.string() + " is not under --root " + args->root);
    } else {
      rel = m.filename();
    }
    fs::path base = out_root / rel;
    base.replace_extension("");
    auto [it, fresh] = owner.emplace(base.string(), m);
    if (!fresh)
      return fail(it->second.string() + " and " + m.string() + " would write the same outputs " + base.string() +
                  "-*" + (in_root.empty() && list_root.empty() ? "; give --root DIR to name outputs by their path under DIR"
                                                               : "; keep one of them"));
    bases.push_back(base);
  }

  std::vector<Job> jobs;
  size_t skipped = 0;
  for (size_t k = 0; k < models.size(); ++k) {
    const fs::path& m = models[k];
    Job job;
    job.model = m;
    const fs::path& base = bases[k];
    bool all_exist = true;
    for (const auto& r : requests) {
      job.outputs.push_back(numberedOutput(base.string() + api::formatExtension(r.format), r, true));
      std::error_code ec;
      all_exist = all_exist && fs::is_regular_file(job.outputs.back(), ec);
    }
    job.requests = requests;
    if (all_exist) {  // resumable: outputs are written atomically, so existing ones are complete
      ++skipped;
      continue;
    }
    jobs.push_back(std::move(job));
  }

  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  const unsigned workers = static_cast<unsigned>(std::min<size_t>(args->jobs, std::max<size_t>(1, jobs.size())));
  const unsigned render_threads = std::max(1u, hw / workers);
  api::setMaxArenas(static_cast<int>(workers));  // one arena per concurrent job (main() set 1)
  std::atomic<size_t> next{0}, done{0};
  std::mutex mu;
  std::vector<std::pair<std::string, std::string>> failures;
  const bool tty = isatty(2);
  const auto start = std::chrono::steady_clock::now();
  auto progress = [&](const fs::path& current) {
    if (!tty) return;
    const size_t d = done.load(), n = jobs.size();
    const int bar = n ? static_cast<int>(30 * d / n) : 30;
    std::fprintf(stderr, "\r[%.*s%*s] %zu/%zu %-40.40s", bar, "==============================", 30 - bar, "", d, n,
                 current.filename().string().c_str());
  };
  std::vector<std::thread> pool;
  for (unsigned w = 0; w < workers; ++w)
    pool.emplace_back([&] {
      for (size_t i; (i = next.fetch_add(1)) < jobs.size();) {
        auto ok = runJob(jobs[i], *params, render_threads, "", nullptr);
        std::lock_guard<std::mutex> lock(mu);
        if (!ok) failures.emplace_back(jobs[i].model.string(), ok.error().public_message);
        ++done;
        progress(jobs[i].model);
      }
    });
  for (auto& t : pool) t.join();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (tty) std::fprintf(stderr, "\n");
  std::sort(failures.begin(), failures.end());
  for (const auto& [model, why] : failures) std::fprintf(stderr, "failed: %s: %s\n", model.c_str(), why.c_str());
  std::fprintf(stderr, "batch: %zu done, %zu failed, %zu skipped (already complete), %.2f s\n",
               jobs.size() - failures.size(), failures.size(), skipped, secs);
  return failures.empty() ? 0 : 1;
}

int cmdGallery(int argc, char** argv) {
  auto args = parseArgs(argc, argv, 2);
  if (!args) return fail(args.error());
  if (args->positional.size() != 2) return fail("gallery takes CORPUS OUTDIR");
  auto params = api::parseRenderParams(args->params);
  if (!params) return fail(params.error());
  std::vector<int> sizes = params->sizes.empty() ? std::vector<int>{64, 128, 256} : params->sizes;
  std::sort(sizes.begin(), sizes.end());
  params->sizes.clear();
  return cli::runGallery(args->positional[0], args->positional[1], sizes, *params);
}

}  // namespace

int main(int argc, char** argv) {
  // One arena: `render` runs one job whose helper threads (congruence beside the render, patch
  // bands) should allocate from the pre-grown main heap. `batch -j N` raises it to N.
  bwthumb::api::tuneAllocator({.max_arenas = 1});
  try {
    if (argc < 2) return fail(std::string("missing command\n") + kUsage);
    std::string cmd = argv[1];
    if (cmd == "inspect") return cmdInspect(argc, argv);
    if (cmd == "render") return cmdRender(argc, argv);
    if (cmd == "batch") return cmdBatch(argc, argv);
    if (cmd == "gallery") return cmdGallery(argc, argv);
    if (cmd == "--help" || cmd == "-h" || cmd == "help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    return fail("unknown command '" + cmd + "'\n" + kUsage);
  } catch (const std::bad_alloc&) {
    return fail("out of memory", 1);
  } catch (const std::exception& e) {
    return fail(std::string("internal error: ") + e.what(), 1);
  }
}
