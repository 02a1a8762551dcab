// SPDX-License-Identifier: GPL-3.0-or-later
#include "batch.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "args.h"
#include "bwthumb/api/model_files.h"
#include "bwthumb/api/process.h"
#include "job.h"
#include "manifest.h"
#include "redis_queue.h"
#include "usage.h"

namespace bwthumb::cli {

namespace fs = std::filesystem;

namespace {

constexpr int kQueueUnreachable = 3;

// Everything a model needs that is the same for the whole run.
struct Plan {
  api::RenderParams params;
  std::vector<engine::OutputRequest> requests;
  std::string options;  // canonical form, recorded in every manifest
  unsigned render_threads = 1;
};

enum class Outcome { kDone, kFailed, kSkipped };

struct ModelResult {
  Outcome outcome = Outcome::kFailed;
  std::string error;  // "CODE: reason" when failed
};

std::vector<fs::path> outputsFor(const fs::path& base, const std::vector<engine::OutputRequest>& requests) {
  std::vector<fs::path> out;
  for (const auto& r : requests) out.push_back(numberedOutput(base.string() + api::formatExtension(r.format), r, true));
  return out;
}

// The output base of a model: OUTDIR/<path under `root`>, or OUTDIR/<file name> when `root` is
// empty, without the extension. Fails when the model is not under a non-empty root.
engine::Result<fs::path> outputBase(const fs::path& model, const fs::path& root, const fs::path& out_root) {
  fs::path rel = model.filename();
  if (!root.empty()) {
    rel = fs::absolute(model).lexically_normal().lexically_relative(root);
    if (rel.empty() || *rel.begin() == ".." || rel == ".")
      return engine::makeError(engine::ErrorCode::kInvalidParameter, model.string() + " is not under --root " + root.string());
  }
  fs::path base = out_root / rel;
  base.replace_extension("");
  return base;
}

// Output bases of every model, refusing (before any work, naming both) two models that would write
// the same outputs anywhere in the list: a shard or a worker sees only part of it.
engine::Result<std::vector<fs::path>> outputBases(const std::vector<fs::path>& models, const fs::path& root,
                                                  const fs::path& out_root) {
  std::vector<fs::path> bases;
  std::map<std::string, fs::path> owner;
  for (const auto& m : models) {
    auto base = outputBase(m, root, out_root);
    if (!base) return std::move(base).error();
    auto [it, fresh] = owner.emplace(base->string(), m);
    if (!fresh)
      return engine::makeError(engine::ErrorCode::kInvalidParameter,
                               it->second.string() + " and " + m.string() + " would write the same outputs " +
                                   base->string() + "-*" +
                                   (root.empty() ? "; give --root DIR to name outputs by their path under DIR"
                                                 : "; keep one of them"));
    bases.push_back(std::move(base).value());
  }
  return bases;
}

engine::Result<std::vector<fs::path>> readList(const std::string& file) {
  std::ifstream list(file);
  if (!list) return engine::makeError(engine::ErrorCode::kInvalidParameter, "cannot read list file " + file);
  std::vector<fs::path> models;
  for (std::string line; std::getline(list, line);) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty() && line[0] != '#') models.emplace_back(line);
  }
  return models;
}

std::string failureText(const engine::Error& e) { return std::string(engine::errorCodeName(e.code)) + ": " + e.public_message; }

// Renders one model unless its manifest says the outputs are current; records the outcome in the
// manifest. With `guard_owner`, outputs recorded for another model path are not overwritten
// (queue mode, where the whole list is not known).
ModelResult processModel(const fs::path& model, const fs::path& base, const Plan& plan, bool guard_owner) {
  const fs::path mpath = manifestPath(base);
  const std::vector<fs::path> outputs = outputsFor(base, plan.requests);
  ModelManifest wanted;
  wanted.model = model.string();
  wanted.options = plan.options;
  wanted.engine = kEngineVersion;
  const auto recorded = readManifest(mpath);
  if (guard_owner && recorded && recorded->model != wanted.model)
    return {Outcome::kFailed, failureText(engine::makeError(engine::ErrorCode::kInvalidParameter,
                                                            "its outputs " + base.string() + "-* already belong to " +
                                                                recorded->model))};
  auto record = [&](ModelResult result) {
    std::string error;
    if (!writeManifest(mpath, wanted, &error))
      return ModelResult{Outcome::kFailed, failureText(engine::makeError(engine::ErrorCode::kInternal, error))};
    return result;
  };
  auto failed = [&](const engine::Error& e) {
    wanted.ok = false;
    wanted.error_code = engine::errorCodeName(e.code);
    wanted.error = e.public_message;
    return record({Outcome::kFailed, failureText(e)});
  };
  engine::Limits limits;
  auto files = api::readModelFiles(model, limits.max_input_bytes);
  if (!files) return failed(files.error());
  wanted.input_sha256 = inputSha256(*files);
  if (recorded && isCurrent(*recorded, wanted, outputs)) return {Outcome::kSkipped, ""};
  Job job{model, plan.requests, outputs};
  std::vector<std::string> hashes;
  auto ok = runJob(job, *files, plan.params, plan.render_threads, "", nullptr, &hashes);
  if (!ok) return failed(ok.error());
  wanted.ok = true;
  for (size_t i = 0; i < outputs.size(); ++i) {
    std::error_code ec;
    const auto size = fs::file_size(outputs[i], ec);
    wanted.outputs.push_back({outputs[i].filename().string(), hashes[i], ec ? 0 : static_cast<uint64_t>(size)});
  }
  return record({Outcome::kDone, ""});
}

