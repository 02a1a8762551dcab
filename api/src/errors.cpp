// SPDX-License-Identifier: GPL-3.0-or-later
#include "bwthumb/api/errors.h"

#include <array>
#include <cassert>

namespace bwthumb::api {

using engine::ErrorCode;

namespace {
// The HTTP status and title of every engine::ErrorCode. The machine-readable name is the engine's
// (engine::errorCodeName), the one table of names; api/openapi.json (components.schemas.Problem)
// lists them (ErrorTable.* tests check both).
struct StatusRow {
  ErrorCode code;
  int http_status;
  const char* title;
};
constexpr std::array<StatusRow, engine::kErrorCodeCount> kStatus{{
    {ErrorCode::kMalformedModel, 400, "The model is not valid glTF 2.0"},
    {ErrorCode::kUnsupportedModel, 422, "The model uses an unsupported feature"},
    {ErrorCode::kMissingResource, 400, "A resource the model names was not supplied"},
    {ErrorCode::kForbiddenUri, 400, "The model names a URI that is not allowed"},
    {ErrorCode::kInvalidGeometry, 422, "The model's geometry cannot be rendered"},
    {ErrorCode::kEmptyScene, 422, "The model has nothing to render"},
    {ErrorCode::kInputTooLarge, 413, "The upload is too large"},
    {ErrorCode::kTooManyTriangles, 422, "The model has too many triangles"},
    {ErrorCode::kTooManyNodes, 422, "The model has too many nodes"},
    {ErrorCode::kDecodedTooLarge, 422, "The model decodes to too much data"},
    {ErrorCode::kTooManyPixels, 422, "The requested image is too large"},
    {ErrorCode::kInvalidParameter, 400, "A request parameter is invalid"},
    {ErrorCode::kDeadlineExceeded, 504, "The thumbnail took too long"},
    {ErrorCode::kInternal, 500, "Internal error"},
}};

// Rows in ErrorCode order, so that a code indexes its row.
constexpr bool inCodeOrder() {
  for (size_t i = 0; i < kStatus.size(); ++i)
    if (static_cast<size_t>(kStatus[i].code) != i) return false;
  return true;
}
static_assert(inCodeOrder(),
              "kStatus must list every engine::ErrorCode once, in declaration order");

const std::array<ErrorMapping, engine::kErrorCodeCount>& table() {
  static const auto t = [] {
    std::array<ErrorMapping, engine::kErrorCodeCount> out{};
    for (size_t i = 0; i < kStatus.size(); ++i)
      out[i] = {kStatus[i].code, kStatus[i].http_status, engine::errorCodeName(kStatus[i].code),
                kStatus[i].title};
    return out;
  }();
  return t;
}
}  // namespace

const ErrorMapping& mapError(ErrorCode code) {
  const auto i = static_cast<size_t>(code);
  assert(i < table().size() && "not an engine::ErrorCode");
  return i < table().size() ? table()[i] : table().back();
}

int exitCodeFor(ErrorCode code) {
  switch (code) {
    case ErrorCode::kInternal: return 1;
    case ErrorCode::kDeadlineExceeded: return 4;
    case ErrorCode::kInputTooLarge:
    case ErrorCode::kTooManyTriangles:
    case ErrorCode::kTooManyNodes:
    case ErrorCode::kDecodedTooLarge:
    case ErrorCode::kTooManyPixels: return 3;
    default: return 2;
  }
}

}  // namespace bwthumb::api
