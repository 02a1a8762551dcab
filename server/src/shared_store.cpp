// SPDX-License-Identifier: GPL-3.0-or-later
#include "shared_store.h"

#include <hiredis/hiredis.h>

#include <cstdio>
#include <ctime>

namespace bwthumb::server {

namespace {

timeval toTimeval(std::chrono::milliseconds ms) {
  return timeval{static_cast<time_t>(ms.count() / 1000), static_cast<suseconds_t>((ms.count() % 1000) * 1000)};
}

RedisReply convert(const redisReply* x) {
  RedisReply out;
  switch (x->type) {
    case REDIS_REPLY_STRING: out.type = RedisReply::Type::kString; break;
    case REDIS_REPLY_STATUS: out.type = RedisReply::Type::kStatus; break;
    case REDIS_REPLY_ERROR: out.type = RedisReply::Type::kError; break;
    case REDIS_REPLY_INTEGER: out.type = RedisReply::Type::kInteger; break;
    case REDIS_REPLY_ARRAY: out.type = RedisReply::Type::kArray; break;
    default: out.type = RedisReply::Type::kNil; break;
  }
  if (x->type == REDIS_REPLY_STRING || x->type == REDIS_REPLY_STATUS || x->type == REDIS_REPLY_ERROR)
    out.str.assign(x->str, x->len);
  if (x->type == REDIS_REPLY_INTEGER) out.integer = x->integer;
  if (x->type == REDIS_REPLY_ARRAY)
    for (size_t i = 0; i < x->elements; ++i) out.elements.push_back(convert(x->element[i]));
  return out;
}

}  // namespace

// (No <regex> here: it tripled this file's compile time.)
engine::Result<SharedStoreAddress> parseRedisUrl(const std::string& url) {
  auto bad = [&](const std::string& why) {
    return engine::makeError(engine::ErrorCode::kInvalidParameter, why + " (got '" + url + "')");
  };
  auto digits = [](const std::string& s, size_t max_len) {
    return !s.empty() && s.size() <= max_len && s.find_first_not_of("0123456789") == std::string::npos;
  };
  const std::string scheme = "redis://";
  if (url.compare(0, scheme.size(), scheme) != 0) return bad("must be redis://HOST[:PORT][/DB]");
  std::string rest = url.substr(scheme.size());
  if (!rest.empty() && rest.back() == '/') rest.pop_back();
  std::string path;
  if (const size_t slash = rest.find('/'); slash != std::string::npos) {
    path = rest.substr(slash + 1);
    rest = rest.substr(0, slash);
    if (!digits(path, 2)) return bad("the database after '/' must be a number");
  }
  SharedStoreAddress a;
  std::string port;
  if (!rest.empty() && rest.front() == '[') {  // [IPv6]
    const size_t close = rest.find(']');
    if (close == std::string::npos || close < 2) return bad("must be redis://HOST[:PORT][/DB]");
    a.host = rest.substr(1, close - 1);
    if (a.host.find_first_not_of("0123456789abcdefABCDEF:") != std::string::npos) return bad("bad IPv6 address");
    rest = rest.substr(close + 1);
    if (!rest.empty()) {
      if (rest.front() != ':') return bad("must be redis://HOST[:PORT][/DB]");
      port = rest.substr(1);
      if (port.empty()) return bad("empty port");
    }
  } else {
    const size_t colon = rest.find(':');
    a.host = rest.substr(0, colon);
    if (colon != std::string::npos) {
      port = rest.substr(colon + 1);
      if (port.empty()) return bad("empty port");
    }
    static const char kHostChars[] = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789.-";
    if (a.host.empty() || a.host.find_first_not_of(kHostChars) != std::string::npos)
      return bad("must be redis://HOST[:PORT][/DB] with a host name or address (no user or password)");
  }
  if (!port.empty()) {
    if (!digits(port, 5)) return bad("the port must be a number");
    a.port = std::stoi(port);
  }
  if (a.port < 1 || a.port > 65535) return bad("port must be within [1, 65535]");
  if (!path.empty()) a.db = std::stoi(path);
  if (a.db > 15) return bad("database must be within [0, 15]");
  return a;
}

struct SharedStore::Conn {
  redisContext* ctx = nullptr;
  uint64_t generation = 0;
  ~Conn() {
    if (ctx) redisFree(ctx);
  }
};

SharedStore::SharedStore(SharedStoreOptions options) : options_(std::move(options)) {
  std::string why;
  if (auto c = connect(&why)) {
    up_ = true;
    release(std::move(c));
  } else {
    downs_++;
    warn("warning", "shared_store_down", "cannot connect (" + why + "): serving local-only until it answers", describe());
  }
  reconnector_ = std::thread([this] { reconnectLoop(); });
}

SharedStore::~SharedStore() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (reconnector_.joinable()) reconnector_.join();
}