std::string formatSeconds(double s) {
  if (!(s >= 0) || s > 1e7) return "?";
  const long long t = static_cast<long long>(s + 0.5);
  char buf[32];
  if (t >= 3600) std::snprintf(buf, sizeof buf, "%lldh%02lldm", t / 3600, t / 60 % 60);
  else if (t >= 60) std::snprintf(buf, sizeof buf, "%lldm%02llds", t / 60, t % 60);
  else std::snprintf(buf, sizeof buf, "%llds", t);
  return buf;
}

// Progress on stderr: on a terminal one line redrawn after each model and every second; otherwise
// (kubectl logs, files) a full line every `every_models` models and every `every_seconds`. Rate
// and ETA count the models rendered or failed (skipped ones cost nothing). Thread-safe.
class Progress {
 public:
  Progress(size_t total, int every_models, int every_seconds)
      : total_(total), every_models_(every_models), every_seconds_(every_seconds), tty_(isatty(2)),
        start_(std::chrono::steady_clock::now()), last_line_(start_) {
    ticker_ = std::thread([this] {
      std::unique_lock<std::mutex> lock(mu_);
      while (!stop_) {
        cv_.wait_for(lock, std::chrono::seconds(1));
        if (stop_) break;
        const auto now = std::chrono::steady_clock::now();
        if (tty_ || now - last_line_ >= std::chrono::seconds(every_seconds_)) printLocked(now);
      }
    });
  }
  ~Progress() { stop(); }

  void stop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stop_) return;
      stop_ = true;
    }
    cv_.notify_all();
    ticker_.join();
    if (tty_ && printed_) std::fputc('\n', stderr);
  }
  // Queue mode: the total is not known; `pending` is what the queue still holds.
  void setPending(long long pending) {
    std::lock_guard<std::mutex> lock(mu_);
    pending_ = pending;
  }
  void finished(Outcome o) {
    std::lock_guard<std::mutex> lock(mu_);
    ++(o == Outcome::kDone ? done_ : o == Outcome::kFailed ? failed_ : skipped_);
    if (tty_ || (done_ + failed_ + skipped_) % static_cast<size_t>(every_models_) == 0)
      printLocked(std::chrono::steady_clock::now());
  }
  size_t done() const { return done_; }
  size_t failed() const { return failed_; }
  size_t skipped() const { return skipped_; }
  double seconds() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }

 private:
  void printLocked(std::chrono::steady_clock::time_point now) {
    last_line_ = now;
    printed_ = true;
    const size_t finished = done_ + failed_ + skipped_;
    const double secs = std::chrono::duration<double>(now - start_).count();
    const double rate = secs > 0 ? static_cast<double>(done_ + failed_) / secs : 0;
    const double remaining = total_ ? static_cast<double>(total_ - finished) : static_cast<double>(pending_);
    const std::string eta = remaining == 0 ? "0s" : rate > 0 ? formatSeconds(remaining / rate) : "?";
    char head[96];
    if (total_) std::snprintf(head, sizeof head, "%zu/%zu models", finished, total_);
    else std::snprintf(head, sizeof head, "%zu models, %lld pending", finished, pending_);
    char line[320];
    std::snprintf(line, sizeof line, "batch: %s (%zu done, %zu failed, %zu skipped), %.2f models/s, ETA %s, %s elapsed",
                  head, done_, failed_, skipped_, rate, eta.c_str(), formatSeconds(secs).c_str());
    if (tty_) std::fprintf(stderr, "\r%-110s", line);
    else std::fprintf(stderr, "%s\n", line);
  }

  const size_t total_;
  const int every_models_, every_seconds_;
  const bool tty_;
  const std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_line_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false, printed_ = false;
  size_t done_ = 0, failed_ = 0, skipped_ = 0;
  long long pending_ = 0;
  std::thread ticker_;
};

