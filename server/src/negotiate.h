// SPDX-License-Identifier: GPL-3.0-or-later
// Request header and query interpretation for the HTTP layer (RFC 9110 content negotiation,
// conditional requests, media types, query strings). Pure functions; thread-safe.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "bwthumb/api/params.h"

namespace bwthumb::server {

// The output format an `Accept` header prefers (RFC 9110 §12.5.1): the media range with the
// highest q among image/png (png), image/svg+xml (svg) and application/json (json); a more specific
// range overrides a less specific one for the same type; q=0 excludes. Ties go to png, then svg,
// then json. An absent or empty header means png. With offer_glb (style=fill) model/gltf-binary
// (glb) is offered too, last in the ties. nullopt: none of them is acceptable (406).
std::optional<engine::Format> negotiateFormat(std::string_view accept, bool offer_glb = false);

// True when `accept_encoding` allows gzip (RFC 9110 §12.5.3: "gzip" or "*" with q > 0, and gzip
// not excluded by q=0).
bool acceptsGzip(std::string_view accept_encoding);

// If-None-Match against the entity tag `etag` (with quotes), by the weak comparison of RFC 9110
// §13.1.2: "*" matches, a list matches when one of its members does, W/ prefixes are ignored.
bool noneMatchHits(std::string_view if_none_match, std::string_view etag);

// The media type of a Content-Type value, lower-cased, without parameters or spaces.
std::string mediaType(std::string_view content_type);

// The query of a request target (after '?'): '&'-separated pairs split at their first '=' (so
// fix=0=white is key "fix", value "0=white"), '+' and %XX decoded. Empty items are skipped.
api::KeyValues parseQuery(std::string_view target);

// A header value we emit: printable ASCII without CR/LF (others become '?'), at most `max_len`.
std::string headerSafe(std::string_view s, size_t max_len = 512);

// `Authorization: Bearer TOKEN` with the scheme compared case-insensitively; the token, or nullopt.
std::optional<std::string> bearerToken(std::string_view authorization);

}  // namespace bwthumb::server
