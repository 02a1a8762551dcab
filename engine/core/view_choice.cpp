// SPDX-License-Identifier: GPL-3.0-or-later
// view=auto and up=auto (docs/decisions/camera-render.md D-camera-7..9).
#include "bwthumb/core/view_choice.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <unordered_map>

#include "steps.h"

namespace bwthumb::engine {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
// Below this standardised third moment a horizontal axis has no usable skew for its sign.
constexpr double kNoSkew = 1e-3;

// Surface moments: area, centroid, covariance (exact triangle integrals), and triangle data.
struct Surface {
  double area = 0;
  Vec3 centroid;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  Vec3 oriented;  // Σ of the triangles' area vectors (zero for a closed surface)
};

Surface surfaceMoments(const Model& model) {
  Surface s;
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  Vec3 first;
  for (const auto& t : model.triangles) {
    const Vec3 a = model.vertices[t[0]].toDouble(), b = model.vertices[t[1]].toDouble(),
               c = model.vertices[t[2]].toDouble();
    const double area = 0.5 * length(cross(b - a, c - a));
    if (!(area > 0)) continue;
    s.area += area;
    s.oriented += cross(b - a, c - a) * 0.5;
    const Vec3 sum = a + b + c;
    first += sum * (area / 3.0);
    // ∫_T x xᵀ dA = A/12 (Σ vᵢ vᵢᵀ + (Σ vᵢ)(Σ vᵢ)ᵀ).
    Eigen::Vector3d va(a.x, a.y, a.z), vb(b.x, b.y, b.z), vc(c.x, c.y, c.z), vs(sum.x, sum.y, sum.z);
    second += (area / 12.0) * (va * va.transpose() + vb * vb.transpose() + vc * vc.transpose() +
                               vs * vs.transpose());
  }
  if (s.area > 0) {
    s.centroid = first / s.area;
    const Eigen::Vector3d g(s.centroid.x, s.centroid.y, s.centroid.z);
    s.covariance = second / s.area - g * g.transpose();
  }
  return s;
}

Vec3 toVec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// Any unit vector perpendicular to unit u.
Vec3 perpendicular(const Vec3& u) {
  const Vec3 t = std::abs(u.x) < 0.6 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  return normalize(cross(u, t));
}

struct Planar {
  Vec3 normal;  // unit, sign folded (n and -n are one face orientation)
  double area = 0;
};

// Triangle normals bucketed on a 1/64 grid with n and -n folded: faces of one plane share a bucket
// whatever the model's orientation (their normals are equal up to rounding). Largest first.
std::vector<Planar> planarFaces(const Model& model, double total_area, const UprightOptions& o) {
  struct Acc {
    Vec3 sum;
    double area = 0;
  };
  std::unordered_map<uint64_t, Acc> buckets;
  for (const auto& t : model.triangles) {
    const Vec3 a = model.vertices[t[0]].toDouble(), b = model.vertices[t[1]].toDouble(),
               c = model.vertices[t[2]].toDouble();
    const Vec3 n2 = cross(b - a, c - a);
    const double twice = length(n2);
    if (!(twice > 0)) continue;
    Vec3 n = n2 / twice;
    if (n.x < 0 || (n.x == 0 && (n.y < 0 || (n.y == 0 && n.z < 0)))) n = -n;
    auto q = [](double v) { return static_cast<uint64_t>(std::lround(v * 64.0) + 64) & 0xFF; };
    const uint64_t key = q(n.x) | (q(n.y) << 8) | (q(n.z) << 16);
    Acc& acc = buckets[key];
    acc.sum += n * (0.5 * twice);
    acc.area += 0.5 * twice;
  }
  std::vector<std::pair<uint64_t, Planar>> all;
  for (const auto& [key, acc] : buckets)
    if (acc.area >= o.planar_min_share * total_area) all.push_back({key, {normalize(acc.sum), acc.area}});
  std::sort(all.begin(), all.end(), [](const auto& x, const auto& y) {
    return x.second.area != y.second.area ? x.second.area > y.second.area : x.first < y.first;
  });
  std::vector<Planar> out;
  for (const auto& [key, p] : all) {
    // A face is planar when its bucket's normals agree (the summed normal is nearly unit area).
    if (out.size() >= o.max_planar) break;
    out.push_back(p);
  }
  return out;
}

struct Pose {
  double tipping = -INFINITY;  // radians
  double support_area = 0;
};

// Tipping angle of the surface centroid over the convex hull of the support when the model rests
// with `up` upwards: atan(distance from the centroid's foot to the hull's border / its height).
// Negative when the foot lies outside the hull (the pose is not stable).
Pose restingPose(const Model& model, const Vec3& centroid, const Vec3& up, double band) {
  double lo = INFINITY;
  for (const Vec3f& v : model.vertices) lo = std::min(lo, dot(v.toDouble(), up));
  const Vec3 a = perpendicular(up), b = cross(up, a);
  std::vector<cv::Point2f> support;
  for (const Vec3f& vf : model.vertices) {
    const Vec3 v = vf.toDouble();
    if (dot(v, up) <= lo + band)
      support.emplace_back(static_cast<float>(dot(v, a)), static_cast<float>(dot(v, b)));
  }
  const cv::Point2f foot(static_cast<float>(dot(centroid, a)), static_cast<float>(dot(centroid, b)));
  const double height = std::max(dot(centroid, up) - lo, 1e-9);
  Pose pose;
  std::vector<cv::Point2f> hull;
  if (support.size() >= 3) cv::convexHull(support, hull);
  if (hull.size() >= 3 && cv::contourArea(hull) > 0) {
    pose.support_area = cv::contourArea(hull);
    pose.tipping = std::atan2(cv::pointPolygonTest(hull, foot, true), height);
  } else {
    double nearest = INFINITY;
    for (const auto& p : support) nearest = std::min(nearest, double(cv::norm(p - foot)));
    pose.tipping = std::atan2(-nearest, height);
  }
  return pose;
}

}  // namespace

