// --uv-transfer: the LOD takes the original's UVs, so that it can reuse the original's textures.
// Each LOD corner takes the UV of the original triangle just inside it; where that UV jumps
// away from the one the centroid's original triangle gives (an original seam runs through the
// LOD triangle), the centroid's triangle, extrapolated, gives all of them: an LOD triangle never
// spans two sides of a seam.
#include "meshlod/bake_files.h"

#include "wedges.h"

#include "meshlod/closest_point.h"

#include <tbb/parallel_for.h>

#include <array>
#include <cmath>

namespace meshlod {

namespace {

// The UV of original triangle `o`'s affine map at `point` projected onto its plane
// (extrapolated when the point lies outside the triangle).
Vec2f uv_on_plane(const Mesh& original, uint32_t o, const Vec3f& point) {
  const Triangle& w = original.triangles[o];
  const Vec3f a = original.positions[original.wedge_position[w[0]]];
  Eigen::Matrix<float, 3, 2> edges;
  edges << original.positions[original.wedge_position[w[1]]] - a, original.positions[original.wedge_position[w[2]]] - a;
  const Vec2f b = edges.colPivHouseholderQr().solve(point - a);
  const Vec2f uv = original.uvs[0][w[0]] + b.x() * (original.uvs[0][w[1]] - original.uvs[0][w[0]]) +
                   b.y() * (original.uvs[0][w[2]] - original.uvs[0][w[0]]);
  return uv.allFinite() ? uv : original.uvs[0][w[0]];
}

double triangle_uv_area(const Mesh& m, size_t t) {
  const Vec2f a = m.uvs[0][m.triangles[t][1]] - m.uvs[0][m.triangles[t][0]];
  const Vec2f b = m.uvs[0][m.triangles[t][2]] - m.uvs[0][m.triangles[t][0]];
  return 0.5 * std::fabs(double(a.x()) * b.y() - double(a.y()) * b.x());
}

}  // namespace

double transfer_uvs(const Mesh& original, Mesh& lod) {
  if (!original.has_uvs(0)) throw InputError("", "the original has no texture coordinates to transfer");
  const SurfaceQuery query(original);
  // A corner's own UV is trusted unless it lies farther from the centroid-based one than the
  // whole triangle is wide in UV: only a seam makes such a jump.
  const size_t triangle_count = lod.triangles.size();
  std::vector<Vec2f> corner_uv(3 * triangle_count);
  std::vector<uint32_t> centre_of(triangle_count);
  tbb::parallel_for(size_t(0), triangle_count, [&](size_t t) {
    const Vec3f centroid = (lod.corner_position(t, 0) + lod.corner_position(t, 1) + lod.corner_position(t, 2)) / 3.0f;
    const uint32_t centre_triangle = centre_of[t] = query.closest_point(centroid).triangle;
    const Vec2f centre_uv = uv_on_plane(original, centre_triangle, centroid);
    std::array<Vec2f, 3> from_centre, own;
    float width = 0;
    for (int k = 0; k < 3; ++k) {
      const Vec3f& corner = lod.corner_position(t, k);
      from_centre[k] = uv_on_plane(original, centre_triangle, corner);
      width = std::max(width, (from_centre[k] - centre_uv).norm());
      own[k] = uv_on_plane(original, query.closest_point(corner + 0.05f * (centroid - corner)).triangle, corner);
    }
    bool jumps = false;
    for (int k = 0; k < 3; ++k) jumps |= (own[k] - from_centre[k]).norm() > width;
    for (int k = 0; k < 3; ++k) corner_uv[3 * t + k] = jumps ? from_centre[k] : own[k];
  });
  // One UV per wedge; wedges whose corners disagree (an original seam runs through) are split.
  lod.tangents.clear();
  lod.uvs[0] =
      detail::split_wedges_by(lod, corner_uv, [](const Vec2f& a, const Vec2f& b) { return (a - b).norm() < 1e-5f; });
  lod.materials = original.materials;
  lod.triangle_material.clear();

  // Distortion: each LOD triangle's UV area per surface area against that of the original
  // triangle under its centroid (what the texture was painted for), area-weighted mean |log|.
  double weighted = 0, total_area = 0;
  for (size_t t = 0; t < triangle_count; ++t) {
    const double area = 0.5 * triangle_area_vector(lod, t).norm(), uv = triangle_uv_area(lod, t);
    const uint32_t o = centre_of[t];
    const double original_ratio = triangle_uv_area(original, o) / (0.5 * triangle_area_vector(original, o).norm());
    if (!(area > 0 && uv > 0 && original_ratio > 0)) continue;
    weighted += area * std::fabs(std::log(uv / area / original_ratio));
    total_area += area;
  }
  return total_area > 0 ? weighted / total_area : 0.0;
}

}  // namespace meshlod
