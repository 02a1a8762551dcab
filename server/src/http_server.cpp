// SPDX-License-Identifier: GPL-3.0-or-later
#include "http_server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

namespace bwthumb::server {

namespace {

using Clock = std::chrono::steady_clock;

// cpp-httplib's own limit on one header line (it answers 400 past it; we answer 431 first).
constexpr size_t kHttplibLineLimit = CPPHTTPLIB_HEADER_MAX_LENGTH;

const char* reasonPhrase(int status) {
  switch (status) {
    case 400: return "Bad Request";
    case 408: return "Request Timeout";
    case 414: return "URI Too Long";
    case 431: return "Request Header Fields Too Large";
    case 501: return "Not Implemented";
    case 503: return "Service Unavailable";
    default: return "Error";
  }
}

char lower(char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c; }

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (lower(a[i]) != lower(b[i])) return false;
  return true;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// RFC 9110 token characters (field names, methods).
bool isToken(std::string_view s) {
  if (s.empty()) return false;
  for (unsigned char c : s) {
    if (std::isalnum(c)) continue;
    if (!std::strchr("!#$%&'*+-.^_`|~", c) || c == 0) return false;
  }
  return true;
}

// Waits until `fd` is readable (POLLIN, or an error/hang-up that a read will report) or `until`.
bool waitReadable(int fd, Clock::time_point until) {
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()).count();
    if (left < 0) return false;
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(std::min<long long>(left, 1 << 30)));
    if (r > 0) return true;
    if (r == 0) return false;
    if (errno != EINTR) return false;
  }
}

bool waitWritable(int fd, Clock::time_point until) {
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()).count();
    if (left < 0) return false;
    pollfd p{fd, POLLOUT, 0};
    const int r = ::poll(&p, 1, static_cast<int>(std::min<long long>(left, 1 << 30)));
    if (r > 0) return (p.revents & (POLLERR | POLLHUP | POLLNVAL)) == 0;
    if (r == 0) return false;
    if (errno != EINTR) return false;
  }
}

void closeSocket(int fd) {
  ::shutdown(fd, SHUT_RDWR);
  ::close(fd);
}

thread_local bool t_refuse = false;                 // set by Pool::enqueue when over the cap
thread_local Clock::time_point t_accepted_at{};     // when the connection being started was accepted

}  // namespace

size_t headLength(std::string_view bytes) {
  size_t i = 0;
  for (;;) {
    const size_t nl = bytes.find('\n', i);
    if (nl == std::string_view::npos) return 0;
    const size_t len = nl - i;
    if (len == 0 || (len == 1 && bytes[i] == '\r')) return nl + 1;
    i = nl + 1;
  }
}