// Prints the sorted failures and the summary line; the exit code when models failed is the caller's.
void printSummary(std::vector<std::pair<std::string, std::string>> failures, const Progress& progress) {
  std::sort(failures.begin(), failures.end());
  for (const auto& [model, why] : failures) std::fprintf(stderr, "failed: %s: %s\n", model.c_str(), why.c_str());
  std::fprintf(stderr, "batch: %zu done, %zu failed, %zu skipped (already complete), %.2f s\n", progress.done(),
               progress.failed(), progress.skipped(), progress.seconds());
}

engine::Result<std::pair<size_t, size_t>> parseShard(const std::string& text) {
  const auto slash = text.find('/');
  auto bad = engine::makeError(engine::ErrorCode::kInvalidParameter,
                               "--shard must be I/N with 0 <= I < N (got '" + text + "')");
  if (slash == std::string::npos) return bad;
  try {
    size_t a = 0, b = 0;
    const long long i = std::stoll(text.substr(0, slash), &a);
    const long long n = std::stoll(text.substr(slash + 1), &b);
    if (a != slash || b != text.size() - slash - 1 || n < 1 || i < 0 || i >= n) return bad;
    return std::pair<size_t, size_t>(static_cast<size_t>(i), static_cast<size_t>(n));
  } catch (...) {
    return bad;
  }
}

std::string defaultWorkerId() {
  std::string host;
  if (const char* h = std::getenv("HOSTNAME"); h && *h) host = h;  // the pod name in Kubernetes
  if (host.empty()) {
    char buf[256] = {};
    if (gethostname(buf, sizeof buf - 1) == 0) host = buf;
  }
  return (host.empty() ? "worker" : host) + "-" + std::to_string(getpid());
}

// Workers on a Redis queue (redis_queue.h) until it is drained. Returns the exit code.
int runQueue(const Args& args, const Plan& plan, const fs::path& root, const fs::path& out_root) {
  auto address = parseQueueUrl(args.queue);
  if (!address) return fail(address.error());
  const std::string id = args.worker_id.empty() ? defaultWorkerId() : args.worker_id;
  auto control = WorkQueue::connect(*address, id);
  if (!control) return fail(control.error().public_message, kQueueUnreachable);
  if (auto ok = (*control)->heartbeat(args.lease_seconds); !ok) return fail(ok.error().public_message, kQueueUnreachable);
  std::fprintf(stderr, "batch: worker %s on redis://%s:%d/%s, -j %d, lease %d s\n", id.c_str(), address->host.c_str(),
               address->port, address->key.c_str(), args.jobs, args.lease_seconds);

  std::mutex mu;
  std::condition_variable cv;
  bool stop = false;
  std::string fatal;  // the first queue error: the workers stop, the exit code says "unreachable"
  auto setFatal = [&](const std::string& why) {
    std::lock_guard<std::mutex> lock(mu);
    if (fatal.empty()) fatal = why;
  };
  // The heartbeat keeps this worker's items its own while it renders (a model may take longer
  // than the lease); its own connection, since hiredis contexts are not shared between threads.
  std::thread heartbeat([&] {
    std::unique_ptr<WorkQueue> conn;
    std::unique_lock<std::mutex> lock(mu);
    while (!stop) {
      cv.wait_for(lock, std::chrono::milliseconds(args.lease_seconds * 1000 / 3));
      if (stop) break;
      lock.unlock();
      if (!conn)
        if (auto c = WorkQueue::connect(*address, id)) conn = std::move(c).value();
      if (conn && !conn->heartbeat(args.lease_seconds)) conn.reset();  // reconnect next time
      lock.lock();
    }
  });

  Progress progress(0, args.progress_every, args.progress_seconds);
  if (auto pending = (*control)->pendingCount()) progress.setPending(*pending);
  std::vector<std::pair<std::string, std::string>> failures;
  std::vector<std::thread> pool;
  for (int w = 0; w < args.jobs; ++w)
    pool.emplace_back([&] {
      auto conn = WorkQueue::connect(*address, id);
      if (!conn) return setFatal(conn.error().public_message);
      WorkQueue& q = **conn;
      for (;;) {
        {
          std::lock_guard<std::mutex> lock(mu);
          if (!fatal.empty()) return;
        }
        auto item = q.take(1.0);
        if (!item) return setFatal(item.error().public_message);
        if (!*item) {  // nothing pending: take back a dead worker's items, or wait for the live ones
          auto reaped = q.reapDead();
          if (!reaped) return setFatal(reaped.error().public_message);
          auto pending = q.pendingCount();
          if (!pending) return setFatal(pending.error().public_message);
          auto held = q.heldByOthers();
          if (!held) return setFatal(held.error().public_message);
          if (*reaped > 0 || *pending > 0 || *held > 0) continue;
          return;
        }
        const fs::path model = fs::path(**item).is_absolute() ? fs::path(**item) : root / **item;
        ModelResult result;
        if (auto base = outputBase(model, root, out_root); !base) result = {Outcome::kFailed, failureText(base.error())};
        else result = processModel(model, *base, plan, true);
        std::optional<std::string> failure;
        if (result.outcome == Outcome::kFailed) failure = result.error;
        if (auto ok = q.finish(**item, failure); !ok) return setFatal(ok.error().public_message);
        if (auto pending = q.pendingCount()) progress.setPending(*pending);
        if (failure) {
          std::lock_guard<std::mutex> lock(mu);
          failures.emplace_back(**item, *failure);
        }
        progress.finished(result.outcome);
      }
    });
  for (auto& t : pool) t.join();
  {
    std::lock_guard<std::mutex> lock(mu);
    stop = true;
  }
  cv.notify_all();
  heartbeat.join();
  progress.stop();
  printSummary(failures, progress);
  if (!fatal.empty()) return fail(fatal + " (this worker's items go back to the queue when its lease expires)",
                                  kQueueUnreachable);
  if (auto ok = (*control)->deregister(); !ok) return fail(ok.error().public_message, kQueueUnreachable);
  return 0;
}

}  // namespace

