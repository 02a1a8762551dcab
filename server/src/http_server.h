// SPDX-License-Identifier: GPL-3.0-or-later
// The connection layer in front of cpp-httplib's request parser and router (docs/reliability.md,
// "HTTP hardening"). cpp-httplib 0.11 reads a connection with a per-read timeout, one thread per
// connection, no cap on connections or headers, and parses whatever bytes follow a response as the
// next request. GuardedServer keeps httplib's parser, router and response writer and owns
// everything around them:
//   - a cap on open connections per listener (queued ones included): the excess is answered 503
//     with Retry-After on the accepting thread and closed, never queued;
//   - a total deadline for the request line and headers of each request (from accept for the
//     first one), a byte and a count limit for the header block (431), a URI limit (414);
//   - framing checks before any handler runs: two different Content-Length values, a malformed
//     one, Content-Length together with Transfer-Encoding, or a transfer coding other than
//     chunked are refused (400 / 501) and the connection closed;
//   - a response whose request body was not read to its end (an early refusal) carries
//     `Connection: close`, and the connection is closed after it with a lingering close (the
//     unread bytes are drained, bounded in time, so the client reads the answer, not a reset);
//     the unread body is never parsed as a request;
//   - keep-alive connections idle for at most keep_alive_ms, and closed at once after their
//     response while other connections wait for a thread.
#pragma once

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

namespace bwthumb::server {

// httplib would compress some responses by itself, choosing the encoding without q-values and
// under the same ETag. The connection layer hides the client's Accept-Encoding from it: handlers
// find it under this name and compress themselves.
inline constexpr const char* kAcceptEncodingSeenAs = "X-Bwthumb-Accept-Encoding";

// Limits of one listener. Every field is configuration (ServerConfig), validated at start-up.
struct ConnectionLimits {
  unsigned threads = 32;                 // connection threads (one per open connection being served)
  unsigned max_connections = 256;        // open + queued connections; beyond: 503 and close
  uint64_t header_timeout_ms = 10'000;   // request line + headers, total (from accept for the first)
  uint64_t keep_alive_ms = 5'000;        // idle time between requests on one connection
  uint64_t read_timeout_ms = 5'000;      // one read of the body (a stalled body fails after this)
  uint64_t write_timeout_ms = 5'000;     // one write of the response
  uint64_t linger_ms = 2'000;            // draining an unread body after a refusal, at most
  uint64_t max_header_bytes = 64 << 10;  // request line + header block -> 431
  unsigned max_headers = 100;            // header fields -> 431
  uint64_t max_uri_bytes = 8192;         // request target -> 414
  unsigned keep_alive_max_requests = 1000;
};

// The framing of a request head as the connection layer sees it, before httplib parses it.
struct RequestHead {
  size_t head_bytes = 0;                      // request line + headers + the empty line
  std::optional<uint64_t> content_length;     // declared body length
  bool chunked = false;                       // Transfer-Encoding: chunked
  bool http10 = false;                        // HTTP/1.0 request
  bool wants_close = false;                   // Connection: close
};

// A refusal decided by the connection layer: status, stable problem code, public detail.
struct HeadRefusal {
  int status;
  std::string code, detail;
};

// Examines the bytes of a request head (`bytes` holds at least the whole head; the head ends at the
// first empty line, CRLF or bare LF). Returns the framing, or the refusal. Pure; used by the
// connection loop and tested and fuzzed directly.
std::variant<RequestHead, HeadRefusal> examineHead(std::string_view bytes, const ConnectionLimits& limits);

// Length of the head in `bytes` (through the empty line), or 0 when it is not complete yet.
size_t headLength(std::string_view bytes);

// Writes the problem+json body of a refusal made outside the router (connection cap, framing,
// header limits, header timeout). Called on connection threads and on the accepting thread;
// must be thread-safe. `request_id` is set by the callee (it is sent as X-Request-Id).
using ProblemBodyFn = std::function<std::string(int status, const std::string& code, const std::string& detail,
                                                std::string* request_id)>;
// Told of every refusal the connection layer makes ("connections", "header_timeout",
// "headers_too_large", "framing", ...). Thread-safe.
using RefusalFn = std::function<void(const std::string& reason, int status)>;

class GuardedServer : public httplib::Server {
 public:
  GuardedServer(ConnectionLimits limits, ProblemBodyFn problem_body, RefusalFn on_refusal);
  ~GuardedServer() override;

  // After bind: sets the listening socket's backlog (httplib 0.11 listens with 5, so bursts of new
  // connections, e.g. a balancer reconnecting after each 503, time out in the kernel's queue).
  bool setBacklog(int backlog);

  // Open connections of this listener (being served or waiting for a thread).
  unsigned openConnections() const;
  // Connections accepted and waiting for a thread.
  unsigned waitingConnections() const;

  // For request handlers (connection threads): the request body on this thread's connection was
  // read to its end (a chunked body cannot be counted from outside; a handler that read one through
  // its ContentReader says so here, else the connection is closed after the response).
  static void noteBodyComplete();
  // For request handlers: the last body read on this thread's connection failed because the
  // client stopped sending for read_timeout_ms (a stalled body: 408, not 400).
  static bool readTimedOut();

  struct Pool;
  struct Linger;
  struct Connection;

 private:
  bool process_and_close_socket(socket_t sock) override;
  // False from stop() on (httplib's is_running() stays true until every connection thread ended,
  // so connection loops must not wait on it).
  bool listening() const { return svr_sock_ != INVALID_SOCKET; }
  void refuseAndLinger(socket_t sock, int status, const std::string& code, const std::string& detail,
                       const char* reason);
  void serveConnection(Connection& c);

  ConnectionLimits limits_;
  ProblemBodyFn problem_body_;
  RefusalFn on_refusal_;
  std::unique_ptr<Linger> linger_;
  std::atomic<Pool*> pool_{nullptr};
  std::atomic<unsigned> open_{0};
};

}  // namespace bwthumb::server
