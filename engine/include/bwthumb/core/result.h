// SPDX-License-Identifier: GPL-3.0-or-later
// Error values and an expected-style Result<T> for everything that can fail because of bad input.
// Programmer errors are asserts; bad input is an Error carrying a stable code, an internal message
// (for logs only) and a public message (safe to show a client: names the problem, never internals).
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace bwthumb::engine {

// Stable error codes. errorCodeName (engine/core/result.cpp) is the one table of their
// machine-readable names, used by the CLI's manifests and, as the problem `code`, by the service;
// api/src/errors.cpp adds the HTTP status and title of each. Adding a code: a name in
// errorCodeName, a row in api/src/errors.cpp (a static_assert there checks the count and order),
// an entry in api/openapi.json's Problem `code` enum (test ErrorTable.*). kInternal stays last.
enum class ErrorCode {
  kMalformedModel,       // not parseable as glTF 2.0 (JSON, GLB container, references, accessors)
  kUnsupportedModel,     // valid glTF that uses something we refuse (required geometry extension)
  kMissingResource,      // a buffer URI that the caller did not supply
  kForbiddenUri,         // absolute, parent-relative, or non-data: scheme URI
  kInvalidGeometry,      // NaN/Inf positions, zero-extent bounds
  kEmptyScene,           // valid glTF with nothing to render
  kInputTooLarge,        // input bytes over Limits::max_input_bytes
  kTooManyTriangles,     // triangles after instancing over Limits::max_triangles
  kTooManyNodes,         // node instances over Limits::max_nodes
  kDecodedTooLarge,      // decoded (decompressed/expanded) bytes over Limits::max_decoded_bytes
  kTooManyPixels,        // requested render/output resolution over Limits
  kInvalidParameter,     // a request/view/option value out of range
  kDeadlineExceeded,     // the job's deadline passed between stages
  kInternal,             // a bug or an unexpected library failure; never caused by input alone
};

inline constexpr int kErrorCodeCount = static_cast<int>(ErrorCode::kInternal) + 1;

// The stable, machine-readable name of a code ("malformed_model"); "internal" for a value that is
// not an ErrorCode.
const char* errorCodeName(ErrorCode code);

struct Error {
  ErrorCode code = ErrorCode::kInternal;
  std::string public_message;    // one line, safe for clients
  std::string internal_message;  // details for logs; may name library messages and paths
};

inline Error makeError(ErrorCode code, std::string public_message, std::string internal_message = {}) {
  return Error{code, std::move(public_message), std::move(internal_message)};
}

// Result<T>: either a value or an Error. Accessing the wrong alternative is a programmer error.
template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}      // NOLINT(google-explicit-constructor)
  Result(Error error) : v_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & { assert(ok()); return std::get<0>(v_); }
  const T& value() const& { assert(ok()); return std::get<0>(v_); }
  T&& value() && { assert(ok()); return std::get<0>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

  const Error& error() const& { assert(!ok()); return std::get<1>(v_); }
  Error&& error() && { assert(!ok()); return std::get<1>(std::move(v_)); }

 private:
  std::variant<T, Error> v_;
};

// Result<void> equivalent.
struct Ok {};
using Status = Result<Ok>;

}  // namespace bwthumb::engine
