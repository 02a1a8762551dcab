// SPDX-License-Identifier: GPL-3.0-or-later
// bwthumb-server (foundation): answers GET /healthz. The full service lands with the HTTP issue.
#include <httplib.h>

#include <cstdio>
#include <cstdlib>
#include <string>

int main(int argc, char** argv) {
  std::string host = "127.0.0.1";
  int port = 8080;
  if (const char* p = std::getenv("BWTHUMB_PORT")) port = std::atoi(p);
  if (argc > 1) port = std::atoi(argv[1]);
  httplib::Server server;
  server.Get("/healthz", [](const httplib::Request&, httplib::Response& res) {
    res.set_content("{\"status\":\"ok\"}", "application/json");
  });
  std::fprintf(stderr, "bwthumb-server listening on http://%s:%d\n", host.c_str(), port);
  return server.listen(host, port) ? 0 : 1;
}
