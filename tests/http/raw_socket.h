// SPDX-License-Identifier: GPL-3.0-or-later
// Raw loopback sockets for HTTP tests that must send what no client library would (smuggled
// requests, trickled headers, broken framing) and read exactly what the server sends back.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <string>

namespace bwthumb::test {

// A connected loopback TCP socket, or -1.
inline int connectLoopback(int port) {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

// Reads until the server closes or `timeout` passes; returns what arrived. `first_byte` (if given)
// is set to when the first response byte arrived (the server may keep the connection open after).
inline std::string readAll(int fd, std::chrono::milliseconds timeout, std::chrono::steady_clock::time_point* first_byte = nullptr) {
  std::string got;
  const auto until = std::chrono::steady_clock::now() + timeout;
  char buf[4096];
  while (std::chrono::steady_clock::now() < until) {
    pollfd p{fd, POLLIN, 0};
    const int ms = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(until - std::chrono::steady_clock::now()).count());
    if (poll(&p, 1, std::max(ms, 1)) <= 0) break;
    const ssize_t n = recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    if (got.empty() && first_byte) *first_byte = std::chrono::steady_clock::now();
    got.append(buf, static_cast<size_t>(n));
  }
  return got;
}

inline bool sendAll(int fd, const std::string& s) {
  size_t at = 0;
  while (at < s.size()) {
    const ssize_t n = send(fd, s.data() + at, s.size() - at, MSG_NOSIGNAL);
    if (n <= 0) return false;
    at += static_cast<size_t>(n);
  }
  return true;
}

inline int statusOf(const std::string& response) {
  if (response.rfind("HTTP/1.1 ", 0) != 0 || response.size() < 12) return 0;
  return std::atoi(response.c_str() + 9);
}


// Number of HTTP responses (status lines) in what a connection returned.
inline int responseCount(const std::string& bytes) {
  int n = 0;
  for (size_t at = bytes.find("HTTP/1.1 "); at != std::string::npos; at = bytes.find("HTTP/1.1 ", at + 9)) ++n;
  return n;
}

}  // namespace bwthumb::test
