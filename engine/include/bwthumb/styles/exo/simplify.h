// SPDX-License-Identifier: GPL-3.0-or-later
// The exoskeleton's simplification (paper §5.3, issue #16 item 7): a coarse mesh of the network's
// patches, each triangulated from anchors on its boundary as in VSA's meshing (Cohen-Steiner,
// Alliez, Desbrun 2004, §5: anchors at patch junctions, refined by chord distance; a discrete
// constrained Delaunay triangulation by flooding from the anchors), and its symmetric Hausdorff
// distance to the input beside meshoptimizer's simplifier at the same triangle count.
//
//   Network + Model --simplifyNetwork--> SimplifiedMesh --writeSimplifiedGlb--> GLB bytes
//   Model + SimplifiedMesh --compareSimplification--> SimplifyReport (Hausdorff, meshoptimizer)
//
// Decisions: docs/decisions/exoskeleton.md D-exo-14, D-exo-15.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/result.h"
#include "bwthumb/styles/exo/network.h"

namespace bwthumb::engine::exo {

struct SimplifyOptions {
  // An anchor is added on a boundary chain where a chain vertex lies farther than this from the
  // chord between its anchors (VSA §5's chord criterion). Fraction of the bounding-box diagonal.
  double chord_tolerance = 0.01;
  // Rounds of interior anchors: in each, every flood region of a patch whose farthest vertex from
  // the patch's coarse triangles exceeds the chord tolerance gets that vertex as an anchor.
  int interior_rounds = 4;
  // Most surface samples per mesh for the Hausdorff distance (each way; vertices and triangle
  // centroids first, then area-proportional points; a mesh with more vertices takes an even
  // stride of them); compareSimplification takes four per input triangle, at least 20k. D-exo-19:
  // 20k bounds the comparison, which dominated a glb request (100k: 11 s of 12 on ToyCar).
  uint32_t hausdorff_samples = 20000;
  // Run meshoptimizer and the Hausdorff distances (compareSimplification) for the GLB's report.
  bool compare = true;
};

// A triangle mesh in the Model's normalised space.
struct SimplifiedMesh {
  std::vector<Vec3> vertices;                     // the anchors (Model vertex positions)
  std::vector<std::array<uint32_t, 3>> triangles;
  std::vector<uint32_t> triangle_patch;           // per triangle: Network patch
  std::vector<uint32_t> anchor_vertex;            // per vertex: the Model vertex it is
  uint32_t empty_patches = 0;                     // patches that produced no triangle
};

// Anchors and the per-patch triangulation over network.triangle_patch. Fails with
// kDeadlineExceeded only. Deterministic.
Result<SimplifiedMesh> simplifyNetwork(const Network& network, const Model& model,
                                       const SimplifyOptions& options, const Deadline& deadline);

// Symmetric Hausdorff distance between two triangle meshes (normalised units): the larger of the
// two one-sided maxima over `samples` surface points of each (vertices, centroids, then
// area-proportional low-discrepancy points), each distance exact to the other mesh (Embree closest-
// point queries). An empty mesh is at infinite distance from a non-empty one.
double hausdorffDistance(const std::vector<Vec3>& a_vertices,
                         const std::vector<std::array<uint32_t, 3>>& a_triangles,
                         const std::vector<Vec3>& b_vertices,
                         const std::vector<std::array<uint32_t, 3>>& b_triangles, uint32_t samples);

struct SimplifyReport {
  uint32_t input_triangles = 0;
  uint32_t triangles = 0;             // of the exoskeleton mesh
  uint32_t anchors = 0;
  double hausdorff = 0;               // exoskeleton mesh vs input, fraction of the bbox diagonal
  // meshopt_simplify at the same target (it may stop above it: it keeps borders and topology) and
  // meshopt_simplifySloppy (which reaches it), both with no error bound.
  uint32_t meshopt_triangles = 0;
  double meshopt_hausdorff = 0;
  uint32_t sloppy_triangles = 0;
  double sloppy_hausdorff = 0;
  std::vector<StageTiming> timings;
};

// Runs meshoptimizer on the Model at the mesh's triangle count and measures all three.
SimplifyReport compareSimplification(const Model& model, const SimplifiedMesh& mesh,
                                     const SimplifyOptions& options);

// Binary glTF of the mesh in the input's coordinates (undoing the Model's normalisation), one
// primitive without normals (viewers shade it flat, glTF 2.0 §3.7.2.1), the report (when given) in
// asset.extras.bwthumb_exoskeleton.
Result<std::vector<uint8_t>> writeSimplifiedGlb(const SimplifiedMesh& mesh, const Model& model,
                                                const SimplifyReport* report);

}  // namespace bwthumb::engine::exo
