#include "meshlod/error_map.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace meshlod {

namespace {

// Grid segments per edge for one triangle: its longest edge over the wanted point spacing.
int subdivisions(const Mesh& mesh, size_t t, double spacing, int max_subdivisions) {
  const Vec3f& a = mesh.corner_position(t, 0);
  const Vec3f& b = mesh.corner_position(t, 1);
  const Vec3f& c = mesh.corner_position(t, 2);
  const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
  if (!(spacing > 0) || !std::isfinite(longest)) return 1;
  return std::clamp(static_cast<int>(std::ceil(longest / spacing)), 1, max_subdivisions);
}

size_t grid_points(int n) {
  return size_t(n + 1) * size_t(n + 2) / 2;
}

// Index of grid point (i, j), i + j <= n, in a triangle's row-major block: row i holds n - i + 1
// points.
uint32_t grid_index(int n, int i, int j) {
  return static_cast<uint32_t>(i * (n + 1) - i * (i - 1) / 2 + j);
}

// The point spacing that makes the grids hold about `target` points in all: the count falls as
// the spacing grows, so a bisection over the spacing (in log scale) finds it.
double spacing_for(const Mesh& mesh, size_t target, int max_subdivisions) {
  auto count = [&](double spacing) {
    size_t points = 0;
    for (size_t t = 0; t < mesh.triangles.size(); ++t)
      points += grid_points(subdivisions(mesh, t, spacing, max_subdivisions));
    return points;
  };
  const BoundingBox box = bounding_box(mesh);
  double fine = 1e-7 * box.diagonal(), coarse = box.diagonal();
  if (count(coarse) >= target) return coarse;  // the vertices alone are enough
  for (int i = 0; i < 40; ++i) {
    const double middle = std::sqrt(fine * coarse);
    (count(middle) > target ? fine : coarse) = middle;
  }
  return coarse;
}

}  // namespace

ResampledSurface resample_surface(const Mesh& mesh, const ResampleOptions& options) {
  const double spacing = spacing_for(mesh, options.target_points, options.max_subdivisions);
  std::vector<int> n(mesh.triangles.size());
  std::vector<size_t> first_point(mesh.triangles.size() + 1, 0), first_triangle(mesh.triangles.size() + 1, 0);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    n[t] = subdivisions(mesh, t, spacing, options.max_subdivisions);
    first_point[t + 1] = first_point[t] + grid_points(n[t]);
    first_triangle[t + 1] = first_triangle[t] + size_t(n[t]) * size_t(n[t]);
  }

  ResampledSurface out;
  out.points.resize(first_point.back());
  out.source_triangle.resize(first_point.back());
  out.triangles.resize(first_triangle.back());
  tbb::parallel_for(size_t(0), mesh.triangles.size(), [&](size_t t) {
    using Vec3d = Eigen::Vector3d;
    const Vec3d a = mesh.corner_position(t, 0).cast<double>(), b = mesh.corner_position(t, 1).cast<double>(),
                c = mesh.corner_position(t, 2).cast<double>();
    const int m = n[t];
    const uint32_t base = static_cast<uint32_t>(first_point[t]);
    for (int i = 0; i <= m; ++i)
      for (int j = 0; i + j <= m; ++j) {
        const double u = double(j) / m, v = double(i) / m;
        out.points[base + grid_index(m, i, j)] = (a + u * (b - a) + v * (c - a)).cast<float>();
        out.source_triangle[base + grid_index(m, i, j)] = static_cast<uint32_t>(t);
      }
    // Each grid cell gives an upright sub-triangle and, away from the diagonal, an inverted one;
    // both keep the input triangle's orientation.
    size_t k = first_triangle[t];
    for (int i = 0; i < m; ++i)
      for (int j = 0; i + j < m; ++j) {
        const uint32_t p = base + grid_index(m, i, j), right = base + grid_index(m, i, j + 1),
                       up = base + grid_index(m, i + 1, j);
        out.triangles[k++] = {p, right, up};
        if (i + j + 1 < m) out.triangles[k++] = {right, base + grid_index(m, i + 1, j + 1), up};
      }
  });
  return out;
}

std::vector<float> distances_to(const std::vector<Vec3f>& points, const SurfaceQuery& surface) {
  std::vector<float> distance(points.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, points.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i < r.end(); ++i) distance[i] = surface.closest_point(points[i]).distance;
  });
  return distance;
}

float ErrorMap::max_distance() const {
  return distance.empty() ? 0.0f : distance[argmax()];
}

size_t ErrorMap::argmax() const {
  return static_cast<size_t>(std::max_element(distance.begin(), distance.end()) - distance.begin());
}

std::vector<size_t> distance_histogram(const std::vector<float>& distance, double range_max, int bins) {
  std::vector<size_t> counts(std::max(bins, 1), 0);
  for (float d : distance) {
    const double position = range_max > 0 ? d / range_max * counts.size() : 0.0;
    counts[std::min(static_cast<size_t>(std::max(position, 0.0)), counts.size() - 1)]++;
  }
  return counts;
}

}  // namespace meshlod
