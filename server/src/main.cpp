// SPDX-License-Identifier: GPL-3.0-or-later
// bwthumb-server: the HTTP thumbnail service. Configuration: embedded defaults < --config FILE
// (or BWTHUMB_CONFIG) < BWTHUMB_* environment < --key=value flags. SIGTERM/SIGINT drain and exit 0.
#include <csignal>
#include <cstdio>
#include <thread>

#include "bwthumb/api/process.h"
#include "config.h"
#include "service.h"

extern char** environ;

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("usage: bwthumb-server [--config FILE] [--KEY=VALUE ...]\nkeys:");
      for (const auto& k : bwthumb::server::configKeys()) std::printf(" %s", k.c_str());
      std::printf("\n(each also as environment variable BWTHUMB_<KEY>)\n");
      return 0;
    }
  }
  auto config = bwthumb::server::loadConfig(argc, argv, environ);
  if (!config) {
    std::fprintf(stderr, "bwthumb-server: %s\n", config.error().public_message.c_str());
    return 2;
  }
  // One malloc arena (malloc_arenas, D-server-4): glibc's malloc_trim returns the free pages of
  // every arena's bins but never the free top of a non-main arena, so memory freed by the 32 HTTP
  // threads' own arenas (upload bodies) stayed resident when idle: 122 MB after a burst of 40
  // uploads, 24 MB with one arena, same throughput within the noise of the 2-core VM.
  bwthumb::api::AllocatorOptions allocator;
  allocator.max_arenas = static_cast<int>(config->malloc_arenas);
  bwthumb::api::tuneAllocator(allocator);
  // Signals are taken by a dedicated thread (sigwait), so handlers never run on worker threads.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

  try {
    bwthumb::server::Service service(*config);
    const int port = service.bind();
    if (port < 0) {
      std::fprintf(stderr, "bwthumb-server: cannot listen on %s:%d (or admin port %d)\n", config->host.c_str(),
                   config->port, config->admin_port);
      return 1;
    }
    std::string admin = service.adminPort() < 0 ? std::string("off")
                                                : "http://" + config->host + ":" + std::to_string(service.adminPort());
    std::fprintf(stderr,
                 "bwthumb-server listening on http://%s:%d (admin=%s, workers=%u, queue=%u, deadline=%llums, config: %s)\n",
                 config->host.c_str(), port, admin.c_str(), config->effectiveWorkers(), config->queue,
                 static_cast<unsigned long long>(config->deadline_ms), config->source.c_str());
    std::thread signals([&service, set, argc, argv] {
      for (;;) {
        int sig = 0;
        sigwait(&set, &sig);
        if (sig == SIGHUP) {  // reload what can change while serving (Service::reload)
          auto fresh = bwthumb::server::loadConfig(argc, argv, environ);
          if (!fresh) {
            std::fprintf(stderr, "bwthumb-server: SIGHUP: config not reloaded: %s\n", fresh.error().public_message.c_str());
            continue;
          }
          const std::string restart = service.reload(*fresh);
          std::fprintf(stderr, "bwthumb-server: SIGHUP: reloaded api_keys, url_signing_keys, cors_origins, callback_hosts, "
                               "log_requests%s%s\n",
                       restart.empty() ? "" : "; changed but needing a restart: ", restart.c_str());
          continue;
        }
        std::fprintf(stderr, "bwthumb-server: signal %d, draining\n", sig);
        service.beginShutdown();
        return;
      }
    });
    signals.detach();
    const bool ok = service.serve();
    std::fprintf(stderr, "bwthumb-server: stopped\n");
    return ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bwthumb-server: %s\n", e.what());
    return 1;
  }
}
