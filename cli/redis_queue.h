// SPDX-License-Identifier: GPL-3.0-or-later
// A reliable work queue of model paths in Redis (the Kubernetes "fine parallel processing using a
// work queue" pattern), over hiredis.
//
// Keys, for a queue KEY:
//   KEY                    pending model paths (a list; `queue push` appends, workers take from the head)
//   KEY:processing:ID      what worker ID has taken and not finished (BLMOVE from KEY: an item is
//                          always in exactly one of the two lists, so a worker killed mid-model
//                          loses nothing)
//   KEY:lease:ID           set with a TTL by ID's heartbeat; when it has expired, ID is dead and any
//                          worker moves KEY:processing:ID back to the head of KEY ("reaping")
//   KEY:workers            the set of worker IDs that may hold items
//   KEY:failed             a hash, model path -> "CODE: reason" of its last failure (HDEL on success)
//   KEY:filled             the ID of the last `queue push --once ID` that filled KEY
// A worker leaves only when KEY is empty and no other live worker holds items, so the last one out
// has seen every item finished (a Job then completes, and nothing waits in a dead pod's list).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "bwthumb/engine.h"

namespace bwthumb::cli {

struct QueueAddress {
  std::string host;
  int port = 6379;
  std::string key;
};

// redis://HOST[:PORT]/KEY (KEY: letters, digits, and _-.:/). kInvalidParameter otherwise.
engine::Result<QueueAddress> parseQueueUrl(const std::string& url);

// One connection (hiredis is not thread-safe: one per thread). Errors are kInternal naming the
// server and the command.
class WorkQueue {
 public:
  static engine::Result<std::unique_ptr<WorkQueue>> connect(const QueueAddress& address, const std::string& worker_id);
  ~WorkQueue();
  WorkQueue(const WorkQueue&) = delete;
  WorkQueue& operator=(const WorkQueue&) = delete;

  // Appends the paths to KEY (in batches); returns the length of KEY afterwards.
  engine::Result<long long> push(const std::vector<std::string>& items);
  // Fills KEY with exactly `items` once per `once_id`, however many callers race (every pod of a
  // Job runs it): each builds its own temporary list, then one script atomically either finds
  // KEY:filled = once_id (the temporary is dropped; returns nullopt) or renames it onto KEY
  // (replacing what KEY held) and sets KEY:filled. Returns the length of KEY when it filled it.
  engine::Result<std::optional<long long>> fillOnce(const std::vector<std::string>& items, const std::string& once_id);
  // Sets this worker's lease for `lease_seconds` and registers it in KEY:workers (lease first, so
  // that no one reaps a worker that is registering).
  engine::Status heartbeat(int lease_seconds);
  // Moves the head of KEY to KEY:processing:ID, waiting up to `wait_seconds`; nullopt when none.
  engine::Result<std::optional<std::string>> take(double wait_seconds);
  // Records the outcome (HSET/HDEL KEY:failed) and then removes the item from KEY:processing:ID.
  engine::Status finish(const std::string& item, const std::optional<std::string>& failure);
  // Moves the items of every registered worker whose lease has expired back to KEY; returns how many.
  engine::Result<long long> reapDead();
  // Items held by other workers that are still alive.
  engine::Result<long long> heldByOthers();
  engine::Result<long long> pendingCount();
  // Leaves KEY:workers and deletes this worker's lease (its processing list must be empty).
  engine::Status deregister();

  struct Snapshot {
    long long pending = 0, processing = 0;
    std::vector<std::string> workers;                          // registered, "ID (alive|lease expired): N held"
    std::vector<std::pair<std::string, std::string>> failed;  // model, reason (sorted)
  };
  engine::Result<Snapshot> status();

 private:
  struct Reply;
  WorkQueue(void* ctx, QueueAddress address, std::string worker_id);
  engine::Result<Reply> command(const std::vector<std::string>& argv);
  engine::Result<long long> rpushAll(const std::string& key, const std::vector<std::string>& items);  // -> LLEN key
  engine::Result<std::vector<std::string>> otherWorkers();  // registered IDs but this one
  std::string processingKey(const std::string& id) const { return address_.key + ":processing:" + id; }
  std::string leaseKey(const std::string& id) const { return address_.key + ":lease:" + id; }
  std::string workersKey() const { return address_.key + ":workers"; }
  std::string failedKey() const { return address_.key + ":failed"; }

  void* ctx_;  // redisContext
  QueueAddress address_;
  std::string id_;
};

}  // namespace bwthumb::cli
