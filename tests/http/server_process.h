// SPDX-License-Identifier: GPL-3.0-or-later
// Starts the real bwthumb-server binary on a loopback port chosen by the kernel, for HTTP tests.
#pragma once

#include <httplib.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "test_env.h"

namespace bwthumb::test {

// Polls `done` every 20 ms until it returns true (-> true) or `timeout` passes (-> false).
template <typename Done>
bool waitUntil(Done done, std::chrono::milliseconds timeout) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    if (done()) return true;
    if (std::chrono::steady_clock::now() >= until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

class ServerProcess {
 public:
  // `args` are --key=value flags. Waits until /healthz answers. Construct on a thread that lives as
  // long as the server: the kernel kills the server when that thread exits (PR_SET_PDEATHSIG), also
  // when the test binary dies, so no orphaned server holds the test's stdout open (ctest waits
  // until every writer of a test's output has closed it).
  // The test process ignores SIGPIPE from then on: a request written to a connection the server
  // has closed fails with a client error the test reports, instead of killing the test binary.
  explicit ServerProcess(std::vector<std::string> args) {
    std::signal(SIGPIPE, SIG_IGN);
    int out[2];
    if (pipe(out) != 0) return;
    const pid_t parent = getpid();
    pid_ = fork();
    if (pid_ == 0) {
      if (prctl(PR_SET_PDEATHSIG, SIGKILL) != 0 || getppid() != parent) _exit(127);
      dup2(out[1], 2);
      close(out[0]);
      close(out[1]);
      std::vector<std::string> all{BWTHUMB_SERVER_BIN, "--host=127.0.0.1", "--port=0", "--admin_port=0", "--log_requests=false"};
      all.insert(all.end(), args.begin(), args.end());
      std::vector<char*> argv;
      for (auto& a : all) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(out[1]);
    stderr_ = fdopen(out[0], "r");
    char line[512];
    while (stderr_ && std::fgets(line, sizeof line, stderr_)) {
      std::string s(line);
      log_ += s;
      auto at = s.find("http://127.0.0.1:");
      if (at != std::string::npos) {
        port_ = std::stoi(s.substr(at + 17));
        auto admin = s.find("admin=http://127.0.0.1:");
        if (admin != std::string::npos) admin_port_ = std::stoi(s.substr(admin + 23));
        break;
      }
    }
    // Keep draining stderr so the server never blocks on a full pipe.
    drain_ = std::thread([this] {
      char buf[512];
      while (stderr_ && std::fgets(buf, sizeof buf, stderr_)) {
        std::lock_guard<std::mutex> lock(log_mu_);
        log_tail_ += buf;
      }
    });
  }
  ~ServerProcess() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (drain_.joinable()) drain_.join();
    if (stderr_) std::fclose(stderr_);
  }
  int port() const { return port_; }
  // The admin listener's port (/healthz, /readyz, /metrics), or -1 when the server runs without one.
  int adminPort() const { return admin_port_; }
  pid_t pid() const { return pid_; }
  // The server's resident set size and its peak (VmRSS, VmHWM from /proc), in KiB; -1 if unknown.
  long rssKib(const char* field = "VmRSS:") const {
    FILE* f = std::fopen(("/proc/" + std::to_string(pid_) + "/status").c_str(), "r");
    if (!f) return -1;
    char line[256];
    long kib = -1;
    const size_t n = std::strlen(field);
    while (std::fgets(line, sizeof line, f))
      if (std::strncmp(line, field, n) == 0) kib = std::atol(line + n);
    std::fclose(f);
    return kib;
  }
  bool ok() const { return port_ > 0; }
  std::string startLog() const { return log_; }
  // Everything the server wrote to stderr so far (start-up line, sanitizer reports, ...).
  std::string log() const {
    std::lock_guard<std::mutex> lock(log_mu_);
    return log_ + log_tail_;
  }
  std::unique_ptr<httplib::Client> client(int timeout_s = 30) const {
    auto c = std::make_unique<httplib::Client>("127.0.0.1", port_);
    c->set_read_timeout(timeout_s, 0);
    c->set_write_timeout(timeout_s, 0);
    c->set_connection_timeout(5, 0);
    return c;
  }
  // The value of an unlabelled /metrics series (bwthumb_queue_depth, bwthumb_inflight_jobs), or -1.
  long gauge(const std::string& name) const {
    auto m = client(10)->Get("/metrics");
    if (!m || m->status != 200) return -1;
    const auto at = m->body.find("\n" + name + " ");
    return at == std::string::npos ? -1 : std::atol(m->body.c_str() + at + name.size() + 2);
  }
  void signal(int sig) { kill(pid_, sig); }
  // Waits for exit; returns the exit status or -1 on timeout/abnormal exit.
  int wait(std::chrono::seconds timeout) {
    auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
  int port_ = -1;
  int admin_port_ = -1;
  bool exited_ = false;
  FILE* stderr_ = nullptr;
  std::string log_;
  mutable std::mutex log_mu_;
  std::string log_tail_;  // guarded by log_mu_
  std::thread drain_;
};

}  // namespace bwthumb::test
