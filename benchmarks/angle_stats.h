// What the appearance benchmarks (bench_bake, bench_textures) share: angles between shading
// normals, their mean and 95th percentile over a render, and attribute interpolation at a
// ray hit.
#pragma once

#include "meshlod/closest_point.h"
#include "meshlod/mesh.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace meshlod::bench {

struct AngleStats {
  double mean = 0, p95 = 0;
  size_t pixels = 0;
};

inline AngleStats summarize(std::vector<float> angles) {
  AngleStats s;
  s.pixels = angles.size();
  if (angles.empty()) return s;
  double sum = 0;
  for (float a : angles) sum += a;
  s.mean = sum / angles.size();
  const size_t k = std::min(angles.size() - 1, static_cast<size_t>(0.95 * angles.size()));
  std::nth_element(angles.begin(), angles.begin() + k, angles.end());
  s.p95 = angles[k];
  return s;
}

inline float angle_degrees(const Vec3f& a, const Vec3f& b) {
  return static_cast<float>(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0f, 1.0f)) * 180.0 / M_PI);
}

// A per-wedge attribute at a surface point (barycentric over its triangle's wedges).
template <typename Vector>
Vector interpolate(const Mesh& mesh, const std::vector<Vector>& values, const SurfacePoint& s) {
  const Triangle& t = mesh.triangles[s.triangle];
  const float u = s.barycentric.x(), v = s.barycentric.y();
  return (1 - u - v) * values[t[0]] + u * values[t[1]] + v * values[t[2]];
}

}  // namespace meshlod::bench
