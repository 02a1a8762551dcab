// SPDX-License-Identifier: GPL-3.0-or-later
// Private to the engine: what the non-glTF loaders (STL, OBJ, PLY, OFF, 3MF) share. SoupBuilder
// fills a MeshSoup under the Limits (triangles, node instances, decoded bytes, coordinate range)
// so that each loader only parses; TextCursor reads whitespace-separated tokens from borrowed
// bytes without ever reading past them.
#pragma once

#include <charconv>
#include <cstdint>
#include <string>
#include <string_view>

#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine::formats {

Error malformed(ModelFormat format, std::string message);

class SoupBuilder {
 public:
  SoupBuilder(ModelFormat format, const Limits& limits, const Deadline& deadline);

  // Counts `bytes` of intermediate data against Limits::max_decoded_bytes (kDecodedTooLarge).
  Status charge(uint64_t bytes, const std::string& what);
  // Promises up to `triangles` more soup triangles: checks max_triangles and the soup's bytes
  // (charged), then reserves. Call before parsing them; addTriangle checks the limit again.
  Status expect(uint64_t triangles);
  // Starts a mesh instance (max_nodes). `id_range` > 0: the instance's triangles carry vertex ids
  // in [0, id_range) (corners with equal ids have bit-identical local positions); 0: no ids, and
  // the soup then has no corner ids at all. `world` transforms its local positions.
  Status beginInstance(MeshInstance instance, uint64_t id_range);
  // Adds a triangle of the current instance: local positions, optional ids (< id_range). Checks
  // the triangle limit, transforms, checks finiteness and range (kInvalidGeometry), swaps two
  // corners under a mirroring world matrix. `primitive` goes into TriangleSource::primitive.
  Status addTriangle(const Vec3 (&corners)[3], const uint64_t* ids = nullptr, uint32_t primitive = 0);
  // Deadline check every 64 Ki calls (kDeadlineExceeded).
  Status tick();
  void warn(std::string message);
  LoadReport& report() { return soup_.report; }
  uint64_t triangles() const { return soup_.triangles.size(); }
  // kEmptyScene when there is no triangle.
  Result<MeshSoup> finish();

 private:
  ModelFormat format_;
  Limits limits_;
  Deadline deadline_;
  MeshSoup soup_;
  uint64_t decoded_ = 0;
  uint64_t id_base_ = 0, id_range_ = 0;
  bool ids_ok_ = true, flip_ = false, identity_ = true;
  uint32_t ticks_ = 0;
};

// Whitespace-separated tokens of borrowed text. Never reads outside the bytes.
class TextCursor {
 public:
  explicit TextCursor(std::string_view text) : s_(text) {}
  bool atEnd() const { return pos_ >= s_.size(); }
  size_t pos() const { return pos_; }
  size_t line() const { return line_; }
  void seek(size_t pos) { pos_ = pos; }
  std::string_view rest() const { return s_.substr(pos_); }
  // Skips spaces, tabs, CR, LF (and, with `comments`, '#' to end of line).
  void skipSpace(bool comments);
  // Skips spaces and tabs only (stays on the line).
  void skipBlanks();
  // The next token (empty at the end), after skipSpace(comments).
  std::string_view token(bool comments = false);
  // The rest of the current line (without CR/LF), moving past its newline.
  std::string_view restOfLine();
  // Parses the next token as a number; false when it is not one (NaN/Inf are numbers here: the
  // builder rejects them as geometry).
  bool number(double* out, bool comments = false);
  bool unsignedInt(uint64_t* out, bool comments = false);

 private:
  std::string_view s_;
  size_t pos_ = 0;
  size_t line_ = 1;
};

bool parseDouble(std::string_view token, double* out);
bool parseUnsigned(std::string_view token, uint64_t* out);

}  // namespace bwthumb::engine::formats
