// SPDX-License-Identifier: GPL-3.0-or-later
#include "bwthumb/core/limits.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

const char* errorCodeName(ErrorCode code) {
  switch (code) {
    case ErrorCode::kMalformedModel: return "malformed_model";
    case ErrorCode::kUnsupportedModel: return "unsupported_model";
    case ErrorCode::kMissingResource: return "missing_resource";
    case ErrorCode::kForbiddenUri: return "forbidden_uri";
    case ErrorCode::kInvalidGeometry: return "invalid_geometry";
    case ErrorCode::kEmptyScene: return "empty_scene";
    case ErrorCode::kInputTooLarge: return "input_too_large";
    case ErrorCode::kTooManyTriangles: return "too_many_triangles";
    case ErrorCode::kTooManyNodes: return "too_many_nodes";
    case ErrorCode::kDecodedTooLarge: return "decoded_too_large";
    case ErrorCode::kTooManyPixels: return "too_many_pixels";
    case ErrorCode::kInvalidParameter: return "invalid_parameter";
    case ErrorCode::kDeadlineExceeded: return "deadline_exceeded";
    case ErrorCode::kInternal: return "internal";
  }
  return "internal";
}

std::string Limits::validate() const {
  if (max_input_bytes == 0) return "max_input_bytes must be positive";
  if (max_triangles == 0) return "max_triangles must be positive";
  if (max_nodes == 0) return "max_nodes must be positive";
  if (max_decoded_bytes == 0) return "max_decoded_bytes must be positive";
  if (max_internal_side < 64 || max_internal_side > 16384)
    return "max_internal_side must be within [64, 16384]";
  if (max_output_side < 8 || max_output_side > 16384)
    return "max_output_side must be within [8, 16384]";
  if (max_outputs == 0 || max_outputs > 256) return "max_outputs must be within [1, 256]";
  if (max_fill_voxels < 16 || max_fill_voxels > 512) return "max_fill_voxels must be within [16, 512]";
  if (max_fill_triangles == 0) return "max_fill_triangles must be positive";
  if (max_fill_bytes == 0) return "max_fill_bytes must be positive";
  return {};
}

}  // namespace bwthumb::engine
