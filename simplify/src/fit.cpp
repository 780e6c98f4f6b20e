// Fitting an LOD's vertices to the original surface, after Hoppe et al. ("Mesh optimization",
// SIGGRAPH 1993), whose E_dist is the sum of squared distances from points of the original to
// the mesh: with the correspondences held fixed it is a linear least-squares problem in the
// vertex positions. Here it runs both ways, as the symmetric Hausdorff distance is measured:
//   original -> LOD: every original vertex, weighted by its share of the area, wants the
//                    closest point of the LOD (triangle t, barycentric b) to lie on it;
//   LOD -> original: every LOD vertex, edge midpoint and triangle centroid, weighted by area,
//                    wants to lie on its closest point of the original.
// A sample counts only where the two surfaces face the same way there, so that the near side
// of a thin plate never pulls on the far one. Samples far off count more (weight 1 + 0.1 d^2 /
// rms^2: a step towards the largest distance, which the Hausdorff maximum measures, at a
// small cost in RMS). A small term keeps each vertex near where it was, so that the system
// stays well posed where few samples land; the equations are solved (conjugate gradients, to
// 1e-9) and the correspondences found again for the next round. A step that would turn
// a face more than 90 degrees from its normal after the collapses (fold it over) is undone at
// its corners; the triangles themselves are never changed.
#include "meshlod/simplify.h"

#include "meshlod/closest_point.h"
#include "meshlod/memory.h"
#include "surface_runs.h"

#include <tbb/parallel_for.h>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/Sparse>

#include <algorithm>
#include <cmath>

namespace meshlod {

namespace {

using Vec3d = Eigen::Vector3d;
using PackedNormal = std::array<int8_t, 3>;  // as SurfaceFitter keeps them

Vec3f face_normal(const Vec3f& a, const Vec3f& b, const Vec3f& c) {
  return (b - a).cross(c - a);
}

// Each position's area-weighted normal, as a direction in steps of 1/127 (3 bytes: only the
// side a normal faces is asked of it), and a third of its faces' areas.
void position_normals_and_areas(const Mesh& mesh, std::vector<PackedNormal>& packed, std::vector<float>& areas) {
  std::vector<Vec3f> normals(mesh.positions.size(), Vec3f::Zero());
  areas.assign(mesh.positions.size(), 0.0f);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Triangle p = mesh.position_triangle(t);
    const Vec3f n = face_normal(mesh.positions[p[0]], mesh.positions[p[1]], mesh.positions[p[2]]);
    for (uint32_t q : p) {
      normals[q] += n;
      areas[q] += n.norm() / 6;
    }
  }
  packed.resize(normals.size());
  for (size_t q = 0; q < normals.size(); ++q) {
    const float length = normals[q].norm();
    for (int k = 0; k < 3; ++k)
      packed[q][k] = length > 0 && std::isfinite(length) ? int8_t(std::lround(127 * normals[q][k] / length)) : 0;
  }
}

Vec3f unpack(const PackedNormal& n) {
  return {float(n[0]), float(n[1]), float(n[2])};
}

// Conjugate gradients stop at this residual relative to the first (see fit()).
constexpr double kSolveTolerance = 1e-9;

// One least-squares equation: sum_k weights[k] x[corners[k]] = target, counted `weight` times.
struct Equation {
  Triangle corners{0, 0, 0};
  Vec3f weights{0, 0, 0};
  Vec3d target{0, 0, 0};
  double weight = 0;
};

// A point of the LOD that pulls it onto the original: a vertex, an edge midpoint or a
// centroid, with its share of the area (the vertices and midpoints of each face a tenth of it
// each, the centroid four tenths). The corners say which: {v, v, v}, {a, b, b} or a face's
// three (20 bytes, where weights of their own took 32; a face with a repeated corner has no
// area, so no weight).
struct LodSample {
  Triangle corners;
  float area_share;  // of the faces it belongs to, summed
  uint32_t face;     // one face it lies on: its normal decides which way the LOD faces there

