// SPDX-License-Identifier: GPL-3.0-or-later
#include "soup_builder.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace bwthumb::engine::formats {
namespace {

// As the glTF loader (D-load-3): squares of coordinate differences stay finite in float.
constexpr double kMaxCoordinate = 1e16;
constexpr size_t kMaxWarnings = 32;
// Soup bytes per triangle: 3 positions, its source, 3 corner ids.
constexpr uint64_t kSoupBytesPerTriangle = 3 * sizeof(Vec3f) + sizeof(TriangleSource) + 3 * sizeof(uint32_t);

bool isIdentity(const Mat4& m) {
  return m.m == Mat4::identity().m;
}

}  // namespace

Error malformed(ModelFormat format, std::string message) {
  return makeError(ErrorCode::kMalformedModel, std::string(modelFormatName(format)) + ": " + message);
}

SoupBuilder::SoupBuilder(ModelFormat format, const Limits& limits, const Deadline& deadline)
    : format_(format), limits_(limits), deadline_(deadline) {
  soup_.report.format = format;
  soup_.report.scenes_in_file = 1;
}

Status SoupBuilder::charge(uint64_t bytes, const std::string& what) {
  if (bytes > limits_.max_decoded_bytes || decoded_ > limits_.max_decoded_bytes - bytes)
    return makeError(ErrorCode::kDecodedTooLarge,
                     std::string(modelFormatName(format_)) + ": " + what + " needs more memory than allowed (" +
                         std::to_string(limits_.max_decoded_bytes) + " bytes)");
  decoded_ += bytes;
  return Ok{};
}

Status SoupBuilder::expect(uint64_t triangles) {
  const uint64_t have = soup_.triangles.size();
  if (triangles > limits_.max_triangles || have > limits_.max_triangles - triangles)
    return makeError(ErrorCode::kTooManyTriangles,
                     "the model has more triangles than allowed (" + std::to_string(limits_.max_triangles) + ")");
  if (auto st = charge(triangles * kSoupBytesPerTriangle, "the triangle soup"); !st) return st;
  const auto total = static_cast<size_t>(have + triangles);
  soup_.triangles.reserve(total);
  soup_.positions.reserve(total * 3);
  if (ids_ok_) soup_.corner_ids.reserve(total * 3);
  return Ok{};
}

Status SoupBuilder::beginInstance(MeshInstance instance, uint64_t id_range) {
  auto& r = soup_.report;
  if (r.node_instances >= limits_.max_nodes)
    return makeError(ErrorCode::kTooManyNodes, "too many mesh instances (more than " +
                                                   std::to_string(limits_.max_nodes) + ")");
  ++r.node_instances;
  if (!soup_.instances.empty()) id_base_ += id_range_;
  id_range_ = id_range;
  if (id_range == 0 || id_base_ + id_range > std::numeric_limits<uint32_t>::max()) ids_ok_ = false;
  if (!ids_ok_) soup_.corner_ids = {};
  flip_ = instance.world.det3() < 0;
  identity_ = isIdentity(instance.world);
  soup_.instances.push_back(std::move(instance));
  return Ok{};
}

Status SoupBuilder::addTriangle(const Vec3 (&corners)[3], const uint64_t* ids, uint32_t primitive) {
  assert(!soup_.instances.empty());
  if (soup_.triangles.size() >= limits_.max_triangles)
    return makeError(ErrorCode::kTooManyTriangles,
                     "the model has more triangles than allowed (" + std::to_string(limits_.max_triangles) + ")");
  if (soup_.triangles.size() == soup_.triangles.capacity()) {
    // More than was promised (a format without a count): grow by half, within the limit.
    const uint64_t n = soup_.triangles.size();
    const uint64_t grow = std::min<uint64_t>(std::max<uint64_t>(1024, n / 2), limits_.max_triangles - n);
    if (auto st = expect(grow); !st) return st;
  }
  const Mat4& w = soup_.instances.back().world;
  const int order[3] = {0, flip_ ? 2 : 1, flip_ ? 1 : 2};
  for (int k : order) {
    const Vec3 p = identity_ ? corners[k] : w.transformPoint(corners[k]);
    if (!isFinite(p) || std::abs(p.x) > kMaxCoordinate || std::abs(p.y) > kMaxCoordinate ||
        std::abs(p.z) > kMaxCoordinate)
      return makeError(ErrorCode::kInvalidGeometry,
                       std::string(modelFormatName(format_)) + ": non-finite or out-of-range vertex position");
    soup_.positions.push_back(Vec3f::from(p));
  }
  if (ids_ok_) {
    if (ids == nullptr) {
      ids_ok_ = false;
      soup_.corner_ids = {};
    } else {
      for (int k : order) {
        assert(ids[k] < id_range_);
        soup_.corner_ids.push_back(static_cast<uint32_t>(id_base_ + ids[k]));
      }
    }
  }
  soup_.triangles.push_back({static_cast<uint32_t>(soup_.instances.size() - 1), primitive});
  return Ok{};
}

