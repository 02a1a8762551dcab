// SPDX-License-Identifier: GPL-3.0-or-later
// The fill style's only CGAL translation unit: primitive detection by Efficient RANSAC (§5.1: "we
// determine the geometric primitive that is most similar to the segment"; planes, spheres,
// cylinders, cones). A plain double kernel: RANSAC needs no exact predicates, and it compiles
// faster than EPICK.
#include <CGAL/Random.h>
#include <CGAL/Shape_detection/Efficient_RANSAC.h>
#include <CGAL/Simple_cartesian.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "styles/fill/fill_internal.h"

namespace bwthumb::engine::fill::detail {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Vector = Kernel::Vector_3;
using Pwn = std::pair<Point, Vector>;
using PwnVector = std::vector<Pwn>;
using PointMap = CGAL::First_of_pair_property_map<Pwn>;
using NormalMap = CGAL::Second_of_pair_property_map<Pwn>;
using Traits =
    CGAL::Shape_detection::Efficient_RANSAC_traits<Kernel, PwnVector, PointMap, NormalMap>;
using Ransac = CGAL::Shape_detection::Efficient_RANSAC<Traits>;
using PlaneShape = CGAL::Shape_detection::Plane<Traits>;
using SphereShape = CGAL::Shape_detection::Sphere<Traits>;
using CylinderShape = CGAL::Shape_detection::Cylinder<Traits>;
using ConeShape = CGAL::Shape_detection::Cone<Traits>;

Vec3 toVec(const Vector& v) { return normalize(Vec3{v.x(), v.y(), v.z()}); }
Vec3 toVec(const Point& p) { return Vec3{p.x(), p.y(), p.z()}; }

}  // namespace

std::vector<DetectedPrimitive> detectPrimitives(const std::vector<Vec3>& points,
                                                const std::vector<Vec3>& normals, double diagonal,
                                                uint64_t seed) {
  std::vector<DetectedPrimitive> out;
  if (points.size() < 32 || points.size() != normals.size() || !(diagonal > 0)) return out;
  PwnVector input;
  input.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i)
    input.emplace_back(Point(points[i].x, points[i].y, points[i].z),
                       Vector(normals[i].x, normals[i].y, normals[i].z));

  // Efficient RANSAC draws from CGAL's thread-local default generator; reseeding it makes the
  // detection a function of the request's seed (same seed, same bytes).
  CGAL::get_default_random() = CGAL::Random(static_cast<unsigned>(seed ^ (seed >> 32)));

  Ransac ransac;
  ransac.set_input(input);
  ransac.add_shape_factory<PlaneShape>();
  ransac.add_shape_factory<SphereShape>();
  ransac.add_shape_factory<CylinderShape>();
  ransac.add_shape_factory<ConeShape>();
  Ransac::Parameters parameters;
  parameters.probability = 0.05;
  parameters.min_points = std::max<std::size_t>(24, input.size() / 40);
  parameters.epsilon = 0.01 * diagonal;
  parameters.cluster_epsilon = 0.05 * diagonal;
  parameters.normal_threshold = 0.9;
  ransac.detect(parameters);

  const double n = static_cast<double>(input.size());
  for (const auto& shape : ransac.shapes()) {
    DetectedPrimitive p;
    p.coverage = static_cast<double>(shape->indices_of_assigned_points().size()) / n;
    if (const auto* plane = dynamic_cast<const PlaneShape*>(shape.get())) {
      p.type = Primitive::kPlane;
      p.axis = toVec(plane->plane_normal());
      p.point = p.axis * (-plane->d());
    } else if (const auto* sphere = dynamic_cast<const SphereShape*>(shape.get())) {
      p.type = Primitive::kSphere;
      p.point = toVec(sphere->center());
      p.radius = sphere->radius();
    } else if (const auto* cylinder = dynamic_cast<const CylinderShape*>(shape.get())) {
      p.type = Primitive::kCylinder;
      p.axis = toVec(cylinder->axis().to_vector());
      p.point = toVec(cylinder->axis().point(0));
      p.radius = cylinder->radius();
    } else if (const auto* cone = dynamic_cast<const ConeShape*>(shape.get())) {
      p.type = Primitive::kCone;
      p.axis = toVec(cone->axis());
      p.point = toVec(cone->apex());
      p.angle = cone->angle();
    } else {
      continue;
    }
    if (!isFinite(p.axis) || !isFinite(p.point) || !std::isfinite(p.radius)) continue;
    out.push_back(p);
  }
  std::stable_sort(out.begin(), out.end(), [](const DetectedPrimitive& a,
                                              const DetectedPrimitive& b) {
    return a.coverage > b.coverage;
  });
  return out;
}

}  // namespace bwthumb::engine::fill::detail
