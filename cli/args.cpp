// SPDX-License-Identifier: GPL-3.0-or-later
#include "args.h"

#include <cstdio>

#include "bwthumb/api/errors.h"
#include "bwthumb/api/param_table.h"

namespace bwthumb::cli {

namespace {

// Flags without a value: the table's booleans (--invert) and the CLI's own.
bool takesNoValue(const std::string& name) {
  if (name == "timings" || name == "help") return true;
  const api::ParamSpec* spec = api::findParam(name);
  return spec && spec->type == api::ParamType::kBoolean;
}

engine::Result<int> intOption(const std::string& name, const std::string& value, int lo, int hi) {
  int v = lo - 1;
  try {
    size_t used = 0;
    v = std::stoi(value, &used);
    if (used != value.size()) v = lo - 1;
  } catch (...) {
  }
  if (v < lo || v > hi)
    return engine::makeError(engine::ErrorCode::kInvalidParameter, name + " must be an integer within [" +
                                                                       std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return v;
}

}  // namespace

engine::Result<Args> parseArgs(int argc, char** argv, int first) {
  Args a;
  for (int i = first; i < argc; ++i) {
    std::string arg = argv[i];
    auto need = [&](const std::string& name) -> engine::Result<std::string> {
      if (i + 1 >= argc) return engine::makeError(engine::ErrorCode::kInvalidParameter, "option " + name + " needs a value");
      return std::string(argv[++i]);
    };
    if (arg == "-h") {
      a.help = true;
      continue;
    }
    if (arg == "-f") {  // short for --format
      auto v = need(arg);
      if (!v) return std::move(v).error();
      a.params.emplace_back("format", *v);
      continue;
    }
    if (arg == "-o" || arg == "-j") {
      auto v = need(arg);
      if (!v) return std::move(v).error();
      if (arg == "-o") {
        a.output = *v;
      } else {
        auto j = intOption("-j", *v, 1, 256);
        if (!j) return std::move(j).error();
        a.jobs = *j;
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
    auto number = [&](int* out, int lo, int hi) -> engine::Status {
      auto v = intOption("--" + name, value, lo, hi);
      if (!v) return std::move(v).error();
      *out = *v;
      return engine::Ok{};
    };
    engine::Status ok = engine::Ok{};
    if (name == "help") a.help = true;
    else if (name == "debug_buffers") a.debug_dir = value;
    else if (name == "timings") a.timings = true;
    else if (name == "list") a.list_file = value;
    else if (name == "root") a.root = value;
    else if (name == "shard") a.shard = value;
    else if (name == "queue") a.queue = value;
    else if (name == "worker_id") a.worker_id = value;
    else if (name == "once") a.once = value;
    else if (name == "lease_seconds") ok = number(&a.lease_seconds, 2, 3600);
    else if (name == "progress_every") ok = number(&a.progress_every, 1, 1000000);
    else if (name == "progress_seconds") ok = number(&a.progress_seconds, 1, 86400);
    else a.params.emplace_back(name, value);
    if (!ok) return std::move(ok).error();
  }
  return a;
}

bool wantsHelp(const engine::Result<Args>& args, const char* usage) {
  if (!args || !args->help) return false;
  std::fputs(usage, stdout);
  return true;
}

int fail(const std::string& message, int code) {
  std::fprintf(stderr, "bwthumb: %s\n", message.c_str());
  return code;
}

int fail(const engine::Error& e) { return fail(e.public_message, api::exitCodeFor(e.code)); }

std::optional<engine::Format> formatFromPath(const std::string& path) {
  auto ends = [&](const char* s) {
    std::string e(s);
    return path.size() >= e.size() && path.compare(path.size() - e.size(), e.size(), e) == 0;
  };
  if (ends(".gray.png")) return engine::Format::kGray;
  if (ends(".png")) return engine::Format::kPng;
  if (ends(".svg")) return engine::Format::kSvg;
  if (ends(".json")) return engine::Format::kJson;
  if (ends(".glb")) return engine::Format::kGlb;
  return std::nullopt;
}

}  // namespace bwthumb::cli