std::variant<RequestHead, HeadRefusal> examineHead(std::string_view bytes, const ConnectionLimits& limits) {
  RequestHead head;
  head.head_bytes = headLength(bytes);
  if (head.head_bytes == 0) return HeadRefusal{400, "bad_request", "the request head is incomplete"};
  const uint64_t uri_limit = std::min<uint64_t>(limits.max_uri_bytes, kHttplibLineLimit);
  if (bytes.find('\n') > uri_limit)
    return HeadRefusal{414, "uri_too_long", "the request line exceeds " + std::to_string(uri_limit) + " bytes"};
  if (head.head_bytes > limits.max_header_bytes)
    return HeadRefusal{431, "headers_too_large",
                       "the request line and headers exceed " + std::to_string(limits.max_header_bytes) + " bytes"};
  std::string_view rest = bytes.substr(0, head.head_bytes);
  auto nextLine = [&rest] {
    const size_t nl = rest.find('\n');
    std::string_view line = rest.substr(0, nl);
    rest.remove_prefix(nl + 1);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    return line;
  };
  const std::string_view request_line = nextLine();
  if (request_line.size() > uri_limit)
    return HeadRefusal{414, "uri_too_long", "the request line exceeds " + std::to_string(uri_limit) + " bytes"};
  const size_t sp1 = request_line.find(' ');
  const size_t sp2 = sp1 == std::string_view::npos ? sp1 : request_line.find(' ', sp1 + 1);
  if (sp1 == std::string_view::npos || sp2 == std::string_view::npos ||
      request_line.find(' ', sp2 + 1) != std::string_view::npos || !isToken(request_line.substr(0, sp1)) ||
      sp2 == sp1 + 1)
    return HeadRefusal{400, "bad_request", "the request line is not 'METHOD TARGET HTTP/1.x'"};
  const std::string_view version = request_line.substr(sp2 + 1);
  if (version == "HTTP/1.0") head.http10 = true;
  else if (version != "HTTP/1.1")
    return HeadRefusal{400, "bad_request", "only HTTP/1.0 and HTTP/1.1 are served"};

  unsigned fields = 0;
  std::string transfer_encoding;
  bool has_te = false;
  for (;;) {
    const std::string_view line = nextLine();
    if (line.empty()) break;
    if (++fields > limits.max_headers)
      return HeadRefusal{431, "headers_too_large", "more than " + std::to_string(limits.max_headers) + " header fields"};
    if (line.size() > kHttplibLineLimit)
      return HeadRefusal{431, "headers_too_large",
                         "a header field exceeds " + std::to_string(kHttplibLineLimit) + " bytes"};
    if (line.front() == ' ' || line.front() == '\t')
      return HeadRefusal{400, "bad_request", "obsolete header line folding is not accepted"};
    const size_t colon = line.find(':');
    if (colon == std::string_view::npos || !isToken(line.substr(0, colon)))
      return HeadRefusal{400, "bad_request", "a header field is not 'Name: value'"};
    const std::string_view name = line.substr(0, colon);
    const std::string_view value = trim(line.substr(colon + 1));
    if (iequals(name, "Content-Length")) {
      // A list of equal values is one length (RFC 9110 §8.6); anything else is refused.
      std::string_view items = value;
      for (;;) {
        const size_t comma = items.find(',');
        const std::string_view item = trim(items.substr(0, comma));
        uint64_t n = 0;
        bool ok = !item.empty() && item.size() <= 18;
        for (char c : item) ok = ok && c >= '0' && c <= '9';
        if (ok)
          for (char c : item) n = n * 10 + static_cast<uint64_t>(c - '0');
        if (!ok) return HeadRefusal{400, "invalid_content_length", "Content-Length must be one non-negative integer"};
        if (head.content_length && *head.content_length != n)
          return HeadRefusal{400, "invalid_content_length", "two different Content-Length values"};
        head.content_length = n;
        if (comma == std::string_view::npos) break;
        items.remove_prefix(comma + 1);
      }
    } else if (iequals(name, "Transfer-Encoding")) {
      has_te = true;
      if (!transfer_encoding.empty()) transfer_encoding += ',';
      for (char c : value) transfer_encoding += lower(c);
    } else if (iequals(name, "Connection")) {
      std::string v;
      for (char c : value) v += lower(c);
      if (v.find("close") != std::string::npos) head.wants_close = true;
    }
  }
  if (has_te) {
    if (head.content_length)
      return HeadRefusal{400, "invalid_content_length", "Content-Length together with Transfer-Encoding"};
    if (head.http10) return HeadRefusal{400, "bad_request", "Transfer-Encoding in an HTTP/1.0 request"};
    if (trim(transfer_encoding) != "chunked")
      return HeadRefusal{501, "unsupported_transfer_encoding", "the only transfer coding accepted is chunked"};
    head.chunked = true;
  }
  return head;
}

// ---------------------------------------------------------------------------------------------
// The connection threads: httplib's ThreadPool with a cap and the accept time of each connection.

struct GuardedServer::Pool : httplib::TaskQueue {
  struct Job {
    std::function<void()> fn;
    Clock::time_point accepted_at;
  };

  Pool(unsigned threads, unsigned max_connections) : max_(max_connections) {
    for (unsigned i = 0; i < threads; ++i) threads_.emplace_back([this] { run(); });
  }
  ~Pool() override { shutdown(); }

