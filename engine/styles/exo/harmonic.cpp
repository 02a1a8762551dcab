// SPDX-License-Identifier: GPL-3.0-or-later
// Harmonic fields of §4.3, Eq. 1: cotangent Laplacian, Dirichlet conditions on ∂R, one sparse
// Cholesky factorisation (Eigen SimplicialLDLT) per region for all its priors.
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>

#include "bwthumb/styles/exo/network.h"

namespace bwthumb::engine::exo {
namespace {

constexpr double kMinWeight = 1e-6;  // D-exo-4

uint32_t localIndex(const std::vector<uint32_t>& vertices, uint32_t v) {
  auto it = std::lower_bound(vertices.begin(), vertices.end(), v);
  if (it == vertices.end() || *it != v) return kNone;
  return static_cast<uint32_t>(it - vertices.begin());
}

double cotangent(const Vec3& a, const Vec3& b) {  // cot of the angle between a and b
  const double s = length(cross(a, b));
  const double c = dot(a, b);
  if (s <= 1e-300) return 0.0;
  return c / s;
}

// Symmetric cotangent weights w_uv over local vertex pairs (u < v), summed over the region's
// triangles, clamped below at kMinWeight.
std::vector<Eigen::Triplet<double>> cotWeights(const Model& model,
                                               const std::vector<uint32_t>& triangles,
                                               const std::vector<uint32_t>& vertices) {
  std::vector<Eigen::Triplet<double>> w;
  w.reserve(triangles.size() * 3);
  for (uint32_t t : triangles) {
    const auto& tri = model.triangles[t];
    uint32_t l[3];
    Vec3 p[3];
    for (int k = 0; k < 3; ++k) {
      l[k] = localIndex(vertices, tri[k]);
      p[k] = model.vertices[tri[k]].toDouble();
    }
    for (int k = 0; k < 3; ++k) {
      const int i = (k + 1) % 3, j = (k + 2) % 3;  // edge (i, j) opposite corner k
      if (l[i] == l[j] || l[i] == kNone || l[j] == kNone) continue;
      const double c = 0.5 * cotangent(p[i] - p[k], p[j] - p[k]);
      w.emplace_back(std::min(l[i], l[j]), std::max(l[i], l[j]), c);
    }
  }
  // Sum duplicates, then clamp.
  Eigen::SparseMatrix<double> m(static_cast<Eigen::Index>(vertices.size()),
                                static_cast<Eigen::Index>(vertices.size()));
  m.setFromTriplets(w.begin(), w.end());
  std::vector<Eigen::Triplet<double>> out;
  out.reserve(static_cast<size_t>(m.nonZeros()));
  for (int k = 0; k < m.outerSize(); ++k)
    for (Eigen::SparseMatrix<double>::InnerIterator it(m, k); it; ++it)
      out.emplace_back(static_cast<int>(it.row()), static_cast<int>(it.col()),
                       std::max(kMinWeight, it.value()));
  return out;
}

}  // namespace

std::vector<uint32_t> regionVertices(const Model& model, const std::vector<uint32_t>& triangles) {
  std::vector<uint32_t> v;
  v.reserve(triangles.size() * 3 / 2 + 3);
  for (uint32_t t : triangles)
    for (uint32_t c : model.triangles[t]) v.push_back(c);
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  return v;
}

std::vector<std::vector<double>> harmonicFields(const Model& model,
                                                const std::vector<uint32_t>& triangles,
                                                const std::vector<uint32_t>& vertices,
                                                const std::vector<uint32_t>& dirichlet,
                                                const std::vector<std::vector<uint32_t>>& ones) {
  const size_t nv = vertices.size();
  std::vector<std::vector<double>> fields(ones.size(), std::vector<double>(nv, 0.0));
  if (ones.empty() || nv == 0) return fields;
  std::vector<uint8_t> fixed(nv, 0);
  for (uint32_t v : dirichlet)
    if (uint32_t l = localIndex(vertices, v); l != kNone) fixed[l] = 1;
  for (size_t i = 0; i < ones.size(); ++i)
    for (uint32_t v : ones[i])
      if (uint32_t l = localIndex(vertices, v); l != kNone) {
        fixed[l] = 1;
        fields[i][l] = 1.0;
      }
  // Free vertices get consecutive unknown indices.
  std::vector<int> unknown(nv, -1);
  int nu = 0;
  for (size_t v = 0; v < nv; ++v)
    if (!fixed[v]) unknown[v] = nu++;
  if (nu == 0) return fields;
  const auto weights = cotWeights(model, triangles, vertices);
  std::vector<Eigen::Triplet<double>> a;
  a.reserve(weights.size() * 2 + static_cast<size_t>(nu));
  std::vector<double> diag(static_cast<size_t>(nu), 0.0);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(nu, static_cast<Eigen::Index>(ones.size()));
  for (const auto& w : weights) {
    const int u = w.row(), v = w.col();
    const double c = w.value();
    const int iu = unknown[static_cast<size_t>(u)], iv = unknown[static_cast<size_t>(v)];
    if (iu >= 0) diag[static_cast<size_t>(iu)] += c;
    if (iv >= 0) diag[static_cast<size_t>(iv)] += c;
    if (iu >= 0 && iv >= 0) {
      a.emplace_back(iu, iv, -c);
      a.emplace_back(iv, iu, -c);
    } else if (iu >= 0) {
      for (size_t f = 0; f < ones.size(); ++f) rhs(iu, static_cast<Eigen::Index>(f)) += c * fields[f][static_cast<size_t>(v)];
    } else if (iv >= 0) {
      for (size_t f = 0; f < ones.size(); ++f) rhs(iv, static_cast<Eigen::Index>(f)) += c * fields[f][static_cast<size_t>(u)];
    }
  }
  // A free vertex with no edge at all (isolated) gets a unit diagonal and stays 0; components of
  // free vertices without a Dirichlet neighbour are made definite by a tiny diagonal shift.
  for (int i = 0; i < nu; ++i)
    a.emplace_back(i, i, diag[static_cast<size_t>(i)] > 0 ? diag[static_cast<size_t>(i)] * (1 + 1e-12) + 1e-14 : 1.0);
  Eigen::SparseMatrix<double> m(nu, nu);
  m.setFromTriplets(a.begin(), a.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  solver.compute(m);
  if (solver.info() != Eigen::Success) return fields;  // free vertices stay 0
  const Eigen::MatrixXd x = solver.solve(rhs);
  if (solver.info() != Eigen::Success) return fields;
  for (size_t v = 0; v < nv; ++v)
    if (unknown[v] >= 0)
      for (size_t f = 0; f < ones.size(); ++f) {
        const double h = x(unknown[v], static_cast<Eigen::Index>(f));
        fields[f][v] = std::isfinite(h) ? h : 0.0;  // not clamped: tests check the maximum principle
      }
  return fields;
}

double harmonicResidual(const Model& model, const std::vector<uint32_t>& triangles,
                        const std::vector<uint32_t>& vertices, const std::vector<double>& h,
                        const std::vector<uint32_t>& dirichlet) {
  const size_t nv = vertices.size();
  std::vector<uint8_t> fixed(nv, 0);
  for (uint32_t v : dirichlet)
    if (uint32_t l = localIndex(vertices, v); l != kNone) fixed[l] = 1;
  std::vector<double> lap(nv, 0.0), diag(nv, 0.0);
  for (const auto& w : cotWeights(model, triangles, vertices)) {
    const auto u = static_cast<size_t>(w.row()), v = static_cast<size_t>(w.col());
    lap[u] += w.value() * (h[u] - h[v]);
    lap[v] += w.value() * (h[v] - h[u]);
    diag[u] += w.value();
    diag[v] += w.value();
  }
  double worst = 0, scale = 0;
  for (size_t v = 0; v < nv; ++v) {
    scale = std::max(scale, diag[v]);
    if (!fixed[v]) worst = std::max(worst, std::abs(lap[v]));
  }
  return scale > 0 ? worst / scale : 0.0;
}

}  // namespace bwthumb::engine::exo
