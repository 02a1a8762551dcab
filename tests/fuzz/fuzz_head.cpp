// SPDX-License-Identifier: GPL-3.0-or-later
// libFuzzer target: what the connection layer and the HTTP layer read from untrusted request
// bytes before any handler runs (server/src/http_server.h, negotiate.h): the request-head
// examination (framing, limits), then the header values the service interprets (Accept,
// Accept-Encoding, If-None-Match, Authorization, Content-Type) and the query string.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <variant>

#include "http_server.h"
#include "negotiate.h"

using namespace bwthumb::server;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  ConnectionLimits limits;
  limits.max_headers = 32;
  limits.max_header_bytes = 4096;
  const size_t len = headLength(bytes);
  if (len > bytes.size()) __builtin_trap();
  if (len > 0) {
    auto r = examineHead(bytes.substr(0, len), limits);
    if (auto* h = std::get_if<RequestHead>(&r)) {
      if (h->head_bytes != len) __builtin_trap();
      if (h->chunked && h->content_length) __builtin_trap();  // never both
    } else {
      const auto& refusal = std::get<HeadRefusal>(r);
      if (refusal.status < 400 || refusal.status > 599 || refusal.code.empty()) __builtin_trap();
    }
  }
  // The same bytes as header values and as a request target.
  (void)negotiateFormat(bytes);
  (void)acceptsGzip(bytes);
  (void)noneMatchHits(bytes, "\"0123456789abcdef\"");
  (void)bearerToken(bytes);
  (void)mediaType(bytes);
  for (const auto& [k, v] : parseQuery(bytes))
    if (k.size() > size || v.size() > size) __builtin_trap();
  (void)headerSafe(bytes, 64);
  return 0;
}