std::string SharedStore::describe() const {
  return "redis://" + options_.address.host + ":" + std::to_string(options_.address.port) + "/" +
         std::to_string(options_.address.db);
}

void SharedStore::warn(const std::string& level, const std::string& event, const std::string& detail,
                       const std::string& where) {
  const std::time_t now = std::time(nullptr);
  std::tm g{};
  gmtime_r(&now, &g);
  char ts[32];
  std::strftime(ts, sizeof ts, "%Y-%m-%dT%H:%M:%SZ", &g);
  // A JSON line (hand-written: nlohmann::json here doubled this file's compile time).
  auto quoted = [](const std::string& v) {
    std::string out = "\"";
    for (unsigned char ch : v) {
      if (ch == '"' || ch == '\\') out += '\\';
      out += ch < 0x20 || ch >= 0x7f ? '?' : static_cast<char>(ch);
    }
    return out + "\"";
  };
  const std::string line = "{\"detail\":" + quoted(detail) + ",\"event\":" + quoted(event) + ",\"level\":" +
                           quoted(level) + ",\"redis\":" + quoted(where) + ",\"time\":" + quoted(ts) + "}";
  std::fprintf(stderr, "%s\n", line.c_str());
  std::fflush(stderr);
}

std::unique_ptr<SharedStore::Conn> SharedStore::connect(std::string* why) const {
  redisContext* ctx = redisConnectWithTimeout(options_.address.host.c_str(), options_.address.port, toTimeval(options_.timeout));
  if (ctx == nullptr || ctx->err) {
    *why = ctx ? ctx->errstr : "out of memory";
    if (ctx) redisFree(ctx);
    return nullptr;
  }
  redisSetTimeout(ctx, toTimeval(options_.timeout));
  auto c = std::make_unique<Conn>();
  c->ctx = ctx;
  const std::string select = "SELECT " + std::to_string(options_.address.db);
  auto* r = static_cast<redisReply*>(redisCommand(ctx, options_.address.db ? select.c_str() : "PING"));
  if (r == nullptr || r->type == REDIS_REPLY_ERROR) {
    *why = r ? std::string(r->str, r->len) : (ctx->err ? ctx->errstr : "no reply");
    if (r) freeReplyObject(r);
    return nullptr;
  }
  freeReplyObject(r);
  return c;
}

std::unique_ptr<SharedStore::Conn> SharedStore::acquire() {
  uint64_t gen = 0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!up_.load()) return nullptr;
    if (!idle_.empty()) {
      auto c = std::move(idle_.back());
      idle_.pop_back();
      return c;
    }
    gen = generation_;
  }
  std::string why;
  auto c = connect(&why);
  if (!c) {
    markDown(why);
    return nullptr;
  }
  c->generation = gen;
  return c;
}

void SharedStore::release(std::unique_ptr<Conn> c) {
  std::lock_guard<std::mutex> lock(mu_);
  if (c->generation == generation_ && up_.load() && idle_.size() < options_.max_idle) idle_.push_back(std::move(c));
}

void SharedStore::markDown(const std::string& why) {
  io_errors_++;
  std::vector<std::unique_ptr<Conn>> drop;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!up_.exchange(false)) return;  // already down: the one warning was written
    generation_++;
    drop.swap(idle_);
    downs_++;
  }
  cv_.notify_all();
  warn("warning", "shared_store_down", why + ": serving local-only until it answers again", describe());
}