  void enqueue(std::function<void()> fn) override {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (running_ + jobs_.size() < max_ && !stop_) {
        jobs_.push_back({std::move(fn), Clock::now()});
        waiting_ = static_cast<unsigned>(jobs_.size());
        cv_.notify_one();
        return;
      }
    }
    // Over the cap: answered and closed here, on the accepting thread, without blocking it.
    t_refuse = true;
    fn();
    t_refuse = false;
  }

  void shutdown() override {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stop_ && threads_.empty()) return;
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : threads_)
      if (t.joinable()) t.join();
    threads_.clear();
  }

  void run() {
    for (;;) {
      Job job;
      {
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
        if (jobs_.empty()) return;  // stopping, nothing left
        job = std::move(jobs_.front());
        jobs_.pop_front();
        waiting_ = static_cast<unsigned>(jobs_.size());
        ++running_;
        open_ = running_ + waiting_;
      }
      t_accepted_at = job.accepted_at;
      job.fn();
      std::lock_guard<std::mutex> lock(mu_);
      --running_;
      open_ = running_ + waiting_;
    }
  }

  const unsigned max_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Job> jobs_;
  std::vector<std::thread> threads_;
  size_t running_ = 0;
  bool stop_ = false;
  std::atomic<unsigned> waiting_{0};
  std::atomic<unsigned> open_{0};
};

// ---------------------------------------------------------------------------------------------
// Lingering close: after a refusal the write side is shut and whatever the client still sends is
// read and dropped until it closes or linger_ms passes, on one thread for all such sockets.

struct GuardedServer::Linger {
  explicit Linger(uint64_t ms) : ms_(ms), thread_([this] { run(); }) {}
  ~Linger() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }

  // Takes ownership of `fd` (its write side already shut).
  void add(int fd) {
    constexpr size_t kMaxLingering = 4096;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!stop_ && incoming_.size() < kMaxLingering) {
        ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
        incoming_.push_back({fd, Clock::now() + std::chrono::milliseconds(ms_)});
        cv_.notify_one();
        return;
      }
    }
    ::close(fd);
  }

 private:
  struct Item {
    int fd;
    Clock::time_point until;
  };

  void run() {
    std::vector<Item> items;
    std::vector<pollfd> fds;
    char sink[16384];
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mu_);
        if (items.empty()) cv_.wait(lock, [&] { return stop_ || !incoming_.empty(); });
        items.insert(items.end(), incoming_.begin(), incoming_.end());
        incoming_.clear();
        if (stop_) break;
      }
      fds.clear();
      for (const auto& it : items) fds.push_back({it.fd, POLLIN, 0});
      ::poll(fds.data(), fds.size(), 50);
      const auto now = Clock::now();
      size_t kept = 0;
      for (size_t i = 0; i < items.size(); ++i) {
        bool done = now >= items[i].until;
        if (!done && fds[i].revents) {
          for (int rounds = 0; rounds < 64; ++rounds) {
            const ssize_t n = ::recv(items[i].fd, sink, sizeof sink, 0);
            if (n > 0) continue;
            if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) break;
            done = true;  // EOF or error
            break;
          }
        }
        if (done) ::close(items[i].fd);
        else items[kept++] = items[i];
      }
      items.resize(kept);
    }
    for (const auto& it : items) ::close(it.fd);
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& it : incoming_) ::close(it.fd);
    incoming_.clear();
  }

  const uint64_t ms_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<Item> incoming_;
  bool stop_ = false;
  std::thread thread_;  // last: starts after the fields it uses
};

// ---------------------------------------------------------------------------------------------
// One connection: its read buffer (shared by the head check and httplib's parser) and its state.

struct GuardedServer::Connection {
  int fd = -1;
  std::string buf;          // bytes received and not yet consumed start at pos
  size_t pos = 0;
  uint64_t base = 0;        // bytes dropped from the front of buf so far
  uint64_t body_end = 0;    // absolute offset where the current request's body ends (length framing)
  bool chunked = false;
  bool body_complete = false;
  bool must_close = false;
  bool linger = false;
  bool read_timed_out = false;
  const ConnectionLimits* limits = nullptr;

  uint64_t consumed() const { return base + pos; }
  bool bodyUnread() const { return chunked ? !body_complete : consumed() < body_end; }