  Vec3f weights() const {
    if (corners[0] == corners[1]) return {1, 0, 0};
    if (corners[1] == corners[2]) return {0.5f, 0.5f, 0};
    return Vec3f(1, 1, 1) / 3;
  }
};

// The LOD's samples, and the pattern of the normal equations: a vertex couples with itself
// and its edge neighbours (compressed rows, each row's columns sorted, the diagonal included).
struct LodLayout {
  std::vector<LodSample> samples;
  std::vector<int> row_start, columns;
  std::vector<char> on_border;          // per position: on an edge with one face
  std::vector<uint32_t> vertex_sample;  // per position: its sample, UINT32_MAX for none (no face)
};

LodLayout lod_layout(const Mesh& lod) {
  LodLayout layout;
  std::vector<LodSample>& samples = layout.samples;
  std::vector<std::pair<std::pair<uint32_t, uint32_t>, uint32_t>> edges;  // (ends, face)
  std::vector<float> vertex_area(lod.positions.size(), 0.0f);
  std::vector<uint32_t> vertex_face(lod.positions.size(), UINT32_MAX);
  std::vector<float> face_area(lod.triangles.size());
  edges.reserve(3 * lod.triangles.size());
  for (uint32_t t = 0; t < lod.triangles.size(); ++t) {
    const Triangle p = lod.position_triangle(t);
    face_area[t] = 0.5f * face_normal(lod.positions[p[0]], lod.positions[p[1]], lod.positions[p[2]]).norm();
    for (int k = 0; k < 3; ++k) {
      vertex_area[p[k]] += 0.1f * face_area[t];
      vertex_face[p[k]] = std::min(vertex_face[p[k]], t);
      edges.push_back({std::minmax(p[k], p[(k + 1) % 3]), t});
    }
  }
  std::sort(edges.begin(), edges.end());
  size_t unique_edges = 0;
  for (size_t i = 0; i < edges.size(); ++i) unique_edges += i == 0 || edges[i].first != edges[i - 1].first;
  // The samples are the fit's largest LOD-sized array: room for exactly them.
  samples.reserve(lod.triangles.size() + lod.positions.size() + unique_edges);
  for (uint32_t t = 0; t < lod.triangles.size(); ++t)
    samples.push_back({lod.position_triangle(t), 0.4f * face_area[t], t});
  layout.vertex_sample.assign(lod.positions.size(), UINT32_MAX);
  for (uint32_t v = 0; v < lod.positions.size(); ++v) {
    if (vertex_face[v] == UINT32_MAX) continue;
    layout.vertex_sample[v] = uint32_t(samples.size());
    samples.push_back({{v, v, v}, vertex_area[v], vertex_face[v]});
  }
  layout.on_border.assign(lod.positions.size(), 0);
  std::vector<std::pair<uint32_t, uint32_t>> couplings;  // both directions, and the diagonal
  couplings.reserve(lod.positions.size() + 2 * unique_edges);
  for (uint32_t v = 0; v < lod.positions.size(); ++v) couplings.push_back({v, v});
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    float area = 0;
    for (; j < edges.size() && edges[j].first == edges[i].first; ++j) {
      const Triangle p = lod.position_triangle(edges[j].second);
      area += 0.05f * face_normal(lod.positions[p[0]], lod.positions[p[1]], lod.positions[p[2]]).norm();
    }
    const auto [a, b] = edges[i].first;
    if (j - i == 1) layout.on_border[a] = layout.on_border[b] = 1;
    samples.push_back({{a, b, b}, area, edges[i].second});
    couplings.push_back({a, b});
    couplings.push_back({b, a});
    i = j;
  }
  std::sort(couplings.begin(), couplings.end());
  // A face with a repeated position would couple a vertex with itself twice.
  couplings.erase(std::unique(couplings.begin(), couplings.end()), couplings.end());
  layout.row_start.assign(lod.positions.size() + 1, 0);
  layout.columns.reserve(couplings.size());
  for (const auto& [row, column] : couplings) {
    ++layout.row_start[row + 1];
    layout.columns.push_back(int(column));
  }
  for (size_t r = 0; r < lod.positions.size(); ++r) layout.row_start[r + 1] += layout.row_start[r];
  return layout;
}

}  // namespace

SurfaceFitter::SurfaceFitter(const Mesh& original)
    : original_(original), runs_(std::make_unique<const SurfaceRuns>(original)) {
  position_normals_and_areas(original, normals_, areas_);
}

SurfaceFitter::~SurfaceFitter() = default;