UprightFrame fixedFrame(UpAxis up) {
  UprightFrame f;
  if (up == UpAxis::kZ) {
    f.up = {0, 0, 1};
    f.front = {0, -1, 0};
  }
  return f;
}

Result<UprightReport> detectUpright(const Model& model, const UprightOptions& o) {
  const Surface s = surfaceMoments(model);
  if (!(s.area > 0))
    return makeError(ErrorCode::kEmptyScene, "the model has no geometry", "detectUpright: no area");
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(s.covariance);
  // Candidate up directions: the principal axes by increasing variance, then the planar faces.
  std::vector<Vec3> candidates;
  auto add = [&](const Vec3& u) {
    for (const Vec3& c : candidates)
      if (dot(c, u) > o.planar_cos) return;
    candidates.push_back(u);
  };
  // An open sheet (a leaf, a sign, one or two triangles) rests equally well on either side, and
  // the eigen-solver's sign of an axis depends on how the file is rotated: the side its faces face
  // goes first, so that the tie goes to the same side under any rotation (D-camera-10).
  const bool sheet = length(s.oriented) > 0.5 * s.area;
  auto facing = [&](Vec3 u) { return sheet && dot(u, s.oriented) < 0 ? -u : u; };
  for (int k = 0; k < 3; ++k) {
    const Vec3 e = facing(normalize(toVec(eig.eigenvectors().col(k))));
    add(e);
    add(-e);
  }
  const std::vector<Planar> planar = planarFaces(model, s.area, o);
  for (const Planar& p : planar) {
    add(facing(p.normal));
    add(-facing(p.normal));
  }

  Aabb box;
  for (const Vec3f& v : model.vertices) box.extend(v.toDouble());
  const double longest = std::max({box.extent().x, box.extent().y, box.extent().z});
  const double band = o.support_band * longest;

  UprightReport report;
  report.candidates = static_cast<int>(candidates.size());
  size_t best = 0;
  Pose best_pose;
  for (size_t i = 0; i < candidates.size(); ++i) {
    const Pose pose = restingPose(model, s.centroid, candidates[i], band);
    const bool better =
        pose.tipping > best_pose.tipping + o.tie_rad ||
        (pose.tipping > best_pose.tipping - o.tie_rad &&
         pose.support_area > best_pose.support_area * 1.05);
    if (i == 0 || better) best = i, best_pose = pose;
  }
  const Vec3 up = candidates[best];
  report.tipping_deg = best_pose.tipping / kDegToRad;

  // Horizontal axes: the principal axes of the covariance restricted to the ground plane.
  const Vec3 a = perpendicular(up), b = cross(up, a);
  const Eigen::Vector3d ea(a.x, a.y, a.z), eb(b.x, b.y, b.z);
  Eigen::Matrix2d c2;
  c2 << ea.dot(s.covariance * ea), ea.dot(s.covariance * eb), eb.dot(s.covariance * ea),
      eb.dot(s.covariance * eb);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig2(c2);
  const Eigen::Vector2d major = eig2.eigenvectors().col(1);
  Vec3 right = normalize(a * major.x() + b * major.y());
  const double lmin = std::max(eig2.eigenvalues()(0), 1e-300), lmax = eig2.eigenvalues()(1);
  if (!(lmax > lmin * o.distinct_variance)) {
    // A footprint without a longer side: the largest vertical planar face gives the axes; a flat
    // model (one plane holds 99% of the area) without one takes the ground-plane direction to its
    // vertex farthest from the centroid (a square: a diagonal; any of the equal ones shows the
    // same picture). D-camera-10.
    bool found = false;
    for (const Planar& p : planar)
      if (std::abs(dot(p.normal, up)) < 0.035) {
        right = normalize(p.normal - up * dot(p.normal, up));
        found = true;
        break;
      }
    const bool flat = !planar.empty() && planar.front().area >= 0.99 * s.area;
    if (!found && flat) {
      double farthest = 0;
      for (const Vec3f& vf : model.vertices) {
        Vec3 d = vf.toDouble() - s.centroid;
        d = d - up * dot(d, up);
        const double l = length(d);
        if (l > farthest * (1 + 1e-9)) farthest = l, right = d / l;
      }
    }
  }
  // Sign: of the horizontal axis along which the surface is the more skewed (third moment over
  // variance^1.5; surface samples: the triangle centroids, area-weighted), the third moment is made
  // non-negative. A model symmetric about the plane normal to `right` (a chair's width) has no
  // skew along it; its front-back skew then decides (front = right x up flips with right).
  const Vec3 front = cross(right, up);
  double m3r = 0, m3f = 0, m2r = 0, m2f = 0;
  for (const auto& t : model.triangles) {
    const Vec3 p0 = model.vertices[t[0]].toDouble(), p1 = model.vertices[t[1]].toDouble(),
               p2 = model.vertices[t[2]].toDouble();
    const double area = 0.5 * length(cross(p1 - p0, p2 - p0));
    const Vec3 c = (p0 + p1 + p2) / 3.0 - s.centroid;
    const double x = dot(c, right), z = dot(c, front);
    m2r += area * x * x;
    m2f += area * z * z;
    m3r += area * x * x * x;
    m3f += area * z * z * z;
  }
  double skew_r = m2r > 0 ? m3r / std::pow(m2r / s.area, 1.5) / s.area : 0;
  double skew_f = m2f > 0 ? m3f / std::pow(m2f / s.area, 1.5) / s.area : 0;
  const bool unsampled = m2r + m2f < 1e-6 * c2.trace() * s.area;  // samples at the centroid
  if (unsampled || (std::abs(skew_r) < kNoSkew && std::abs(skew_f) < kNoSkew)) {
    // Too few triangles for centroid samples to show a skew (one triangle: none at all): the
    // exact surface integrals, ∫x² dA = A/6 h₂(x₀,x₁,x₂) and ∫x³ dA = A/10 h₃(x₀,x₁,x₂) with hₖ
    // the complete homogeneous polynomials of the corners' coordinates (D-camera-10).
    m2r = m2f = m3r = m3f = 0;
    for (const auto& t : model.triangles) {
      const Vec3 p0 = model.vertices[t[0]].toDouble(), p1 = model.vertices[t[1]].toDouble(),
                 p2 = model.vertices[t[2]].toDouble();
      const double area = 0.5 * length(cross(p1 - p0, p2 - p0));
      auto moments = [&](const Vec3& axis, double& m2, double& m3) {
        const double x0 = dot(p0 - s.centroid, axis), x1 = dot(p1 - s.centroid, axis),
                     x2 = dot(p2 - s.centroid, axis);
        const double h2 = x0 * x0 + x1 * x1 + x2 * x2 + x0 * x1 + x1 * x2 + x0 * x2;
        m2 += area / 6.0 * h2;
        m3 += area / 10.0 * ((x0 + x1 + x2) * h2 - (x0 * x1 * (x0 + x1) + x1 * x2 * (x1 + x2) +
                                                    x0 * x2 * (x0 + x2)) - 2 * x0 * x1 * x2);
      };
      moments(right, m2r, m3r);
      moments(front, m2f, m3f);
    }
    skew_r = m2r > 0 ? m3r / std::pow(m2r / s.area, 1.5) / s.area : 0;
    skew_f = m2f > 0 ? m3f / std::pow(m2f / s.area, 1.5) / s.area : 0;
  }
  if ((std::abs(skew_r) >= std::abs(skew_f) ? skew_r : skew_f) < 0) right = -right;

  UprightFrame& f = report.frame;
  f.up = up;
  f.right = right;
  f.front = normalize(cross(right, up));
  Aabb in_frame;
  for (const Vec3f& vf : model.vertices) {
    const Vec3 v = vf.toDouble();
    in_frame.extend({dot(v, f.right), dot(v, f.up), dot(v, f.front)});
  }
  const Vec3 mid = in_frame.center(), ext = in_frame.extent();
  f.center = f.right * mid.x + f.up * mid.y + f.front * mid.z;
  f.scale = std::max(0.5 * std::max({ext.x, ext.y, ext.z}), 1e-12);
  return report;
}