  // Receives more bytes by `until`; false on timeout (read_timed_out), EOF or error.
  bool fill(Clock::time_point until) {
    if (pos == buf.size()) {
      base += pos;
      buf.clear();
      pos = 0;
    } else if (pos > (64u << 10)) {
      base += pos;
      buf.erase(0, pos);
      pos = 0;
    }
    if (!waitReadable(fd, until)) {
      read_timed_out = true;
      return false;
    }
    const size_t old = buf.size();
    buf.resize(old + 16384);
    ssize_t n;
    do n = ::recv(fd, buf.data() + old, 16384, 0);
    while (n < 0 && errno == EINTR);
    buf.resize(old + static_cast<size_t>(std::max<ssize_t>(n, 0)));
    return n > 0;
  }
};

namespace {

thread_local GuardedServer::Connection* t_conn = nullptr;

// httplib reads and writes the connection through this stream: buffered bytes first, then the
// socket with the per-read and per-write timeouts.
class ConnectionStream final : public httplib::Stream {
 public:
  explicit ConnectionStream(GuardedServer::Connection& c) : c_(c) {}

  bool is_readable() const override {
    return c_.pos < c_.buf.size() ||
           waitReadable(c_.fd, Clock::now() + std::chrono::milliseconds(c_.limits->read_timeout_ms));
  }
  bool is_writable() const override {
    return waitWritable(c_.fd, Clock::now() + std::chrono::milliseconds(c_.limits->write_timeout_ms));
  }
  ssize_t read(char* ptr, size_t size) override {
    if (c_.pos == c_.buf.size() && !c_.fill(Clock::now() + std::chrono::milliseconds(c_.limits->read_timeout_ms)))
      return -1;
    const size_t n = std::min(size, c_.buf.size() - c_.pos);
    std::memcpy(ptr, c_.buf.data() + c_.pos, n);
    c_.pos += n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, size_t size) override {
    if (!is_writable()) return -1;
    ssize_t n;
    do n = ::send(c_.fd, ptr, size, MSG_NOSIGNAL);
    while (n < 0 && errno == EINTR);
    return n;
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override { address(true, ip, port); }
  void get_local_ip_and_port(std::string& ip, int& port) const override { address(false, ip, port); }
  socket_t socket() const override { return c_.fd; }

 private:
  void address(bool remote, std::string& ip, int& port) const {
    sockaddr_storage ss{};
    socklen_t len = sizeof ss;
    auto* sa = reinterpret_cast<sockaddr*>(&ss);
    if ((remote ? ::getpeername(c_.fd, sa, &len) : ::getsockname(c_.fd, sa, &len)) != 0) return;
    char text[INET6_ADDRSTRLEN] = {};
    if (ss.ss_family == AF_INET) {
      auto* in = reinterpret_cast<sockaddr_in*>(&ss);
      ::inet_ntop(AF_INET, &in->sin_addr, text, sizeof text);
      port = ntohs(in->sin_port);
    } else if (ss.ss_family == AF_INET6) {
      auto* in6 = reinterpret_cast<sockaddr_in6*>(&ss);
      ::inet_ntop(AF_INET6, &in6->sin6_addr, text, sizeof text);
      port = ntohs(in6->sin6_port);
    }
    ip = text;
  }

  GuardedServer::Connection& c_;
};

}  // namespace

GuardedServer::GuardedServer(ConnectionLimits limits, ProblemBodyFn problem_body, RefusalFn on_refusal)
    : limits_(limits),
      problem_body_(std::move(problem_body)),
      on_refusal_(std::move(on_refusal)),
      linger_(std::make_unique<Linger>(limits.linger_ms)) {
  new_task_queue = [this] {
    auto* pool = new Pool(limits_.threads, limits_.max_connections);
    pool_ = pool;
    return pool;
  };
  set_read_timeout(std::chrono::milliseconds(limits_.read_timeout_ms));
  set_write_timeout(std::chrono::milliseconds(limits_.write_timeout_ms));
  set_keep_alive_max_count(limits_.keep_alive_max_requests);
  // Runs for every response, just before httplib writes its status line and headers.
  set_post_routing_handler([this](const httplib::Request&, httplib::Response& res) {
    Connection* c = t_conn;
    if (!c) return;
    const bool unread = c->bodyUnread();
    const int s = res.status;
    const bool framing_doubt = s == 400 || s == 408 || s == 413 || s == 414 || s == 431 || s >= 501;
    if (unread || framing_doubt || c->must_close || waitingConnections() > 0 || !listening()) {
      res.headers.erase("Keep-Alive");
      res.headers.erase("Connection");
      res.set_header("Connection", "close");
      c->must_close = true;
      c->linger = c->linger || unread;
    }
  });
}

GuardedServer::~GuardedServer() = default;

bool GuardedServer::setBacklog(int backlog) {
  const socket_t s = svr_sock_;
  return s != INVALID_SOCKET && ::listen(s, backlog) == 0;
}

unsigned GuardedServer::openConnections() const {
  Pool* p = pool_.load();
  return p ? p->open_.load() : 0;
}

unsigned GuardedServer::waitingConnections() const {
  Pool* p = pool_.load();
  return p ? p->waiting_.load() : 0;
}

void GuardedServer::noteBodyComplete() {
  if (t_conn) t_conn->body_complete = true;
}

bool GuardedServer::readTimedOut() { return t_conn && t_conn->read_timed_out; }

void GuardedServer::refuseAndLinger(socket_t sock, int status, const std::string& code, const std::string& detail,
                                    const char* reason) {
  std::string request_id;
  const std::string body = problem_body_ ? problem_body_(status, code, detail, &request_id) : std::string();
  std::string out = "HTTP/1.1 " + std::to_string(status) + " " + reasonPhrase(status) +
                    "\r\nContent-Type: application/problem+json\r\nContent-Length: " + std::to_string(body.size()) +
                    "\r\nConnection: close\r\n";
  if (!request_id.empty()) out += "X-Request-Id: " + request_id + "\r\n";
  if (status == 503) out += "Retry-After: 1\r\n";
  out += "\r\n" + body;
  // Never blocks: the answer is small and the socket buffer is empty (the accepting thread calls
  // this too). What does not fit is dropped with the connection.
  size_t off = 0;
  while (off < out.size()) {
    const ssize_t n = ::send(sock, out.data() + off, out.size() - off, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n <= 0) break;
    off += static_cast<size_t>(n);
  }
  if (on_refusal_) on_refusal_(reason, status);
  ::shutdown(sock, SHUT_WR);
  linger_->add(sock);
}

bool GuardedServer::process_and_close_socket(socket_t sock) {
  if (t_refuse) {
    refuseAndLinger(sock, 503, "too_many_connections",
                    "the server has " + std::to_string(limits_.max_connections) + " connections open; retry shortly",
                    "connections");
    return true;
  }
  int one = 1;
  ::setsockopt(sock, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  Connection c;
  c.fd = sock;
  c.limits = &limits_;
  t_conn = &c;
  serveConnection(c);
  t_conn = nullptr;
  if (c.fd >= 0) {
    if (c.linger) {
      ::shutdown(c.fd, SHUT_WR);
      linger_->add(c.fd);
    } else {
      closeSocket(c.fd);
    }
  }
  return true;
}

void GuardedServer::serveConnection(Connection& c) {
  const auto header_timeout = std::chrono::milliseconds(limits_.header_timeout_ms);
  const auto accepted_at = t_accepted_at == Clock::time_point{} ? Clock::now() : t_accepted_at;
  ConnectionStream stream(c);
  for (unsigned served = 0;; ++served) {
    if (!listening()) return;
    // Empty lines before a request line are ignored (RFC 9112 §2.2).
    while (c.pos < c.buf.size() && (c.buf[c.pos] == '\r' || c.buf[c.pos] == '\n')) ++c.pos;
    Clock::time_point head_deadline;
    if (served == 0) {
      head_deadline = accepted_at + header_timeout;
      if (c.pos == c.buf.size() && !c.fill(head_deadline)) return;  // nothing sent in time: just close
    } else if (c.pos == c.buf.size()) {
      // Keep-alive: wait for the next request in slices, giving the thread up when others wait.
      const auto idle_until = Clock::now() + std::chrono::milliseconds(limits_.keep_alive_ms);
      bool readable = false;
      while (!readable) {
        const auto now = Clock::now();
        if (now >= idle_until || !listening() || waitingConnections() > 0) return;
        readable = waitReadable(c.fd, std::min(idle_until, now + std::chrono::milliseconds(100)));
      }
      if (!c.fill(Clock::now() + std::chrono::milliseconds(limits_.read_timeout_ms))) return;
      head_deadline = Clock::now() + header_timeout;
    } else {
      head_deadline = Clock::now() + header_timeout;
    }
    c.read_timed_out = false;
    size_t head_len = 0;
    for (;;) {
      while (c.pos < c.buf.size() && (c.buf[c.pos] == '\r' || c.buf[c.pos] == '\n')) ++c.pos;
      head_len = headLength(std::string_view(c.buf).substr(c.pos));
      if (head_len) break;
      const std::string_view pending = std::string_view(c.buf).substr(c.pos);
      const uint64_t uri_limit = std::min<uint64_t>(limits_.max_uri_bytes, kHttplibLineLimit);
      if (pending.find('\n') == std::string_view::npos && pending.size() > uri_limit + 2) {
        refuseAndLinger(c.fd, 414, "uri_too_long", "the request line exceeds " + std::to_string(uri_limit) + " bytes",
                        "framing");
        c.fd = -1;
        return;
      }
      if (pending.size() > limits_.max_header_bytes) {
        refuseAndLinger(c.fd, 431, "headers_too_large",
                        "the request line and headers exceed " + std::to_string(limits_.max_header_bytes) + " bytes",
                        "headers_too_large");
        c.fd = -1;
        return;
      }
      if (!c.fill(head_deadline)) {
        if (c.read_timed_out && c.buf.size() > c.pos) {
          refuseAndLinger(c.fd, 408, "request_timeout",
                          "the request line and headers did not arrive within " +
                              std::to_string(limits_.header_timeout_ms) + " ms",
                          "header_timeout");
          c.fd = -1;
        }
        return;
      }
    }
    auto examined = examineHead(std::string_view(c.buf).substr(c.pos, head_len), limits_);
    if (auto* refusal = std::get_if<HeadRefusal>(&examined)) {
      refuseAndLinger(c.fd, refusal->status, refusal->code, refusal->detail,
                      refusal->status == 431 ? "headers_too_large" : "framing");
      c.fd = -1;
      return;
    }
    const RequestHead& head = std::get<RequestHead>(examined);
    c.chunked = head.chunked;
    c.body_complete = false;
    c.body_end = c.consumed() + head.head_bytes + head.content_length.value_or(0);
    c.must_close = false;
    c.linger = false;
    c.read_timed_out = false;
    const bool last = served + 1 >= limits_.keep_alive_max_requests || head.wants_close;
    bool connection_closed = false;
    const bool ok = process_request(stream, last, connection_closed, [](httplib::Request& req) {
      // A list of equal lengths ("5, 5", accepted by examineHead) becomes the one length.
      if (const std::string cl = req.get_header_value("Content-Length"); cl.find(',') != std::string::npos) {
        req.headers.erase("Content-Length");
        req.headers.emplace("Content-Length", std::string(trim(std::string_view(cl).substr(0, cl.find(',')))));
      }
      req.headers.erase(kAcceptEncodingSeenAs);
      const auto it = req.headers.find("Accept-Encoding");
      if (it == req.headers.end()) return;
      std::string value = it->second;
      req.headers.erase("Accept-Encoding");
      req.headers.emplace(kAcceptEncodingSeenAs, std::move(value));
    });
    if (!ok) {
      c.linger = c.linger || c.bodyUnread();
      return;
    }
    if (connection_closed || last || c.must_close) {
      c.linger = c.linger || c.bodyUnread();
      return;
    }
  }
}

}  // namespace bwthumb::server
