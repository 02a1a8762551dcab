// SPDX-License-Identifier: GPL-3.0-or-later
// The fill-pattern style (Kratt et al., "Non-Realistic 3D Object Stylization"): every segment of
// the model is analysed (PCA of its volume, RANSAC primitives, §5), fill patterns are ranked for it
// (§5.3), generated and clipped against (or grown inside) the segment's volume (§6), and meshed back
// into a new 3D model in the input's coordinates. Outputs: a GLB (writeGlb), a MeshSoup that the
// B&W pipeline renders as a thumbnail (toSoup), and the structures for format=json.
//
// Units: every length parameter is a fraction of the longest side of the model's bounding box (the
// paper normalises models to the unit cube, §6.1). Internally the engine's normalised space spans
// [-1, 1] on the longest side, so one unit-cube length is two normalised units.
// Thread safety: all functions are reentrant; no shared state.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "bwthumb/core/geometry.h"
#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/result.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/output.h"

namespace bwthumb::engine::fill {

// The pattern library (§3 Fig. 3): four clipping patterns, two oriented growth patterns (§6.1) and
// two seed-point growth patterns (§6.2).
enum class Pattern : uint8_t {
  kParallelPlanes,  // slabs perpendicular to the main axis, joined by a spine along it
  kCrossedPlanes,   // two orthogonal slab families (main and second axis)
  kRings,           // slabs perpendicular to the main axis, kept only near the surface (hollow)
  kTubes,           // hollow pipes along the main axis on a square lattice
  kSplines,         // splines through samples near the surface, swept as generalized cylinders
  kSpirals,         // a helix along the main axis at the largest enclosed radius per base point
  kVoronoi,         // 3D Voronoi cell walls of seeds inside the volume
  kBranches,        // space-colonisation branches grown towards attractors near the surface
};
inline constexpr int kPatternCount = 8;
inline constexpr std::array<Pattern, kPatternCount> kAllPatterns{
    Pattern::kParallelPlanes, Pattern::kCrossedPlanes, Pattern::kRings,   Pattern::kTubes,
    Pattern::kSplines,        Pattern::kSpirals,       Pattern::kVoronoi, Pattern::kBranches};
// Query spelling: parallel_planes, crossed_planes, rings, tubes, splines, spirals, voronoi,
// branches.
std::string_view patternName(Pattern pattern);
std::optional<Pattern> patternByName(std::string_view name);

// RANSAC primitive types (§5.1; CGAL Efficient RANSAC).
enum class Primitive : uint8_t { kPlane, kSphere, kCylinder, kCone };
std::string_view primitiveName(Primitive primitive);

// The segment's shape class from RANSAC coverage (§5.1: "box-, ellipsoid- or cone-like"; we add
// cylinder-like and irregular, D-fill-3).
enum class ShapeClass : uint8_t { kBox, kEllipsoid, kCylinder, kCone, kIrregular };
std::string_view shapeClassName(ShapeClass shape);

struct DetectedPrimitive {
  Primitive type = Primitive::kPlane;
  double coverage = 0;  // share of the segment's surface samples assigned to it, [0, 1]
  Vec3 axis;            // plane normal / cylinder or cone axis (unit), normalised space
  Vec3 point;           // a point on the plane / axis; the cone apex; the sphere centre
  double radius = 0;    // sphere or cylinder radius, normalised units
  double angle = 0;     // cone half-angle, radians
};

// Evidence behind the ranking of one segment (§5.1), normalised space.
struct Evidence {
  uint64_t interior_voxels = 0;  // voxel centres inside the segment (PCA samples)
  bool thickened = false;        // no interior: the surface was thickened into a volume (D-fill-2)
  Vec3 centroid;
  std::array<Vec3, 3> axes;            // PCA axes, by descending eigenvalue, right-handed
  std::array<double, 3> eigenvalues{};  // variances along axes (normalised units^2), descending
  std::array<double, 3> extent_lo{}, extent_hi{};  // interior samples projected on each axis
  double ratio21 = 0, ratio32 = 0, ratio31 = 0;    // l2/l1, l3/l2, l3/l1
  uint64_t ransac_samples = 0;                     // surface samples given to RANSAC
  std::vector<DetectedPrimitive> primitives;       // by descending coverage
  std::array<double, 4> coverage{};                // per Primitive type, summed
  ShapeClass shape = ShapeClass::kIrregular;
  // Thin tubes (D-fill-14): tube_radius = 2 V / A (the radius of a tube of the segment's interior
  // volume V and surface area A); centreline_length, the length of its voxel centreline (0 when
  // not measured); thin: tube-like and too thin for slabs, which would cut it into beads.
  double tube_radius = 0;
  double centreline_length = 0;
  bool thin = false;
};

struct RankedPattern {
  Pattern pattern = Pattern::kCrossedPlanes;
  double score = 0;    // higher is better; only the order is meaningful
  std::string reason;  // one line naming the evidence that produced the score
};

// The parameters a pattern was generated with (normalised space, §5.1).
struct PatternParams {
  Pattern pattern = Pattern::kCrossedPlanes;
  Vec3 origin;                   // pattern phase origin (the segment centroid)
  std::array<Vec3, 3> axes;      // axes[0] is the main axis (RANSAC axis for cylinders/cones)
  std::array<double, 3> spacing{};  // slab/tube spacing along each axis, normalised units
  double thickness = 0;          // wall / tube diameter, normalised units
  double epsilon = 0;            // growth band depth below the surface, normalised units
  uint32_t count = 0;            // planes, rings, tubes, curves, cells or branch nodes generated
  uint64_t seed = 0;
  // Thin segments (D-fill-14): splines and spirals follow the segment's curved centreline instead
  // of the straight main axis; tube_radius is the segment's (Evidence::tube_radius).
  bool along_centreline = false;
  double tube_radius = 0;
};

// A triangle mesh in the input's (world) coordinates, outward winding.
struct Mesh {
  std::vector<Vec3f> vertices;
  std::vector<std::array<uint32_t, 3>> triangles;
};

struct Segment {
  std::vector<uint32_t> components;  // Model component indices, ascending
  uint32_t congruence_class = 0;     // ShapeGraph class of its largest component
  uint32_t ranking_from = 0;         // segment whose evidence ranked this one (congruent: D-fill-4)
  Evidence evidence;
  std::vector<RankedPattern> ranking;  // every pattern, best first
  PatternParams params;                // the chosen pattern and how it was generated
  Mesh mesh;                           // empty when printable (see Stylized::combined)
  // Per triangle of mesh, the pattern piece it belongs to (one slab, ring, tube or Voronoi wall),
  // 0..pieces-1; empty: one piece. The thumbnail draws each piece as a component (D-fill-15).
  std::vector<uint32_t> piece_of_triangle;
  uint64_t raw_triangles = 0;          // triangles before decimation
};

struct Timing {
  std::string stage;
  double ms = 0;      // wall time
  double cpu_ms = 0;  // CPU time of the whole process (all threads) over the same interval
};

struct Stylized {
  std::vector<Segment> segments;
  bool printable = false;
  Mesh combined;            // printable: all segments and connectors as one closed piece
  uint32_t connectors = 0;  // printable: connector paths added
  uint32_t pieces = 0;      // connected pieces of the output (combined or summed over segments)
  double voxel = 0;         // voxel edge, normalised units
  std::vector<Timing> timings;  // per stage, summed over segments
  std::vector<std::string> warnings;
};

// Options of the whole style. Lengths: fractions of the model's longest side (see top).
struct FillOptions {
  std::optional<Pattern> pattern;              // nullopt: top-ranked per segment (pattern=auto)
  std::map<uint32_t, Pattern> segment_pattern;  // explicit pattern per segment index (wins)
  double thickness = 0;   // wall / tube diameter; 0: automatic (2.5 voxels)
  double spacing = 0;     // pattern spacing along the main axis; 0: from the PCA (§5.1)
  double epsilon = 0.01;  // growth band below the surface (§6.1)
  uint64_t seed = 1;      // every random choice (RANSAC, samples, seeds) derives from it
  uint32_t resolution = 192;  // voxels along the longest side of the model's bounding box
  bool printable = false;     // one closed, manifold piece (shell-free connectors, D-fill-6)
  double min_wall = 0.008;    // printable: minimum wall and connector diameter
  // Segments (§4): components with fewer interior voxels than this share of the largest are merged
  // into the nearest larger segment; at most max_segments are kept (the rest merged likewise).
  double min_segment_share = 0.002;
  uint32_t max_segments = 48;
  uint32_t max_triangles_per_segment = 60000;  // decimation target (meshoptimizer)
  bool decimate = true;  // false: keep volumeToMesh's triangles (no vertex moves at all)
  uint32_t ransac_samples = 6000;              // RANSAC samples of the whole model: a segment gets
                                               // 4x its area share of them, 800 at least, this at most
  unsigned threads = 1;  // OpenVDB's (TBB) work runs in an arena of this many threads; 0: all cores
  // Distance band in voxels; 0: the band the chosen pattern reads (D-fill-11). A wider band gives
  // the same mesh at more cost.
  uint32_t band_voxels = 0;
};

// Validates ranges; an empty string when valid, else a message naming the bad field.
std::string validate(const FillOptions& options);

// The whole style: segments, analysis, ranking, generation, clipping, meshing (and, when
// printable, connectors). Fails with kInvalidParameter (bad options, an explicit pattern for a
// segment index that does not exist), kEmptyScene (no triangles), kDeadlineExceeded (checked
// between stages and segments). Deterministic for equal inputs and options.
Result<Stylized> stylize(const Model& model, const ShapeGraph& shapes, const FillOptions& options,
                         const Deadline& deadline);

struct GlbOptions {
  bool normals = true;  // per-vertex normals (area-weighted)
  std::string generator = "bwthumb fill";
};
// Binary glTF 2.0: one node per segment (named "segment N <pattern>"), one mesh per non-empty
// segment; or one node "printable" with the combined mesh. Deterministic bytes. Fails with
// kInternal only when tinygltf fails to serialise.
Result<std::vector<uint8_t>> writeGlb(const Stylized& stylized, const GlbOptions& options = {});

// The stylized model as a world-space soup, one instance per segment (or one for the combined
// printable mesh), ready for buildModel and the B&W pipeline.
MeshSoup toSoup(const Stylized& stylized);

// The facade's request and result of this style (fill::Request, fill::Rendered) are declared in
// bwthumb/engine.h beside the other styles': its thumbnails go through the B&W style.

}  // namespace bwthumb::engine::fill