std::string axisName(const Vec3& d) {
  static const char* kNames[] = {"+x", "+y", "+z", "-x", "-y", "-z"};
  for (int i = 0; i < 6; ++i) {
    Vec3 axis;
    axis[i % 3] = i < 3 ? 1.0 : -1.0;
    if (dot(normalize(d), axis) > std::cos(1.0 * kDegToRad)) return kNames[i];
  }
  return "auto";
}

Result<ViewParams> resolveView(const Model& model, ModelFormat format, const RayScene& scene,
                               const ViewParams& view, const ViewChoiceOptions& o,
                               const Deadline& deadline, ViewChoice* choice) {
  const auto t0 = std::chrono::steady_clock::now();
  ViewChoice c;
  ViewParams out = view;
  if (out.up == UpAxis::kFromFormat) out.up = zUpByConvention(format) ? UpAxis::kZ : UpAxis::kY;
  if (out.up == UpAxis::kAuto && !out.frame) {
    auto upright = detectUpright(model);
    if (!upright) return std::move(upright).error();
    out.frame = upright->frame;
    c.tipping_deg = upright->tipping_deg;
  }
  c.auto_up = view.up == UpAxis::kAuto;
  const UprightFrame frame = out.frame ? *out.frame : fixedFrame(out.up);
  c.up = frame.up;
  c.up_name = axisName(frame.up);

  if (out.auto_azimuth || out.auto_elevation) {
    if (model.vertices.empty() || scene.empty())
      return makeError(ErrorCode::kEmptyScene, "the model has no geometry", "resolveView: empty");
    if (o.side < 8 || o.side > 512 || o.azimuths.empty() || o.elevations.empty())
      return makeError(ErrorCode::kInvalidParameter, "invalid view-choice options",
                       "resolveView: options");
    c.auto_view = true;
    const std::vector<double> azimuths =
        out.auto_azimuth ? o.azimuths : std::vector<double>{out.azimuth_deg};
    const std::vector<double> elevations =
        out.auto_elevation ? o.elevations : std::vector<double>{out.elevation_deg};

    // Large parts (by surface area) and which of them are flat plates.
    double total_area = 0;
    for (const Component& comp : model.components) total_area += comp.area;
    std::vector<uint32_t> order(model.components.size());
    for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](uint32_t x, uint32_t y) {
      return model.components[x].area > model.components[y].area;
    });
    std::vector<int32_t> slot(model.components.size(), -1);
    struct Part {
      double weight;
      bool flat;
      Vec3 normal;
    };
    std::vector<Part> parts;
    for (uint32_t i : order) {
      const Component& comp = model.components[i];
      if (parts.size() >= o.max_parts || comp.area < o.large_part_share * total_area) break;
      const Vec3& he = comp.obb.half_extents;
      const bool flat = he.z < o.flat_ratio * he.x && he.y > 2 * o.flat_ratio * he.x;
      slot[i] = static_cast<int32_t>(parts.size());
      parts.push_back({comp.area, flat, comp.obb.axes[2]});
    }
    double parts_weight = 0;
    for (const Part& p : parts) parts_weight += p.weight;

    double radius = 0;
    for (const Vec3f& v : model.vertices)
      radius = std::max(radius, length(v.toDouble() - frame.center));

    struct Raw {
      double hits = 0, edges = 0, grazing = 0, underside = 0, edge_on = 0;
      std::vector<double> part_pixels;
    };
    std::vector<Raw> raw;
    std::vector<ViewScore> scores;
    const int n = o.side;
    std::vector<Ray> rays(static_cast<size_t>(n) * n);
    std::vector<RayHit> hits(rays.size());
    std::vector<int32_t> id(rays.size());
    const double grazing_cos = std::cos(75.0 * kDegToRad);
    const double edge_on_sin = std::sin(20.0 * kDegToRad);
    for (double el : elevations)
      for (double az : azimuths) {
        if (deadline.expired()) return deadlineError("view_choice");
        ViewParams v = out;
        v.azimuth_deg = az;
        v.elevation_deg = el;
        v.roll_deg = 0;
        v.frame = frame;
        const Camera cam = sphereCamera(v, radius, n, n);
        for (int y = 0; y < n; ++y)
          for (int x = 0; x < n; ++x) {
            Vec3 origin, dir;
            cam.ray(x + 0.5, y + 0.5, &origin, &dir);
            rays[static_cast<size_t>(y) * n + x] = Ray{Vec3f::from(origin), Vec3f::from(dir)};
          }
        scene.intersect(rays, hits);
        Raw r;
        r.part_pixels.assign(parts.size(), 0);
        for (size_t i = 0; i < hits.size(); ++i) {
          if (!hits[i].hit()) {
            id[i] = -1;
            continue;
          }
          const uint32_t comp = model.triangle_component[hits[i].triangle];
          id[i] = static_cast<int32_t>(comp);
          r.hits += 1;
          if (slot[comp] >= 0) r.part_pixels[slot[comp]] += 1;
          const Vec3 normal = normalize(hits[i].normal.toDouble());
          const Vec3 dir = rays[i].direction.toDouble();
          const double cosine = dot(normal, dir);
          if (std::abs(cosine) < grazing_cos) r.grazing += 1;
          const Vec3 visible = cosine > 0 ? -normal : normal;
          if (dot(visible, frame.up) < -0.3) r.underside += 1;
        }
        for (int y = 0; y < n; ++y)
          for (int x = 0; x < n; ++x) {
            const int32_t here = id[static_cast<size_t>(y) * n + x];
            if (x + 1 < n && here != id[static_cast<size_t>(y) * n + x + 1]) r.edges += 1;
            if (y + 1 < n && here != id[static_cast<size_t>(y + 1) * n + x]) r.edges += 1;
          }
        for (size_t p = 0; p < parts.size(); ++p)
          if (parts[p].flat) {
            const double facing = std::abs(dot(cam.forward, parts[p].normal));
            r.edge_on += parts[p].weight * std::max(0.0, 1.0 - facing / edge_on_sin);
          }
        raw.push_back(std::move(r));
        scores.push_back(ViewScore{.azimuth_deg = az, .elevation_deg = el});
      }

    double most_hits = 0, most_complexity = 0;
    std::vector<double> most_part(parts.size(), 0);
    for (const Raw& r : raw) {
      most_hits = std::max(most_hits, r.hits);
      if (r.hits > 0) most_complexity = std::max(most_complexity, r.edges / std::sqrt(r.hits));
      for (size_t p = 0; p < parts.size(); ++p) most_part[p] = std::max(most_part[p], r.part_pixels[p]);
    }
    if (!(most_hits > 0))
      return makeError(ErrorCode::kEmptyScene, "the model is not visible from any candidate view");
    size_t best = 0;
    for (size_t i = 0; i < raw.size(); ++i) {
      const Raw& r = raw[i];
      ViewScore& s = scores[i];
      s.area = r.hits / most_hits;
      if (parts_weight > 0) {
        double sum = 0;
        for (size_t p = 0; p < parts.size(); ++p)
          if (most_part[p] > 0) sum += parts[p].weight * r.part_pixels[p] / most_part[p];
        s.parts = sum / parts_weight;
        s.edge_on = r.edge_on / parts_weight;
      } else {
        s.parts = 1;
      }
      if (r.hits > 0) {
        s.complexity = most_complexity > 0 ? r.edges / std::sqrt(r.hits) / most_complexity : 0;
        s.grazing = r.grazing / r.hits;
        s.underside = r.underside / r.hits;
      }
      s.total = o.w_area * s.area + o.w_parts * s.parts + o.w_complexity * s.complexity -
                o.w_grazing * s.grazing - o.w_edge_on * s.edge_on - o.w_underside * s.underside;
      if (s.total > scores[best].total) best = i;
    }
    // Ties (within o.tie of the best) go to the candidate nearest the default view (the first
    // azimuth and elevation of the options), then to the earlier candidate.
    const double top = scores[best].total;
    auto unitOf = [](double az, double el) {
      return Vec3{std::cos(el * kDegToRad) * std::sin(az * kDegToRad), std::sin(el * kDegToRad),
                  std::cos(el * kDegToRad) * std::cos(az * kDegToRad)};
    };
    const Vec3 home = unitOf(o.azimuths.front(), o.elevations.front());
    double nearest = -2;
    for (size_t i = 0; i < scores.size(); ++i) {
      if (scores[i].total < top - o.tie) continue;
      const double closeness = dot(unitOf(scores[i].azimuth_deg, scores[i].elevation_deg), home);
      if (closeness > nearest + 1e-12) nearest = closeness, best = i;
    }
    out.azimuth_deg = scores[best].azimuth_deg;
    out.elevation_deg = scores[best].elevation_deg;
    out.auto_azimuth = out.auto_elevation = false;
    c.scores = std::move(scores);
  }
  c.azimuth_deg = out.azimuth_deg;
  c.elevation_deg = out.elevation_deg;
  c.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (choice) *choice = std::move(c);
  return out;
}

}  // namespace bwthumb::engine