int cmdBatch(int argc, char** argv) {
  auto args = parseArgs(argc, argv, 2);
  if (wantsHelp(args, kBatchUsage)) return 0;
  if (!args) return fail(args.error());
  std::vector<fs::path> models;
  fs::path in_root, out_root;
  const bool queue = !args->queue.empty();
  if (queue && !args->list_file.empty()) return fail("batch takes --queue or --list, not both");
  if (!args->shard.empty() && args->list_file.empty()) return fail("--shard goes with batch --list");
  if (queue) {
    if (args->positional.size() != 1) return fail("batch --queue URL takes exactly one OUTDIR");
    if (args->root.empty()) return fail("batch --queue needs --root DIR (outputs mirror the model paths under it)");
    out_root = args->positional[0];
  } else if (!args->list_file.empty()) {
    if (args->positional.size() != 1) return fail("batch --list FILE takes exactly one OUTDIR");
    out_root = args->positional[0];
    auto list = readList(args->list_file);
    if (!list) return fail(list.error());
    models = std::move(list).value();
  } else {
    if (args->positional.size() != 2) return fail("batch takes INDIR OUTDIR");
    in_root = args->positional[0];
    out_root = args->positional[1];
    std::error_code ec;
    if (!fs::is_directory(in_root, ec)) return fail("not a folder: " + in_root.string());
    for (auto it = fs::recursive_directory_iterator(in_root, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec)) {
      auto ext = it->path().extension().string();
      if (it->is_regular_file() && (ext == ".gltf" || ext == ".glb" ||
                                    engine::modelFormatFromFileName(ext) != engine::ModelFormat::kUnknown))
        models.push_back(it->path());
    }
    std::sort(models.begin(), models.end());
  }
  if (!args->root.empty() && args->list_file.empty() && !queue) return fail("--root goes with batch --list or --queue");
  Plan plan;
  auto params = api::parseRenderParams(args->params);
  if (!params) return fail(params.error());
  plan.params = std::move(params).value();
  if (plan.params.formats.empty()) plan.params.formats.push_back(engine::Format::kPng);
  if (plan.params.sizes.empty() && !plan.params.width && !plan.params.scale) plan.params.sizes = {256};
  plan.requests = api::outputRequests(plan.params, api::internalLongSide(plan.params));
  plan.options = api::canonicalParams(plan.params);

  const fs::path root = !in_root.empty() ? fs::absolute(in_root).lexically_normal()
                        : args->root.empty() ? fs::path()
                                             : fs::absolute(args->root).lexically_normal();
  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  if (queue) {
    const unsigned workers = static_cast<unsigned>(args->jobs);
    plan.render_threads = std::max(1u, hw / workers);
    api::setMaxArenas(static_cast<int>(workers));  // one arena per concurrent job (main() set 1)
    return runQueue(*args, plan, root, out_root);
  }

  std::pair<size_t, size_t> shard{0, 1};  // this shard's index, and the number of shards
  if (!args->shard.empty()) {
    auto parsed = parseShard(args->shard);
    if (!parsed) return fail(parsed.error());
    shard = *parsed;
  }
  auto bases = outputBases(models, root, out_root);  // over the whole list, not only this shard
  if (!bases) return fail(bases.error());
  std::vector<size_t> mine;  // indices of the models of this shard
  for (size_t k = shard.first; k < models.size(); k += shard.second) mine.push_back(k);

  const unsigned workers = static_cast<unsigned>(std::min<size_t>(args->jobs, std::max<size_t>(1, mine.size())));
  plan.render_threads = std::max(1u, hw / workers);
  api::setMaxArenas(static_cast<int>(workers));
  std::atomic<size_t> next{0};
  std::mutex mu;
  std::vector<std::pair<std::string, std::string>> failures;
  Progress progress(mine.size(), args->progress_every, args->progress_seconds);
  std::vector<std::thread> pool;
  for (unsigned w = 0; w < workers; ++w)
    pool.emplace_back([&] {
      for (size_t i; (i = next.fetch_add(1)) < mine.size();) {
        const size_t k = mine[i];
        const ModelResult result = processModel(models[k], (*bases)[k], plan, false);
        if (result.outcome == Outcome::kFailed) {
          std::lock_guard<std::mutex> lock(mu);
          failures.emplace_back(models[k].string(), result.error);
        }
        progress.finished(result.outcome);
      }
    });
  for (auto& t : pool) t.join();
  progress.stop();
  const bool any_failed = !failures.empty();
  printSummary(std::move(failures), progress);
  return any_failed ? 1 : 0;
}