void SurfaceFitter::fit(Mesh& lod, bool lock_border, int iterations) const {
  if (iterations <= 0 || lod.triangles.empty()) return;
  const size_t n = lod.positions.size();
  const LodLayout layout = lod_layout(lod);
  std::vector<char> movable(n, 1);
  if (lock_border)
    for (size_t p = 0; p < n; ++p) movable[p] = !layout.on_border[p];
  const std::vector<LodSample>& samples = layout.samples;
  std::vector<Vec3f> collapse_normals(lod.triangles.size());  // as the collapses left them
  for (size_t t = 0; t < lod.triangles.size(); ++t) {
    const Triangle c = lod.position_triangle(t);
    collapse_normals[t] = face_normal(lod.positions[c[0]], lod.positions[c[1]], lod.positions[c[2]]);
  }
  const Mesh& original = original_;
  std::vector<Correspondence> from_original(original.positions.size()), from_lod(samples.size());
  // No closest point is farther than last round's distance plus the largest step since: a
  // search radius that lets Embree cull most of the tree.
  float largest_step = std::numeric_limits<float>::infinity();
  auto radius = [&](const Correspondence& last) { return last.distance + largest_step + 1e-6f * last.distance; };
  auto find = [&](const SurfaceQuery& query, const Vec3f& point, Correspondence& c) {
    const float r = radius(c);
    const SurfacePoint s = query.closest_point_from_bound(point, r);
    c = {s.triangle, s.distance};
  };
  auto sample_point = [&](const LodSample& sample) {
    const Vec3f w = sample.weights();
    return Vec3f(w[0] * lod.positions[sample.corners[0]] + w[1] * lod.positions[sample.corners[1]] +
                 w[2] * lod.positions[sample.corners[2]]);
  };
  auto lod_normal = [&](uint32_t t) {
    const Triangle c = lod.position_triangle(t);
    return face_normal(lod.positions[c[0]], lod.positions[c[1]], lod.positions[c[2]]);
  };
  // A correspondence counts (with the sample's area as its weight) only where the two surfaces
  // face the same way there; its equation is then found again from the triangle.
  auto original_weight = [&](uint32_t p) {
    const Correspondence& c = from_original[p];
    return c.triangle != UINT32_MAX && lod_normal(c.triangle).dot(unpack(normals_[p])) > 0 ? areas_[p] : 0.0f;
  };
  auto lod_weight = [&](size_t i) {
    const Correspondence& c = from_lod[i];
    if (c.triangle == UINT32_MAX) return 0.0f;
    const Triangle o = original.position_triangle(c.triangle);
    const Vec3f facing = face_normal(original.positions[o[0]], original.positions[o[1]], original.positions[o[2]]);
    return facing.dot(lod_normal(samples[i].face)) > 0 ? samples[i].area_share : 0.0f;
  };
  auto original_equation = [&](uint32_t p, float weight) {
    const Triangle corners = lod.position_triangle(from_original[p].triangle);
    const Vec3d q = original.positions[p].cast<double>();
    const Eigen::Vector2d bc =
        closest_on_triangle(q, lod.positions[corners[0]].cast<double>(), lod.positions[corners[1]].cast<double>(),
                            lod.positions[corners[2]].cast<double>());
    return Equation{corners, Vec3f(float(1 - bc[0] - bc[1]), float(bc[0]), float(bc[1])), q, weight};
  };
  auto lod_equation = [&](size_t i, float weight) {
    const Triangle o = original.position_triangle(from_lod[i].triangle);
    const Vec3d a = original.positions[o[0]].cast<double>(), b = original.positions[o[1]].cast<double>(),
                c = original.positions[o[2]].cast<double>();
    const Eigen::Vector2d bc = closest_on_triangle(sample_point(samples[i]).cast<double>(), a, b, c);
    return Equation{samples[i].corners, samples[i].weights(), a + bc[0] * (b - a) + bc[1] * (c - a), weight};
  };
  for (int iteration = 0; iteration < iterations; ++iteration) {
    // Each round frees its arrays and tree, and Embree its build's references: glibc keeps
    // such memory resident in its heap, where later arrays do not always fit (the bunny's fit
    // at 10% peaked at 160-197 B per input vertex from call to call without this).
    return_free_memory();
    {
      const SurfaceQuery lod_query(lod, SurfaceQuery::Layout::compact);
      return_free_memory();
      tbb::parallel_for(size_t(0), original.positions.size(), [&](size_t p) {
        if (areas_[p] > 0) find(lod_query, original.positions[p], from_original[p]);
      });
    }
    return_free_memory();  // the result's tree, before the equations' arrays
    {
      // Within the radius, or if nothing is found there, anywhere (as find does). The
      // original vertex closest to a LOD face lies on the original, so no closest point of a
      // sample on that face is farther than it: a bound for the first round's searches, and
      // for any sample near a vertex that took a long step.
      std::vector<uint32_t> nearest_vertex(lod.triangles.size(), UINT32_MAX);
      for (uint32_t p = 0; p < from_original.size(); ++p) {
        const Correspondence& c = from_original[p];
        if (c.triangle == UINT32_MAX) continue;
        uint32_t& nearest = nearest_vertex[c.triangle];
        if (nearest == UINT32_MAX || c.distance < from_original[nearest].distance) nearest = p;
      }
      const auto point_of = [&](size_t i) { return sample_point(samples[i]); };
      std::vector<float> limits(samples.size());
      tbb::parallel_for(size_t(0), samples.size(), [&](size_t i) {
        if (!(samples[i].area_share > 0)) {
          limits[i] = -1;
          return;
        }
        limits[i] = radius(from_lod[i]);
        if (const uint32_t q = nearest_vertex[samples[i].face]; q != UINT32_MAX) {
          const double to_vertex = (point_of(i).cast<double>() - original.positions[q].cast<double>()).norm();
          limits[i] = std::min(limits[i], std::nextafter(float(to_vertex * (1 + 1e-6)), INFINITY));
        }
      });
      runs_->closest(point_of, limits, from_lod);
      bool again = false;
      for (size_t i = 0; i < samples.size(); ++i) {
        const bool missed = limits[i] >= 0 && std::isfinite(limits[i]) && from_lod[i].triangle == UINT32_MAX;
        limits[i] = missed ? INFINITY : -1.0f;
        again |= missed;
      }
      if (again) runs_->closest(point_of, limits, from_lod);
    }

    // Normal equations, assembled in a fixed order: the same result for any thread count.
    double weight_sum = 0, squared_sum = 0;
    float apart = 0;  // the largest distance found either way
    for (const std::vector<Correspondence>* list : {&from_original, &from_lod})
      for (const Correspondence& c : *list)
        if (std::isfinite(c.distance)) apart = std::max(apart, c.distance);
    for (uint32_t p = 0; p < from_original.size(); ++p) {
      const double weight = original_weight(p), distance = from_original[p].distance;
      weight_sum += weight, squared_sum += weight > 0 ? weight * distance * distance : 0.0;
    }
    for (size_t i = 0; i < from_lod.size(); ++i) {
      const double weight = lod_weight(i), distance = from_lod[i].distance;
      weight_sum += weight, squared_sum += weight > 0 ? weight * distance * distance : 0.0;
    }
    const double rms2 = weight_sum > 0 ? squared_sum / weight_sum : 0;
    // Straight into the compressed rows: a triangle's corners are edge neighbours.
    std::vector<double> values(layout.columns.size(), 0.0);
    auto add = [&](uint32_t row, uint32_t column, double value) {
      const auto first = layout.columns.begin() + layout.row_start[row];
      const auto last = layout.columns.begin() + layout.row_start[row + 1];
      values[std::lower_bound(first, last, int(column)) - layout.columns.begin()] += value;
    };
    Eigen::MatrixX3d rhs = Eigen::MatrixX3d::Zero(n, 3);
    std::vector<double> row_weight(n, 0.0);
    auto assemble = [&](const Equation& e, float distance) {
      const double weight = e.weight * (rms2 > 0 ? 1 + 0.1 * distance * distance / rms2 : 1.0);
      for (int i = 0; i < 3; ++i) {
        const uint32_t r = e.corners[i];
        if (!movable[r] || e.weights[i] == 0) continue;
        const double wi = weight * e.weights[i];
        Vec3d target = e.target;
        for (int j = 0; j < 3; ++j) {
          if (e.weights[j] == 0) continue;
          const uint32_t c = e.corners[j];
          // A fixed corner's share moves to the right-hand side: the system stays symmetric.
          if (movable[c])
            add(r, c, wi * e.weights[j]);
          else
            target -= double(e.weights[j]) * lod.positions[c].cast<double>();
        }
        rhs.row(r) += wi * target.transpose();
        row_weight[r] += wi;
      }
    };
    for (uint32_t p = 0; p < from_original.size(); ++p)
      if (const float weight = original_weight(p); weight > 0)
        assemble(original_equation(p, weight), from_original[p].distance);
    for (size_t i = 0; i < from_lod.size(); ++i)
      if (const float weight = lod_weight(i); weight > 0) assemble(lod_equation(i, weight), from_lod[i].distance);
    // Stay near the current position with a hundredth of the vertex's own weight; 1 for a
    // vertex that may not move or that no sample reached.
    for (uint32_t p = 0; p < n; ++p) {
      const double keep = movable[p] && row_weight[p] > 0 ? 0.01 * row_weight[p] : 1.0;
      add(p, p, keep);
      rhs.row(p) += keep * lod.positions[p].cast<double>().transpose();
    }
    // Symmetric, so its compressed rows are also its compressed columns. Conjugate gradients,
    // a coordinate at a time, for the step from the current positions: the residual they stop
    // at is then relative to what the round moves, in any units (for the positions it would be
    // relative to their size, and a fixed vertex's row of weight 1 would dwarf the others,
    // weighted by area). The system is a mass matrix (each sample spreads over its corners)
    // plus the keep term, well conditioned, and the iteration needs no memory beyond a few
    // vectors, where a Cholesky factor of a 44k-vertex LOD took about 120 B per input vertex of
    // the dragon at 10%. A solve stopped by the iteration limit still gives a better step than
    // none, and is taken.
    const int size = static_cast<int>(n), nonzeros = static_cast<int>(values.size());
    const Eigen::Map<const Eigen::SparseMatrix<double>> system(size, size, nonzeros, layout.row_start.data(),
                                                               layout.columns.data(), values.data());
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> solver;
    solver.setTolerance(kSolveTolerance);
    solver.compute(system);
    std::vector<Vec3f> next(lod.positions);
    Eigen::VectorXd current(n);
    for (int k = 0; k < 3; ++k) {
      for (uint32_t p = 0; p < n; ++p) current[p] = lod.positions[p][k];
      const Eigen::VectorXd residual = rhs.col(k) - system * current;
      const Eigen::VectorXd step = solver.solveWithGuess(residual, Eigen::VectorXd::Zero(n));
      if (!step.allFinite()) return;
      for (uint32_t p = 0; p < n; ++p)
        if (movable[p]) next[p][k] = float(current[p] + step[p]);
    }
    // Undo the step of any vertex it would take farther from the original than the two
    // surfaces are apart (the farthest correspondence either way this round, which includes
    // every vertex with area): a few vertices with poor correspondences (ties at the
    // original's edges choose which faces pull them) can leap off the surface, and the
    // Hausdorff maximum with them (a subdivided dragon at 1%: 0.40% of the diagonal after the
    // fit, 0.34% before it). The distance is taken to the triangle the vertex was closest to
    // before the step, which is never nearer than the original: a step that leaves it farther
    // than that is undone without a search of the original (and one that no sample saw).
    const float farthest = apart;
    tbb::parallel_for(size_t(0), n, [&](size_t p) {
      if (next[p] == lod.positions[p]) return;
      const uint32_t triangle =
          layout.vertex_sample[p] == UINT32_MAX ? UINT32_MAX : from_lod[layout.vertex_sample[p]].triangle;
      if (triangle != UINT32_MAX) {
        const Triangle o = original.position_triangle(triangle);
        const Vec3d q = next[p].cast<double>(), a = original.positions[o[0]].cast<double>(),
                    b = original.positions[o[1]].cast<double>(), c = original.positions[o[2]].cast<double>();
        const Eigen::Vector2d bc = closest_on_triangle(q, a, b, c);
        if ((a + bc[0] * (b - a) + bc[1] * (c - a) - q).norm() <= farthest) return;
      }
      next[p] = lod.positions[p];
    });
    // Undo the step at the corners of any face it would turn more than 90 degrees from where
    // the collapses left it, until none does (the last round's positions all pass). A tighter
    // limit holds back the steps that matter most: at 60 degrees a claw of the dragon at 1%
    // stayed 1.38% of the diagonal off the scan, 0.36% with this one.
    constexpr float cos_limit = 0.0f;
    std::vector<char> undone(n, 0);  // each vertex at most once: the loop ends
    for (bool changed = true; changed;) {
      changed = false;
      for (size_t t = 0; t < lod.triangles.size(); ++t) {
        const Triangle c = lod.position_triangle(t);
        const Vec3f& before = collapse_normals[t];
        const Vec3f after = face_normal(next[c[0]], next[c[1]], next[c[2]]);
        if (after.norm() > 0 && after.dot(before) >= cos_limit * after.norm() * before.norm()) continue;
        for (uint32_t q : c)
          if (!undone[q]) undone[q] = 1, next[q] = lod.positions[q], changed = true;
      }
    }
    largest_step = 0;
    for (uint32_t p = 0; p < n; ++p) {
      largest_step = std::max(largest_step, (next[p] - lod.positions[p]).norm());
    }
    lod.positions = std::move(next);
    if (largest_step == 0) break;  // nothing moved: the next round would find the same
  }
}

}  // namespace meshlod
