// SPDX-License-Identifier: GPL-3.0-or-later
#include "bwthumb/api/errors.h"

#include <array>
#include <cassert>

namespace bwthumb::api {

using engine::ErrorCode;

namespace {
// Keep in step with engine::ErrorCode and api/openapi.json (components.schemas.Problem).
constexpr std::array<ErrorMapping, 14> kTable{{
    {ErrorCode::kMalformedModel, 400, "malformed_model", "The model is not valid glTF 2.0"},
    {ErrorCode::kUnsupportedModel, 422, "unsupported_model", "The model uses an unsupported feature"},
    {ErrorCode::kMissingResource, 400, "missing_resource", "A resource the model names was not supplied"},
    {ErrorCode::kForbiddenUri, 400, "forbidden_uri", "The model names a URI that is not allowed"},
    {ErrorCode::kInvalidGeometry, 422, "invalid_geometry", "The model's geometry cannot be rendered"},
    {ErrorCode::kEmptyScene, 422, "empty_scene", "The model has nothing to render"},
    {ErrorCode::kInputTooLarge, 413, "input_too_large", "The upload is too large"},
    {ErrorCode::kTooManyTriangles, 422, "too_many_triangles", "The model has too many triangles"},
    {ErrorCode::kTooManyNodes, 422, "too_many_nodes", "The model has too many nodes"},
    {ErrorCode::kDecodedTooLarge, 422, "decoded_too_large", "The model decodes to too much data"},
    {ErrorCode::kTooManyPixels, 422, "too_many_pixels", "The requested image is too large"},
    {ErrorCode::kInvalidParameter, 400, "invalid_parameter", "A request parameter is invalid"},
    {ErrorCode::kDeadlineExceeded, 504, "deadline_exceeded", "The thumbnail took too long"},
    {ErrorCode::kInternal, 500, "internal", "Internal error"},
}};
}  // namespace

const ErrorMapping& mapError(ErrorCode code) {
  for (const auto& m : kTable)
    if (m.code == code) return m;
  assert(false && "ErrorCode missing from kTable");
  return kTable.back();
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