void SharedStore::reconnectLoop() {
  std::unique_lock<std::mutex> lock(mu_);
  auto delay = options_.retry;
  while (!stop_) {
    if (up_.load()) {
      delay = options_.retry;
      cv_.wait(lock, [&] { return stop_ || !up_.load(); });
      continue;
    }
    if (cv_.wait_for(lock, delay, [&] { return stop_; })) break;
    lock.unlock();
    std::string why;
    auto c = connect(&why);
    lock.lock();
    if (!c) {
      delay = std::min(delay * 2, options_.retry * 16);
      continue;
    }
    c->generation = generation_;
    idle_.push_back(std::move(c));
    up_ = true;
    reconnects_++;
    lock.unlock();
    warn("info", "shared_store_up", "reconnected: sharing resumes", describe());
    lock.lock();
  }
}

std::optional<RedisReply> SharedStore::command(const std::vector<std::string>& argv) {
  auto c = acquire();
  if (!c) return std::nullopt;
  std::vector<const char*> args;
  std::vector<size_t> lens;
  for (const auto& a : argv) {
    args.push_back(a.data());
    lens.push_back(a.size());
  }
  auto* r = static_cast<redisReply*>(redisCommandArgv(c->ctx, static_cast<int>(args.size()), args.data(), lens.data()));
  if (r == nullptr) {
    const std::string why = argv[0] + ": " + (c->ctx->err ? c->ctx->errstr : "no reply");
    c.reset();
    markDown(why);
    return std::nullopt;
  }
  RedisReply out = convert(r);
  freeReplyObject(r);
  if (out.isError()) reply_errors_++;
  release(std::move(c));
  return out;
}

std::optional<std::string> SharedStore::get(const std::string& k) {
  auto r = command({"GET", k});
  if (!r || r->type != RedisReply::Type::kString) return std::nullopt;
  return std::move(r->str);
}

bool SharedStore::set(const std::string& k, const std::string& value, std::chrono::milliseconds ttl, bool only_if_absent) {
  std::vector<std::string> argv{"SET", k, value};
  if (ttl.count() > 0) {
    argv.push_back("PX");
    argv.push_back(std::to_string(ttl.count()));
  }
  if (only_if_absent) argv.push_back("NX");
  auto r = command(argv);
  return r && !r->isError();
}

bool SharedStore::del(const std::vector<std::string>& keys) {
  std::vector<std::string> argv{"DEL"};
  argv.insert(argv.end(), keys.begin(), keys.end());
  auto r = command(argv);
  return r && !r->isError();
}

std::string SharedStore::metricsText() const {
  std::string out;
  out += "# HELP bwthumb_shared_store_up 1 while the shared store (redis_url) answers, 0 while serving local-only.\n"
         "# TYPE bwthumb_shared_store_up gauge\nbwthumb_shared_store_up " + std::string(up() ? "1" : "0") + "\n";
  out += "# HELP bwthumb_shared_store_errors_total Shared-store failures: io (connection lost or timeout: local-only), "
         "reply (an error reply).\n# TYPE bwthumb_shared_store_errors_total counter\n"
         "bwthumb_shared_store_errors_total{kind=\"io\"} " + std::to_string(io_errors_.load()) + "\n"
         "bwthumb_shared_store_errors_total{kind=\"reply\"} " + std::to_string(reply_errors_.load()) + "\n";
  out += "# HELP bwthumb_shared_store_outages_total Times the shared store went down.\n"
         "# TYPE bwthumb_shared_store_outages_total counter\nbwthumb_shared_store_outages_total " +
         std::to_string(downs_.load()) + "\n";
  out += "# HELP bwthumb_shared_store_reconnects_total Times the shared store came back.\n"
         "# TYPE bwthumb_shared_store_reconnects_total counter\nbwthumb_shared_store_reconnects_total " +
         std::to_string(reconnects_.load()) + "\n";
  return out;
}

}  // namespace bwthumb::server
