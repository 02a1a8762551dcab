// SPDX-License-Identifier: GPL-3.0-or-later
// Decoders for compressed glTF geometry: EXT_meshopt_compression bufferViews (meshoptimizer) and
// KHR_draco_mesh_compression primitives (libdraco). Parameters are validated here because both
// libraries assert (abort) on invalid arguments instead of returning an error.
#include <draco/compression/decode.h>
#include <meshoptimizer.h>

#include "gltf_internal.h"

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

Result<DracoMesh> decodeDraco(ByteView data, int position_id, uint64_t max_bytes,
                              const std::string& what) {
  draco::DecoderBuffer buffer;
  buffer.Init(reinterpret_cast<const char*>(data.data()), data.size());
  auto type = draco::Decoder::GetEncodedGeometryType(&buffer);
  if (!type.ok() || type.value() != draco::TRIANGULAR_MESH)
    return malformed(what, "Draco data is not a triangle mesh");
  draco::Decoder decoder;
  auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
  if (!decoded.ok()) return malformed(what, "corrupt Draco data");
  std::unique_ptr<draco::Mesh> mesh = std::move(decoded).value();
  if (!mesh) return malformed(what, "corrupt Draco data");
  const uint64_t points = mesh->num_points();
  const uint64_t faces = mesh->num_faces();
  if (points * 12 + faces * 12 > max_bytes)
    return makeError(ErrorCode::kDecodedTooLarge, what + ": decoded Draco mesh is too large");
  const draco::PointAttribute* att = mesh->GetAttributeByUniqueId(position_id);
  if (att == nullptr) return malformed(what, "Draco data has no POSITION attribute");
  if (att->num_components() != 3) return malformed(what, "Draco POSITION is not 3-component");
  DracoMesh out;
  out.positions.resize(static_cast<size_t>(points) * 3);
  for (uint32_t p = 0; p < points; ++p) {
    const draco::AttributeValueIndex vi = att->mapped_index(draco::PointIndex(p));
    if (vi.value() >= att->size() ||
        !att->ConvertValue<float>(vi, 3, &out.positions[static_cast<size_t>(p) * 3]))
      return malformed(what, "corrupt Draco POSITION attribute");
  }
  out.indices.resize(static_cast<size_t>(faces) * 3);
  for (uint32_t f = 0; f < faces; ++f) {
    const auto& face = mesh->face(draco::FaceIndex(f));
    for (int k = 0; k < 3; ++k) {
      const uint32_t idx = face[k].value();
      if (idx >= points) return malformed(what, "Draco face index out of range");
      out.indices[static_cast<size_t>(f) * 3 + k] = idx;
    }
  }
  return out;
}

}  // namespace bwthumb::engine::gltf
