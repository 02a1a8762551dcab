// SPDX-License-Identifier: GPL-3.0-or-later
// libFuzzer target: the HTTP request path up to the render job, without sockets. The input is a
// whole HTTP/1.1 request. It is fed through httplib's own request parser (Server::process_request
// over an in-memory Stream) to the service's body handling (server/src/upload.h: Content-Length,
// raw and multipart bodies, part limits) and the query parameters (api::parseRenderParams).
#include <httplib.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "bwthumb/api/params.h"
#include "config.h"
#include "upload.h"

using namespace bwthumb;

namespace {

// A request from memory; the response is discarded.
class MemoryStream final : public httplib::Stream {
 public:
  MemoryStream(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  bool is_readable() const override { return true; }
  bool is_writable() const override { return true; }
  ssize_t read(char* ptr, size_t n) override {
    const size_t k = std::min(n, size_ - at_);
    std::memcpy(ptr, data_ + at_, k);
    at_ += k;
    return static_cast<ssize_t>(k);
  }
  ssize_t write(const char*, size_t n) override { return static_cast<ssize_t>(n); }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = "127.0.0.1";
    port = 1;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip = "127.0.0.1";
    port = 2;
  }
  socket_t socket() const override { return INVALID_SOCKET; }

 private:
  const uint8_t* data_;
  size_t size_, at_ = 0;
};

class FuzzServer final : public httplib::Server {
 public:
  FuzzServer() {
    config_.max_body_bytes = 1u << 20;
    config_.max_parts = 64;
    set_payload_max_length(config_.max_body_bytes);
    Post("/v1/thumbnails", [this](const httplib::Request& req, httplib::Response& res,
                                  const httplib::ContentReader& reader) {
      api::KeyValues kv(req.params.begin(), req.params.end());
      auto params = api::parseRenderParams(kv);
      if (!params) {
        res.status = 400;
        return;
      }
      if (auto p = server::checkContentType(req.get_header_value("Content-Type"))) {
        res.status = p->status;
        return;
      }
      server::Upload up;
      auto refused = server::readUpload(config_, req, reader, &up);
      if (refused) {
        res.status = refused->status;
        return;
      }
      // Accepted uploads respect the limits they were read under.
      uint64_t total = up.model.size();
      for (const auto& [name, bytes] : up.resources) total += bytes.size();
      if (up.model.empty() || total > config_.max_body_bytes || up.resources.size() >= config_.max_parts)
        __builtin_trap();
      res.status = 200;
    });
  }
  void run(const uint8_t* data, size_t size) {
    MemoryStream strm(data, size);
    bool closed = false;
    process_request(strm, true, closed, [](httplib::Request&) {});
  }

 private:
  server::ServerConfig config_;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static FuzzServer* server = new FuzzServer();
  server->run(data, size);
  return 0;
}
