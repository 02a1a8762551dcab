// SPDX-License-Identifier: GPL-3.0-or-later
// Decoders for compressed glTF geometry: EXT_meshopt_compression bufferViews (meshoptimizer) and
// KHR_draco_mesh_compression primitives (libdraco). Parameters are validated here because both
// libraries assert (abort) on invalid arguments instead of returning an error. meshopt's cost is
// bounded from outside (its counts are checked against the compressed size first); libdraco's is
// not, so it runs in a killable child process (docs/decisions/load.md D-load-10, D-load-11).
#include <draco/compression/decode.h>
#include <meshoptimizer.h>

#include <algorithm>
#include <cstring>

#include "gltf_internal.h"
#include "isolated_run.h"

namespace bwthumb::engine::gltf {
namespace {
Error malformed(const std::string& what, const std::string& problem) {
  return makeError(ErrorCode::kMalformedModel, what + ": " + problem);
}
}  // namespace

Result<std::vector<uint8_t>> decodeMeshopt(const MeshoptView& v, const std::string& what) {
  const bool attributes = v.mode == "ATTRIBUTES";
  const bool triangles = v.mode == "TRIANGLES";
  const bool indices = v.mode == "INDICES";
  if (!attributes && !triangles && !indices)
    return malformed(what, "unknown EXT_meshopt_compression mode");
  if (attributes && (v.stride == 0 || v.stride > 256 || v.stride % 4 != 0))
    return malformed(what, "invalid meshopt byteStride for ATTRIBUTES");
  if ((triangles || indices) && v.stride != 2 && v.stride != 4)
    return malformed(what, "invalid meshopt byteStride for indices");
  if (triangles && v.count % 3 != 0)
    return malformed(what, "meshopt TRIANGLES count is not a multiple of 3");
  const std::string& f = v.filter;
  if (!f.empty() && f != "NONE") {
    if (!attributes) return malformed(what, "meshopt filter on index data");
    if (f == "OCTAHEDRAL" && v.stride != 4 && v.stride != 8)
      return malformed(what, "meshopt OCTAHEDRAL filter needs byteStride 4 or 8");
    if (f == "QUATERNION" && v.stride != 8)
      return malformed(what, "meshopt QUATERNION filter needs byteStride 8");
    if (f != "OCTAHEDRAL" && f != "QUATERNION" && f != "EXPONENTIAL")
      return malformed(what, "unknown meshopt filter");
  }
  // Best-case ratios of the codecs bound the output by the input before allocating it: a vertex
  // block spends at least 2 header bits per 16 bytes of a byte lane (64:1), the index codec at
  // least one code byte per triangle, the sequence codec one varint byte per index.
  const uint64_t size = v.source.size();
  if ((attributes && v.count * v.stride > size * 64 + 256) || (triangles && v.count / 3 > size) ||
      (indices && v.count > size))
    return malformed(what, "meshopt count does not fit the compressed size");
  std::vector<uint8_t> out(static_cast<size_t>(v.count * v.stride));
  if (v.count == 0) return out;
  const auto count = static_cast<size_t>(v.count);
  const auto stride = static_cast<size_t>(v.stride);
  int rc = 0;
  if (attributes)
    rc = meshopt_decodeVertexBuffer(out.data(), count, stride, v.source.data(), v.source.size());
  else if (triangles)
    rc = meshopt_decodeIndexBuffer(out.data(), count, stride, v.source.data(), v.source.size());
  else
    rc = meshopt_decodeIndexSequence(out.data(), count, stride, v.source.data(), v.source.size());
  if (rc != 0) return malformed(what, "corrupt meshopt data");
  if (f == "OCTAHEDRAL") meshopt_decodeFilterOct(out.data(), count, stride);
  if (f == "QUATERNION") meshopt_decodeFilterQuat(out.data(), count, stride);
  if (f == "EXPONENTIAL") meshopt_decodeFilterExp(out.data(), count, stride);
  return out;
}

// ---- Draco (KHR_draco_mesh_compression). ---------------------------------------------------

namespace {

// LEB128 unsigned varint of at most 5 bytes (Draco's varUI32).
bool readVarint(ByteView data, size_t* at, uint64_t* out) {
  uint64_t v = 0;
  for (int shift = 0; shift < 35; shift += 7) {
    if (*at >= data.size()) return false;
    const uint8_t b = data[(*at)++];
    v |= static_cast<uint64_t>(b & 0x7f) << shift;
    if ((b & 0x80) == 0) {
      *out = v;
      return v <= UINT32_MAX;
    }
  }
  return false;
}

constexpr uint16_t kDracoMetadataFlag = 0x8000;

// Per-job record at the start of a job's region of the shared result buffer.
struct DracoSlot {
  uint64_t points = 0;
  uint64_t faces = 0;
  int32_t error = 0;  // DracoFailure
  int32_t pad = 0;
};

enum DracoFailure : int32_t {
  kDracoOk = 0,
  kDracoCorrupt,
  kDracoNoPosition,
  kDracoPositionNot3,
  kDracoBadPosition,
  kDracoFaceIndex,
  kDracoTooManyPoints,
  kDracoTooManyFaces,
  kDracoOutOfMemory,
};

const char* failureText(int32_t f) {
  switch (f) {
    case kDracoNoPosition:
      return "Draco data has no POSITION attribute";
    case kDracoPositionNot3:
      return "Draco POSITION is not 3-component";
    case kDracoBadPosition:
      return "corrupt Draco POSITION attribute";
    case kDracoFaceIndex:
      return "Draco face index out of range";
    case kDracoTooManyPoints:
      return "Draco data has more points than its POSITION accessor declares";
    case kDracoTooManyFaces:
      return "Draco data has more triangles than its accessors declare";
    default:
      return "corrupt Draco data";
  }
}

struct SlotLayout {
  size_t offset = 0;  // of the DracoSlot; positions follow it, then indices
  size_t bytes = 0;
};

// Decodes one job into its region (runs in the child). Returns a DracoFailure.
int32_t decodeInto(const DracoJob& job, uint8_t* region) {
  draco::DecoderBuffer buffer;
  buffer.Init(reinterpret_cast<const char*>(job.data.data()), job.data.size());
  draco::Decoder decoder;
  auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
  if (!decoded.ok() || !decoded.value()) return kDracoCorrupt;
  const std::unique_ptr<draco::Mesh> mesh = std::move(decoded).value();
  const uint64_t points = mesh->num_points();
  const uint64_t faces = mesh->num_faces();
  if (points > job.max_points) return kDracoTooManyPoints;
  if (faces > job.max_faces) return kDracoTooManyFaces;
  const draco::PointAttribute* att = mesh->GetAttributeByUniqueId(job.position_id);
  if (att == nullptr) return kDracoNoPosition;
  if (att->num_components() != 3) return kDracoPositionNot3;
  auto* slot = reinterpret_cast<DracoSlot*>(region);
  auto* positions = reinterpret_cast<float*>(region + sizeof(DracoSlot));
  auto* indices = reinterpret_cast<uint32_t*>(region + sizeof(DracoSlot) + job.max_points * 12);
  for (uint32_t p = 0; p < points; ++p) {
    const draco::AttributeValueIndex vi = att->mapped_index(draco::PointIndex(p));
    if (vi.value() >= att->size() || !att->ConvertValue<float>(vi, 3, positions + p * 3ull))
      return kDracoBadPosition;
  }
  for (uint32_t f = 0; f < faces; ++f) {
    const auto& face = mesh->face(draco::FaceIndex(f));
    for (int k = 0; k < 3; ++k) {
      const uint32_t idx = face[k].value();
      if (idx >= points) return kDracoFaceIndex;
      indices[f * 3ull + k] = idx;
    }
  }
  slot->points = points;
  slot->faces = faces;
  return kDracoOk;
}

}  // namespace

Result<DracoHeader> readDracoHeader(ByteView data, const std::string& what) {
  // "DRACO", major, minor, encoder type, method, flags (u16 little-endian).
  if (data.size() < 11 || std::memcmp(data.data(), "DRACO", 5) != 0)
    return malformed(what, "Draco data has no Draco header");
  DracoHeader h;
  h.major = data[5];
  h.minor = data[6];
  h.encoder_type = data[7];
  h.method = data[8];
  const auto flags = static_cast<uint16_t>(data[9] | (data[10] << 8));
  if (h.encoder_type != 1) return malformed(what, "Draco data is not a triangle mesh");
  if (h.method > 1) return malformed(what, "unknown Draco encoding method");
  if (h.major != 2 || h.minor != 2 || (flags & kDracoMetadataFlag) != 0) return h;
  size_t at = 11;
  uint64_t first = 0, second = 0;
  if (h.method == 1) ++at;  // Edgebreaker traversal decoder type
  if (!readVarint(data, &at, &first) || !readVarint(data, &at, &second))
    return malformed(what, "Draco connectivity header is truncated");
  // Sequential: faces, then points. Edgebreaker: encoded vertices, then faces.
  h.faces = h.method == 0 ? first : second;
  h.vertices = h.method == 0 ? second : first;
  h.counts_known = true;
  return h;
}

std::chrono::nanoseconds dracoCpuBudget(const std::vector<DracoJob>& jobs) {
  uint64_t elements = 0, bytes = 0;
  for (const DracoJob& j : jobs) {
    elements += std::min(j.max_points, 3 * j.max_faces) + j.max_faces;
    bytes += j.data.size();
  }
  return std::chrono::milliseconds(20) + std::chrono::microseconds(2) * elements +
         std::chrono::nanoseconds(500) * bytes;
}

Result<std::vector<DracoMesh>> decodeDraco(const std::vector<DracoJob>& jobs,
                                           const Deadline& deadline) {
  std::vector<SlotLayout> layout(jobs.size());
  size_t total = sizeof(uint64_t);  // the child's "done" marker
  uint64_t elements = 0, bytes = 0;
  for (size_t i = 0; i < jobs.size(); ++i) {
    const DracoJob& j = jobs[i];
    auto h = readDracoHeader(j.data, j.what);
    if (!h) return std::move(h).error();
    if (h->counts_known && h->faces > j.max_faces)
      return malformed(j.what, "Draco header declares " + std::to_string(h->faces) +
                                   " triangles, its accessors " + std::to_string(j.max_faces));
    if (h->counts_known && h->vertices > j.max_points)
      return malformed(j.what, "Draco header declares " + std::to_string(h->vertices) +
                                   " vertices, its POSITION accessor " +
                                   std::to_string(j.max_points));
    layout[i].offset = total;
    layout[i].bytes = sizeof(DracoSlot) + j.max_points * 12 + j.max_faces * 12;
    total += (layout[i].bytes + 7) / 8 * 8;
    elements += j.max_points + j.max_faces;
    bytes += j.data.size();
  }
  std::vector<DracoMesh> out(jobs.size());
  if (jobs.empty()) return out;
  SharedBytes shared(total);
  if (shared.data() == nullptr)
    return makeError(ErrorCode::kDecodedTooLarge, "decoded Draco meshes do not fit in memory");
  uint8_t* base = shared.data();
  auto* done = reinterpret_cast<volatile uint64_t*>(base);
  auto child = [&]() -> int {
    for (size_t i = 0; i < jobs.size(); ++i) {
      int32_t f = kDracoOutOfMemory;
      try {
        f = decodeInto(jobs[i], base + layout[i].offset);
      } catch (const std::bad_alloc&) {
      }
      reinterpret_cast<DracoSlot*>(base + layout[i].offset)->error = f;
      if (f != kDracoOk) break;
    }
    *done = 1;
    return 0;
  };
  IsolationLimits limits;
  limits.cpu_budget = dracoCpuBudget(jobs);
  limits.extra_data_bytes = (64ull << 20) + elements * 256 + bytes * 16;
  const IsolatedResult run = runIsolated(child, limits, deadline);
  const std::string& first = jobs.front().what;
  switch (run.outcome) {
    case IsolatedOutcome::kFinished:
      break;
    case IsolatedOutcome::kOverBudget:
      return malformed(first, "Draco data costs more to decode than its size allows (" +
                                  std::to_string(limits.cpu_budget.count() / 1000000) +
                                  " ms CPU budget)");
    case IsolatedOutcome::kDeadline:
      return makeError(ErrorCode::kDeadlineExceeded,
                       "the thumbnail was not finished within the deadline",
                       "deadline passed while decoding Draco data");
    case IsolatedOutcome::kCrashed:
      return malformed(first, "corrupt Draco data (the decoder failed)");
    case IsolatedOutcome::kNotStarted:
      return makeError(ErrorCode::kInternal, "model could not be read",
                       "fork for the Draco decoder failed");
  }
  if (run.exit_code != 0 || *done != 1) return malformed(first, "corrupt Draco data");
  for (size_t i = 0; i < jobs.size(); ++i) {
    const uint8_t* region = base + layout[i].offset;
    const auto* slot = reinterpret_cast<const DracoSlot*>(region);
    if (slot->error == kDracoOutOfMemory)  // the allowance covers any mesh the accessors allow
      return malformed(jobs[i].what,
                       "Draco data needs more memory to decode than its accessors allow");
    if (slot->error != kDracoOk) return malformed(jobs[i].what, failureText(slot->error));
    if (slot->points > jobs[i].max_points || slot->faces > jobs[i].max_faces)
      return malformed(jobs[i].what, "corrupt Draco data");
    const auto* positions = reinterpret_cast<const float*>(region + sizeof(DracoSlot));
    const auto* indices =
        reinterpret_cast<const uint32_t*>(region + sizeof(DracoSlot) + jobs[i].max_points * 12);
    out[i].positions.assign(positions, positions + slot->points * 3);
    out[i].indices.assign(indices, indices + slot->faces * 3);
    for (uint32_t idx : out[i].indices)  // the child's memory is not trusted blindly
      if (idx >= slot->points) return malformed(jobs[i].what, "Draco face index out of range");
  }
  return out;
}

}  // namespace bwthumb::engine::gltf
