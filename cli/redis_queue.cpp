// SPDX-License-Identifier: GPL-3.0-or-later
#include "redis_queue.h"

#include <hiredis/hiredis.h>

#include <algorithm>
#include <cmath>
#include <regex>

namespace bwthumb::cli {

namespace {

redisContext* rc(void* p) { return static_cast<redisContext*>(p); }

engine::Error queueError(const std::string& message) { return engine::makeError(engine::ErrorCode::kInternal, message); }

}  // namespace

struct WorkQueue::Reply {
  int type = REDIS_REPLY_NIL;
  std::string str;
  long long integer = 0;
  std::vector<Reply> elements;
};

engine::Result<QueueAddress> parseQueueUrl(const std::string& url) {
  static const std::regex kUrl(R"(redis://([A-Za-z0-9.\-]+|\[[0-9A-Fa-f:]+\])(?::(\d{1,5}))?/([A-Za-z0-9_.:/\-]+))");
  std::smatch m;
  if (!std::regex_match(url, m, kUrl))
    return engine::makeError(engine::ErrorCode::kInvalidParameter,
                             "--queue must be redis://HOST[:PORT]/KEY (got '" + url + "')");
  QueueAddress a;
  a.host = m[1].str();
  if (a.host.front() == '[') a.host = a.host.substr(1, a.host.size() - 2);
  if (m[2].matched) a.port = std::stoi(m[2].str());
  if (a.port < 1 || a.port > 65535)
    return engine::makeError(engine::ErrorCode::kInvalidParameter, "--queue port must be within [1, 65535]");
  a.key = m[3].str();
  return a;
}

engine::Result<std::unique_ptr<WorkQueue>> WorkQueue::connect(const QueueAddress& address, const std::string& worker_id) {
  const timeval connect_timeout{5, 0};
  redisContext* c = redisConnectWithTimeout(address.host.c_str(), address.port, connect_timeout);
  if (c == nullptr || c->err) {
    std::string why = c ? c->errstr : "out of memory";
    if (c) redisFree(c);
    return queueError("cannot connect to redis://" + address.host + ":" + std::to_string(address.port) + ": " + why);
  }
  const timeval io_timeout{30, 0};  // longer than any blocking wait below
  redisSetTimeout(c, io_timeout);
  return std::unique_ptr<WorkQueue>(new WorkQueue(c, address, worker_id));
}

WorkQueue::WorkQueue(void* ctx, QueueAddress address, std::string worker_id)
    : ctx_(ctx), address_(std::move(address)), id_(std::move(worker_id)) {}

WorkQueue::~WorkQueue() { redisFree(rc(ctx_)); }

engine::Result<WorkQueue::Reply> WorkQueue::command(const std::vector<std::string>& argv) {
  std::vector<const char*> args;
  std::vector<size_t> lens;
  for (const auto& a : argv) {
    args.push_back(a.data());
    lens.push_back(a.size());
  }
  auto* r = static_cast<redisReply*>(redisCommandArgv(rc(ctx_), static_cast<int>(args.size()), args.data(), lens.data()));
  const std::string where = "redis://" + address_.host + ":" + std::to_string(address_.port) + " " + argv[0];
  if (r == nullptr) return queueError(where + ": " + (rc(ctx_)->err ? rc(ctx_)->errstr : "no reply"));
  auto convert = [](const redisReply* x, auto&& self) -> Reply {
    Reply out;
    out.type = x->type;
    if (x->type == REDIS_REPLY_STRING || x->type == REDIS_REPLY_STATUS || x->type == REDIS_REPLY_ERROR)
      out.str.assign(x->str, x->len);
    if (x->type == REDIS_REPLY_INTEGER) out.integer = x->integer;
    if (x->type == REDIS_REPLY_ARRAY)
      for (size_t i = 0; i < x->elements; ++i) out.elements.push_back(self(x->element[i], self));
    return out;
  };
  Reply out = convert(r, convert);
  freeReplyObject(r);
  if (out.type == REDIS_REPLY_ERROR) return queueError(where + ": " + out.str);
  return out;
}

engine::Result<long long> WorkQueue::rpushAll(const std::string& key, const std::vector<std::string>& items) {
  constexpr size_t kBatch = 1000;  // arguments per RPUSH
  for (size_t i = 0; i < items.size(); i += kBatch) {
    std::vector<std::string> argv{"RPUSH", key};
    argv.insert(argv.end(), items.begin() + static_cast<std::ptrdiff_t>(i),
                items.begin() + static_cast<std::ptrdiff_t>(std::min(items.size(), i + kBatch)));
    if (auto r = command(argv); !r) return std::move(r).error();
  }
  auto r = command({"LLEN", key});
  if (!r) return std::move(r).error();
  return r->integer;
}

engine::Result<long long> WorkQueue::push(const std::vector<std::string>& items) { return rpushAll(address_.key, items); }

engine::Result<std::optional<long long>> WorkQueue::fillOnce(const std::vector<std::string>& items,
                                                              const std::string& once_id) {
  const std::string filled = address_.key + ":filled";
  if (auto r = command({"GET", filled}); !r) return std::move(r).error();
  else if (r->type == REDIS_REPLY_STRING && r->str == once_id) return std::optional<long long>();
  const std::string tmp = address_.key + ":filling:" + id_;
  if (auto r = command({"DEL", tmp}); !r) return std::move(r).error();
  if (auto r = rpushAll(tmp, items); !r) return std::move(r).error();
  static constexpr const char* kScript =
      "if redis.call('GET', KEYS[2]) == ARGV[1] then redis.call('DEL', KEYS[3]) return -1 end "
      "if redis.call('EXISTS', KEYS[3]) == 1 then redis.call('RENAME', KEYS[3], KEYS[1]) "
      "else redis.call('DEL', KEYS[1]) end "
      "redis.call('SET', KEYS[2], ARGV[1]) "
      "return redis.call('LLEN', KEYS[1])";
  auto r = command({"EVAL", kScript, "3", address_.key, filled, tmp, once_id});
  if (!r) return std::move(r).error();
  if (r->integer < 0) return std::optional<long long>();
  return std::optional<long long>(r->integer);
}

engine::Status WorkQueue::heartbeat(int lease_seconds) {
  if (auto r = command({"SET", leaseKey(id_), "1", "EX", std::to_string(lease_seconds)}); !r) return std::move(r).error();
  if (auto r = command({"SADD", workersKey(), id_}); !r) return std::move(r).error();
  return engine::Ok{};
}

engine::Result<std::optional<std::string>> WorkQueue::take(double wait_seconds) {
  char timeout[32];
  std::snprintf(timeout, sizeof timeout, "%.3f", std::max(0.001, wait_seconds));
  auto r = command({"BLMOVE", address_.key, processingKey(id_), "LEFT", "RIGHT", timeout});
  if (!r) return std::move(r).error();
  if (r->type != REDIS_REPLY_STRING) return std::optional<std::string>();
  return std::optional<std::string>(r->str);
}

engine::Status WorkQueue::finish(const std::string& item, const std::optional<std::string>& failure) {
  auto r = failure ? command({"HSET", failedKey(), item, *failure}) : command({"HDEL", failedKey(), item});
  if (!r) return std::move(r).error();
  if (auto d = command({"LREM", processingKey(id_), "1", item}); !d) return std::move(d).error();
  return engine::Ok{};
}

engine::Result<std::vector<std::string>> WorkQueue::otherWorkers() {
  auto members = command({"SMEMBERS", workersKey()});
  if (!members) return std::move(members).error();
  std::vector<std::string> ids;
  for (const auto& m : members->elements)
    if (m.str != id_) ids.push_back(m.str);
  return ids;
}

engine::Result<long long> WorkQueue::reapDead() {
  auto others = otherWorkers();
  if (!others) return std::move(others).error();
  long long moved = 0;
  for (const auto& id : *others) {
    auto alive = command({"EXISTS", leaseKey(id)});
    if (!alive) return std::move(alive).error();
    if (alive->integer) continue;
    for (;;) {  // one item at a time, atomically: concurrent reapers never lose or double an item
      auto r = command({"LMOVE", processingKey(id), address_.key, "RIGHT", "LEFT"});
      if (!r) return std::move(r).error();
      if (r->type != REDIS_REPLY_STRING) break;
      ++moved;
    }
    if (auto r = command({"SREM", workersKey(), id}); !r) return std::move(r).error();
  }
  return moved;
}

engine::Result<long long> WorkQueue::heldByOthers() {
  auto others = otherWorkers();
  if (!others) return std::move(others).error();
  long long held = 0;
  for (const auto& id : *others) {
    auto n = command({"LLEN", processingKey(id)});
    if (!n) return std::move(n).error();
    held += n->integer;
  }
  return held;
}

engine::Result<long long> WorkQueue::pendingCount() {
  auto r = command({"LLEN", address_.key});
  if (!r) return std::move(r).error();
  return r->integer;
}

engine::Status WorkQueue::deregister() {
  if (auto r = command({"SREM", workersKey(), id_}); !r) return std::move(r).error();
  if (auto r = command({"DEL", leaseKey(id_)}); !r) return std::move(r).error();
  return engine::Ok{};
}

engine::Result<WorkQueue::Snapshot> WorkQueue::status() {
  Snapshot s;
  auto pending = pendingCount();
  if (!pending) return std::move(pending).error();
  s.pending = *pending;
  auto members = command({"SMEMBERS", workersKey()});
  if (!members) return std::move(members).error();
  for (const auto& m : members->elements) {
    auto n = command({"LLEN", processingKey(m.str)});
    if (!n) return std::move(n).error();
    auto alive = command({"EXISTS", leaseKey(m.str)});
    if (!alive) return std::move(alive).error();
    s.processing += n->integer;
    s.workers.push_back(m.str + " (" + (alive->integer ? "alive" : "lease expired") + "): " +
                        std::to_string(n->integer) + " held");
  }
  std::sort(s.workers.begin(), s.workers.end());
  auto failed = command({"HGETALL", failedKey()});
  if (!failed) return std::move(failed).error();
  for (size_t i = 0; i + 1 < failed->elements.size(); i += 2)
    s.failed.emplace_back(failed->elements[i].str, failed->elements[i + 1].str);
  std::sort(s.failed.begin(), s.failed.end());
  return s;
}

}  // namespace bwthumb::cli
