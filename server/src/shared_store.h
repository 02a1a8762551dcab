// SPDX-License-Identifier: GPL-3.0-or-later
// The store several instances share (config redis_url): a Redis server over hiredis, used as the
// second level of the result cache (ResultCache), the model index (ModelStore) and the job queue
// and records (JobStore). docs/deploy.md, "Several instances sharing Redis", lists the keys.
//
// Availability contract: the store is best-effort. Every call returns at once with "unavailable"
// (nullopt / false) while the store is down, and otherwise waits at most `timeout` per socket read
// or write (connect included), so an HTTP thread never blocks longer on Redis. The first I/O
// error marks the store down: one warning line on stderr, bwthumb_shared_store_up 0, every pooled
// connection dropped; a background thread then tries to reconnect (each try bounded by `timeout`,
// tries spaced `retry`, doubling up to 16 x `retry`) and, once PING answers, marks it up again
// (one info line). An error reply (OOM, wrong type) is not an outage: the call fails, the error
// is counted, the store stays up. Thread-safe: connections come from a pool, one per caller.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "bwthumb/core/result.h"

namespace bwthumb::server {

struct SharedStoreAddress {
  std::string host;
  int port = 6379;
  int db = 0;  // SELECT db after connecting
};

// redis://HOST[:PORT][/DB] (HOST a name, IPv4 or [IPv6]; DB 0..15). kInvalidParameter otherwise.
engine::Result<SharedStoreAddress> parseRedisUrl(const std::string& url);

struct SharedStoreOptions {
  SharedStoreAddress address;
  std::chrono::milliseconds timeout{250};  // connect and per socket read/write (redis_timeout_ms)
  std::chrono::milliseconds retry{500};    // first reconnect delay; doubles up to 16x
  std::string prefix = "bwthumb";          // every key starts with PREFIX ':' (redis_prefix)
  size_t max_idle = 8;                     // pooled idle connections kept
};

// One Redis reply (the subset the callers use).
struct RedisReply {
  enum class Type { kNil, kString, kInteger, kArray, kStatus, kError };
  Type type = Type::kNil;
  std::string str;  // string, status or error text
  long long integer = 0;
  std::vector<RedisReply> elements;
  bool isError() const { return type == Type::kError; }
};

class SharedStore {
 public:
  // Connects once (bounded by options.timeout); unreachable is not fatal: the store starts down
  // (one warning) and the reconnect thread keeps trying.
  explicit SharedStore(SharedStoreOptions options);
  ~SharedStore();
  SharedStore(const SharedStore&) = delete;
  SharedStore& operator=(const SharedStore&) = delete;

  bool up() const { return up_.load(); }
  // PREFIX ":" suffix.
  std::string key(const std::string& suffix) const { return options_.prefix + ":" + suffix; }
  // "redis://host:port/db", for logs.
  std::string describe() const;

  // One command. nullopt when the store is down or the command hit an I/O error or timeout (the
  // store is then marked down); an error reply is returned as such (and counted).
  std::optional<RedisReply> command(const std::vector<std::string>& argv);

  // Convenience wrappers; all are "unavailable" when down.
  std::optional<std::string> get(const std::string& key);                   // nullopt: missing too
  bool set(const std::string& key, const std::string& value, std::chrono::milliseconds ttl, bool only_if_absent = false);
  bool del(const std::vector<std::string>& keys);

  // Prometheus lines: bwthumb_shared_store_up, _errors_total{kind}, _reconnects_total.
  std::string metricsText() const;

 private:
  struct Conn;
  std::unique_ptr<Conn> connect(std::string* why) const;
  std::unique_ptr<Conn> acquire();
  void release(std::unique_ptr<Conn> c);
  void markDown(const std::string& why);
  void reconnectLoop();
  static void warn(const std::string& level, const std::string& event, const std::string& detail, const std::string& where);

  const SharedStoreOptions options_;
  std::atomic<bool> up_{false};
  std::atomic<uint64_t> io_errors_{0}, reply_errors_{0}, reconnects_{0}, downs_{0};
  std::mutex mu_;  // guards idle_, generation_, stop_
  std::condition_variable cv_;
  std::vector<std::unique_ptr<Conn>> idle_;
  uint64_t generation_ = 0;  // bumped when the store goes down: older connections are dropped
  bool stop_ = false;
  std::thread reconnector_;
};

}  // namespace bwthumb::server