int cmdQueue(int argc, char** argv) {
  auto args = parseArgs(argc, argv, 2);
  if (wantsHelp(args, kQueueUsage)) return 0;
  if (!args) return fail(args.error());
  if (args->positional.size() != 2 || (args->positional[0] != "push" && args->positional[0] != "status"))
    return fail("queue takes push URL --list FILE [--root DIR], or status URL");
  auto address = parseQueueUrl(args->positional[1]);
  if (!address) return fail(address.error());
  auto q = WorkQueue::connect(*address, defaultWorkerId());
  if (!q) return fail(q.error().public_message, kQueueUnreachable);
  if (args->positional[0] == "status") {
    auto s = (*q)->status();
    if (!s) return fail(s.error().public_message, kQueueUnreachable);
    std::printf("pending %lld\nprocessing %lld\nfailed %zu\n", s->pending, s->processing, s->failed.size());
    for (const auto& w : s->workers) std::printf("worker %s\n", w.c_str());
    for (const auto& [model, why] : s->failed) std::printf("failed: %s: %s\n", model.c_str(), why.c_str());
    return 0;
  }
  if (args->list_file.empty()) return fail("queue push needs --list FILE");
  auto list = readList(args->list_file);
  if (!list) return fail(list.error());
  const fs::path root = args->root.empty() ? fs::path() : fs::absolute(args->root).lexically_normal();
  if (auto bases = outputBases(*list, root, fs::path()); !bases) return fail(bases.error());
  std::vector<std::string> items;
  for (const auto& m : *list) items.push_back(m.string());
  if (!args->once.empty()) {
    auto filled = (*q)->fillOnce(items, args->once);
    if (!filled) return fail(filled.error().public_message, kQueueUnreachable);
    if (!*filled) std::fprintf(stderr, "queue: %s was already filled for %s; nothing pushed\n", address->key.c_str(), args->once.c_str());
    else std::fprintf(stderr, "queue: filled %s with %lld models for %s\n", address->key.c_str(), **filled, args->once.c_str());
    return 0;
  }
  auto length = (*q)->push(items);
  if (!length) return fail(length.error().public_message, kQueueUnreachable);
  std::fprintf(stderr, "queue: pushed %zu models; %s now holds %lld\n", items.size(), address->key.c_str(), *length);
  return 0;
}

}  // namespace bwthumb::cli
