// SPDX-License-Identifier: GPL-3.0-or-later
#include "upload.h"

#include <cctype>
#include <chrono>
#include <set>

#include "http_server.h"
#include "negotiate.h"

namespace bwthumb::server {

std::optional<ProblemInfo> checkContentType(const std::string& content_type) {
  // Media types are case-insensitive (RFC 9110 §8.3.1).
  // The other formats (STL, OBJ, PLY, OFF, 3MF): the engine sniffs the content (load_model.h).
  static const std::set<std::string> kTypes{"model/gltf-binary", "model/gltf+json", "application/octet-stream",
                                            "application/json", "multipart/form-data", "model/stl",
                                            "application/sla", "model/obj", "model/3mf", "model/x-ply",
                                            "model/x-off"};
  if (!kTypes.count(mediaType(content_type)))
    return ProblemInfo{415, "unsupported_media_type", "Unsupported media type",
                       "Content-Type must be model/gltf-binary, model/gltf+json, model/stl, application/sla, "
                       "model/obj, model/3mf, model/x-ply, model/x-off, application/octet-stream, "
                       "application/json or multipart/form-data"};
  return std::nullopt;
}

std::optional<ProblemInfo> readUpload(const ServerConfig& config, const httplib::Request& req,
                                      const httplib::ContentReader& reader, Upload* up) {
  const auto started = std::chrono::steady_clock::now();
  const auto body_deadline = started + std::chrono::milliseconds(config.body_timeout_ms);
  std::optional<ProblemInfo> refused;
  const ProblemInfo too_large{413, "input_too_large", "The upload is too large",
                              "the request body exceeds " + std::to_string(config.max_body_bytes) + " bytes"};
  // Refuse by the declared length before reading a byte.
  if (req.has_header("Content-Length")) {
    const std::string declared = req.get_header_value("Content-Length");
    uint64_t n = 0;
    bool digits = !declared.empty() && declared.size() <= 19;
    for (char c : declared) digits = digits && std::isdigit(static_cast<unsigned char>(c));
    if (digits) n = std::stoull(declared);
    if (!digits || n > config.max_body_bytes) return too_large;
  }
  // The client stopped sending for read_timeout_ms: 408 like a body past body_timeout_ms.
  auto stalled = [&] {
    return ProblemInfo{408, "body_timeout", "The upload was too slow",
                       "the request body stalled for " + std::to_string(config.read_timeout_ms) + " ms"};
  };
  auto over = [&](size_t more) {
    up->bytes += more;
    if (up->bytes > config.max_body_bytes) {
      refused = too_large;
      return true;
    }
    if (std::chrono::steady_clock::now() > body_deadline) {
      refused = ProblemInfo{408, "body_timeout", "The upload was too slow",
                            "the request body did not arrive within " + std::to_string(config.body_timeout_ms) + " ms"};
      return true;
    }
    return false;
  };
  if (req.is_multipart_form_data()) {
    std::string* current = nullptr;
    unsigned parts = 0;
    // After a refusal that is not about size or time, the rest of the body (already known to be
    // within max_body_bytes and still bounded by the body deadline) is read and dropped, so that
    // the client finishes sending and reads the answer instead of a reset connection.
    bool discarding = false;
    auto refuse = [&](ProblemInfo problem) {
      refused = std::move(problem);
      discarding = true;
      up->model.clear();
      up->resources.clear();
      current = nullptr;
      return true;
    };
    bool ok = reader(
        [&](const httplib::MultipartFormData& part) {
          if (discarding) return true;
          if (++parts > config.max_parts) {
            return refuse(ProblemInfo{413, "too_many_parts", "Too many parts",
                                      "at most " + std::to_string(config.max_parts) + " multipart parts are accepted"});
          }
          if (part.name == "model") {
            if (!up->model.empty() || current == &up->model)
              return refuse(
                  ProblemInfo{400, "invalid_multipart", "Malformed multipart body", "more than one 'model' part"});
            current = &up->model;
            up->format_hint = engine::modelFormatFromMediaType(part.content_type);
            if (up->format_hint == engine::ModelFormat::kUnknown)
              up->format_hint = engine::modelFormatFromFileName(part.filename);
          } else {
            if (part.name.empty() || part.name.size() > 1024 || up->resources.count(part.name)) {
              return refuse(ProblemInfo{400, "invalid_multipart", "Malformed multipart body",
                                        "every part needs a unique name (the URI the model uses)"});
            }
            current = &up->resources[part.name];
          }
          return true;
        },
        [&](const char* data, size_t len) {
          if (over(len)) return false;
          if (discarding) return true;
          if (!current) return false;  // content before any part header: malformed
          current->append(data, len);
          return true;
        });
    if (refused) return refused;
    if (!ok && GuardedServer::readTimedOut()) return stalled();
    if (!ok) return ProblemInfo{400, "invalid_multipart", "Malformed multipart body", "the multipart body could not be parsed"};
    if (up->model.empty())
      return ProblemInfo{400, "missing_model", "No model", "the multipart body has no non-empty 'model' part"};
    return std::nullopt;
  }
  up->format_hint = engine::modelFormatFromMediaType(req.get_header_value("Content-Type"));
  bool ok = reader([&](const char* data, size_t len) {
    if (over(len)) return false;
    up->model.append(data, len);
    return true;
  });
  if (refused) return refused;
  if (!ok && GuardedServer::readTimedOut()) return stalled();
  if (!ok) return ProblemInfo{400, "invalid_body", "Unreadable body", "the request body could not be read"};
  if (up->model.empty()) return ProblemInfo{400, "empty_body", "Empty body", "the request body is empty: send the model"};
  return std::nullopt;
}

}  // namespace bwthumb::server
