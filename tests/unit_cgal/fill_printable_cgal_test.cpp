// SPDX-License-Identifier: GPL-3.0-or-later
// printable=true (issue #17 item 6) checked by an independent library: CGAL Polygon Mesh Processing
// says the combined mesh is closed, free of self-intersections and one connected piece. The only
// CGAL unit in the tests (compiled as an object library of its own, tests/CMakeLists.txt).
#include <gtest/gtest.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>

#include "bwthumb/styles/fill/fill.h"
#include "scenes.h"

namespace bwthumb::engine::fill {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
namespace PMP = CGAL::Polygon_mesh_processing;

TEST(FillPrintableCgal, ClosedSelfIntersectionFreeOnePiece) {
  test::SceneDesc s;
  s.meshes.push_back(test::boxMesh("bar", {-1, -0.3, -0.2}, {1, 0.3, 0.2}));
  s.meshes.push_back(test::cylinderMesh("post", 0.3, 1.6, 32));
  s.nodes.push_back({"a", 0, test::translation({-1.5, 0, 0})});
  s.nodes.push_back({"b", 0, test::translation({1.5, 0, 0})});
  s.nodes.push_back({"c", 1, test::translation({0, 1.5, 0})});
  auto model = buildModel(test::toSoup(s), {});
  ASSERT_TRUE(model.ok());
  const ShapeGraph shapes = findCongruentComponents(*model, {}, Deadline::never());
  for (Pattern p : {Pattern::kCrossedPlanes, Pattern::kParallelPlanes, Pattern::kRings,
                    Pattern::kTubes, Pattern::kSplines, Pattern::kVoronoi, Pattern::kBranches})
  {
    FillOptions o;
    o.resolution = 80;
    o.printable = true;
    o.pattern = p;
    auto r = stylize(*model, shapes, o, Deadline::never());
    ASSERT_TRUE(r.ok()) << patternName(p);
    const Mesh& m = r->combined;
    ASSERT_FALSE(m.triangles.empty()) << patternName(p);
    SurfaceMesh sm;
    std::vector<SurfaceMesh::Vertex_index> vs;
    vs.reserve(m.vertices.size());
    for (const auto& v : m.vertices) vs.push_back(sm.add_vertex(Kernel::Point_3(v.x, v.y, v.z)));
    size_t rejected = 0;
    for (const auto& t : m.triangles)
      if (sm.add_face(vs[t[0]], vs[t[1]], vs[t[2]]) == SurfaceMesh::null_face()) ++rejected;
    EXPECT_EQ(rejected, 0u) << patternName(p) << ": non-manifold triangles";
    EXPECT_TRUE(CGAL::is_closed(sm)) << patternName(p);
    EXPECT_FALSE(PMP::does_self_intersect(sm)) << patternName(p);
    auto fcc = sm.add_property_map<SurfaceMesh::Face_index, std::size_t>("f:cc").first;
    EXPECT_EQ(PMP::connected_components(sm, fcc), 1u) << patternName(p);
    EXPECT_TRUE(PMP::is_outward_oriented(sm)) << patternName(p);
    EXPECT_EQ(r->pieces, 1u) << patternName(p);
  }
}

}  // namespace
}  // namespace bwthumb::engine::fill