Status SoupBuilder::tick() {
  if ((++ticks_ & 0xFFFF) == 0 && deadline_.expired())
    return makeError(ErrorCode::kDeadlineExceeded, "the thumbnail was not finished within the deadline",
                     "deadline passed while loading the model");
  return Ok{};
}

void SoupBuilder::warn(std::string message) {
  auto& w = soup_.report.warnings;
  for (const auto& x : w)
    if (x == message) return;
  if (w.size() < kMaxWarnings) w.push_back(std::move(message));
}

Result<MeshSoup> SoupBuilder::finish() {
  if (soup_.triangles.empty())
    return makeError(ErrorCode::kEmptyScene, std::string(modelFormatName(format_)) + ": the model has no triangles");
  if (!ids_ok_ || soup_.corner_ids.size() != soup_.positions.size()) soup_.corner_ids = {};
  soup_.report.triangles_in_scene = soup_.triangles.size();
  if (soup_.report.triangles_in_meshes == 0) soup_.report.triangles_in_meshes = soup_.triangles.size();
  if (soup_.report.nodes_in_file == 0) soup_.report.nodes_in_file = soup_.instances.size();
  return std::move(soup_);
}

// ---- TextCursor ----------------------------------------------------------------------------

void TextCursor::skipSpace(bool comments) {
  while (pos_ < s_.size()) {
    const char c = s_[pos_];
    if (c == '\n') {
      ++line_;
      ++pos_;
    } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
      ++pos_;
    } else if (comments && c == '#') {
      while (pos_ < s_.size() && s_[pos_] != '\n') ++pos_;
    } else {
      break;
    }
  }
}

void TextCursor::skipBlanks() {
  while (pos_ < s_.size() && (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\r')) ++pos_;
}

std::string_view TextCursor::token(bool comments) {
  skipSpace(comments);
  const size_t start = pos_;
  while (pos_ < s_.size()) {
    const char c = s_[pos_];
    if (c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v' || (comments && c == '#')) break;
    ++pos_;
  }
  return s_.substr(start, pos_ - start);
}

std::string_view TextCursor::restOfLine() {
  const size_t start = pos_;
  while (pos_ < s_.size() && s_[pos_] != '\n') ++pos_;
  size_t end = pos_;
  if (pos_ < s_.size()) {
    ++pos_;
    ++line_;
  }
  if (end > start && s_[end - 1] == '\r') --end;
  return s_.substr(start, end - start);
}

bool TextCursor::number(double* out, bool comments) {
  return parseDouble(token(comments), out);
}

bool TextCursor::unsignedInt(uint64_t* out, bool comments) {
  return parseUnsigned(token(comments), out);
}

bool parseDouble(std::string_view t, double* out) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  if (t.empty()) return false;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), *out);
  if (ec == std::errc::result_out_of_range) {
    *out = std::numeric_limits<double>::infinity();  // rejected as geometry
    return end == t.data() + t.size();
  }
  return ec == std::errc() && end == t.data() + t.size();
}

bool parseUnsigned(std::string_view t, uint64_t* out) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  if (t.empty()) return false;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), *out);
  return ec == std::errc() && end == t.data() + t.size();
}

}  // namespace bwthumb::engine::formats
