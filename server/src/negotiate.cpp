// SPDX-License-Identifier: GPL-3.0-or-later
#include "negotiate.h"

#include <array>
#include <charconv>

namespace bwthumb::server {

namespace {

std::string lowerCopy(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// Splits a comma-separated header list, skipping empty members.
std::vector<std::string_view> members(std::string_view list) {
  std::vector<std::string_view> out;
  while (!list.empty()) {
    const size_t comma = list.find(',');
    const std::string_view item = trim(list.substr(0, comma));
    if (!item.empty()) out.push_back(item);
    if (comma == std::string_view::npos) break;
    list.remove_prefix(comma + 1);
  }
  return out;
}

struct Range {
  std::string type;  // lower-cased "type/subtype" or a coding name
  double q = 1.0;
};

// "type/sub;a=b;q=0.5" -> {"type/sub", 0.5}. An unparseable q counts as 0 (not acceptable).
Range parseRange(std::string_view item) {
  Range r;
  const size_t semi = item.find(';');
  r.type = lowerCopy(trim(item.substr(0, semi)));
  std::string_view params = semi == std::string_view::npos ? std::string_view() : item.substr(semi + 1);
  while (!params.empty()) {
    const size_t next = params.find(';');
    std::string_view p = trim(params.substr(0, next));
    if (p.size() >= 2 && (p[0] == 'q' || p[0] == 'Q') && p[1] == '=') {
      std::string_view v = trim(p.substr(2));
      double q = 0;
      auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), q);
      r.q = (ec == std::errc() && end == v.data() + v.size() && q >= 0 && q <= 1) ? q : 0;
    }
    if (next == std::string_view::npos) break;
    params.remove_prefix(next + 1);
  }
  return r;
}

// The q an Accept header gives `type` ("image/png"): the most specific matching range decides.
double qualityOf(const std::vector<Range>& ranges, std::string_view type) {
  const std::string major(type.substr(0, type.find('/')));
  int best_specificity = -1;
  double q = 0;
  for (const auto& r : ranges) {
    int specificity = -1;
    if (r.type == type) specificity = 2;
    else if (r.type == major + "/*") specificity = 1;
    else if (r.type == "*/*") specificity = 0;
    if (specificity > best_specificity) {
      best_specificity = specificity;
      q = r.q;
    }
  }
  return q;
}

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string decodeComponent(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') {
      out += ' ';
    } else if (s[i] == '%' && i + 2 < s.size() && hexValue(s[i + 1]) >= 0 &&
               hexValue(s[i + 2]) >= 0) {
      out += static_cast<char>(hexValue(s[i + 1]) * 16 + hexValue(s[i + 2]));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

// The opaque part of an entity tag: W/"x" and "x" both give "x".
std::string_view opaqueTag(std::string_view tag) {
  tag = trim(tag);
  if (tag.size() >= 2 && (tag[0] == 'W' || tag[0] == 'w') && tag[1] == '/') tag.remove_prefix(2);
  return tag;
}

}  // namespace

std::optional<engine::Format> negotiateFormat(std::string_view accept, bool offer_glb) {
  if (trim(accept).empty()) return engine::Format::kPng;
  std::vector<Range> ranges;
  for (auto item : members(accept)) ranges.push_back(parseRange(item));
  static constexpr std::array<std::pair<const char*, engine::Format>, 4> kOffered{{
      {"image/png", engine::Format::kPng},
      {"image/svg+xml", engine::Format::kSvg},
      {"application/json", engine::Format::kJson},
      {"model/gltf-binary", engine::Format::kGlb},
  }};
  std::optional<engine::Format> best;
  double best_q = 0;
  for (const auto& [type, format] : kOffered) {
    if (format == engine::Format::kGlb && !offer_glb) continue;
    const double q = qualityOf(ranges, type);
    if (q > best_q) {
      best_q = q;
      best = format;
    }
  }
  return best;
}

bool acceptsGzip(std::string_view accept_encoding) {
  std::vector<Range> ranges;
  for (auto item : members(accept_encoding)) ranges.push_back(parseRange(item));
  double q = 0;
  int specificity = -1;
  for (const auto& r : ranges) {
    const int s = r.type == "gzip" || r.type == "x-gzip" ? 1 : r.type == "*" ? 0 : -1;
    if (s > specificity) {
      specificity = s;
      q = r.q;
    }
  }
  return q > 0;
}

bool noneMatchHits(std::string_view if_none_match, std::string_view etag) {
  const std::string_view mine = opaqueTag(etag);
  for (auto member : members(if_none_match)) {
    if (member == "*") return true;
    if (opaqueTag(member) == mine) return true;
  }
  return false;
}

std::string mediaType(std::string_view content_type) {
  return lowerCopy(trim(content_type.substr(0, content_type.find(';'))));
}

api::KeyValues parseQuery(std::string_view target) {
  api::KeyValues out;
  const size_t q = target.find('?');
  if (q == std::string_view::npos) return out;
  std::string_view query = target.substr(q + 1);
  if (const size_t hash = query.find('#'); hash != std::string_view::npos) query = query.substr(0, hash);
  while (!query.empty()) {
    const size_t amp = query.find('&');
    const std::string_view item = query.substr(0, amp);
    if (!item.empty()) {
      const size_t eq = item.find('=');
      out.emplace_back(decodeComponent(item.substr(0, eq)),
                       eq == std::string_view::npos ? std::string() : decodeComponent(item.substr(eq + 1)));
    }
    if (amp == std::string_view::npos) break;
    query.remove_prefix(amp + 1);
  }
  return out;
}

std::string headerSafe(std::string_view s, size_t max_len) {
  std::string out;
  for (char c : s) {
    if (out.size() >= max_len) break;
    out += (c >= 0x20 && c < 0x7f) ? c : '?';
  }
  return out;
}

std::optional<std::string> bearerToken(std::string_view authorization) {
  authorization = trim(authorization);
  const size_t sp = authorization.find(' ');
  if (sp == std::string_view::npos || lowerCopy(authorization.substr(0, sp)) != "bearer") return std::nullopt;
  return std::string(trim(authorization.substr(sp + 1)));
}

}  // namespace bwthumb::server
