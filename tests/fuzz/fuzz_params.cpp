// SPDX-License-Identifier: GPL-3.0-or-later
// libFuzzer target: the request-parameter parser. The input is a query string ("k=v&k=v", no
// percent-decoding: httplib decodes before the service sees it, so any byte may reach the parser).
// Accepted parameters are expanded into engine requests and their canonical form, as the service does.
#include <cstddef>
#include <cstdint>
#include <string>

#include "bwthumb/api/params.h"

using namespace bwthumb;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string s(reinterpret_cast<const char*>(data), size);
  api::KeyValues kv;
  size_t pos = 0;
  while (pos <= s.size()) {
    size_t end = s.find('&', pos);
    if (end == std::string::npos) end = s.size();
    const std::string item = s.substr(pos, end - pos);
    const size_t eq = item.find('=');
    if (eq == std::string::npos)
      kv.emplace_back(item, "");
    else
      kv.emplace_back(item.substr(0, eq), item.substr(eq + 1));
    pos = end + 1;
  }
  auto params = api::parseRenderParams(kv);
  if (!params) return 0;
  if (params->formats.empty()) params->formats.push_back(engine::Format::kPng);
  const uint32_t side = api::internalLongSide(*params);
  auto requests = api::outputRequests(*params, side);
  if (requests.empty()) __builtin_trap();  // an accepted request asks for at least one output
  (void)api::analysisOptions(*params);
  (void)api::canonicalParams(*params);
  return 0;
}
