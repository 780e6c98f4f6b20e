// Per-triangle texture atlas (Cignoni, Montani, Rocchini, Scopigno 1998, section 4): triangles
// are paired into square cells of a regular grid; each takes one right isosceles half of its
// cell. The gaps are sized for the baker's reach (texel centres within sqrt(2) texels of a
// triangle are baked for it, so bilinear lookups anywhere inside stay within its own texels):
//
//   +-------------+   b = 1 texel to the cell edge (2 between cells),
//   | A A A A   . |   d = 2 texels cut off each hypotenuse (2 sqrt(2) between A and B).
//   | A A A   . B |
//   | A A   . B B |
//   | A   . B B B |
//   |   . B B B B |
//   +-------------+
#include "meshlod/transfer.h"

#include <fmt/format.h>

#include <cmath>

namespace meshlod {

namespace {

constexpr float cell_border = 1.0f;
constexpr float diagonal_cut = 2.0f;
constexpr int min_cell_texels = 5;  // legs of at least one texel

// The corner of triangle t with the largest angle, which goes to the right angle of the cell.
int widest_corner(const Mesh& mesh, size_t t) {
  int widest = 0;
  float smallest_cos = 2;
  for (int k = 0; k < 3; ++k) {
    const Vec3f& p = mesh.corner_position(t, k);
    const Vec3f a = (mesh.corner_position(t, (k + 1) % 3) - p).normalized();
    const Vec3f b = (mesh.corner_position(t, (k + 2) % 3) - p).normalized();
    const float c = a.allFinite() && b.allFinite() ? a.dot(b) : 1.0f;
    if (c < smallest_cos) {
      smallest_cos = c;
      widest = k;
    }
  }
  return widest;
}

}  // namespace

void pack_triangles(Mesh& mesh, int size) {
  const size_t triangle_count = mesh.triangles.size();
  const size_t cells = (triangle_count + 1) / 2;
  const size_t per_row = static_cast<size_t>(std::ceil(std::sqrt(static_cast<double>(cells))));
  const int cell = static_cast<int>(size / static_cast<int>(per_row));
  if (cell < min_cell_texels)
    throw UsageError(
        "", fmt::format("a {}x{} texture is too small for {} triangles in per-triangle cells (needs {}x{})", size, size,
                        triangle_count, per_row * min_cell_texels, per_row * min_cell_texels));

  // Cell-local texel coordinates of the two halves; the right angle is corner 0 of each.
  const float lo = cell_border, hi = cell - cell_border;
  const std::array<Vec2f, 3> upper_left = {Vec2f(lo, lo), Vec2f(hi - diagonal_cut, lo), Vec2f(lo, hi - diagonal_cut)};
  const std::array<Vec2f, 3> lower_right = {Vec2f(hi, hi), Vec2f(lo + diagonal_cut, hi), Vec2f(hi, lo + diagonal_cut)};

  std::vector<int> first_corner(triangle_count);
  for (size_t t = 0; t < triangle_count; ++t) first_corner[t] = widest_corner(mesh, t);

  Mesh packed;
  packed.positions = std::move(mesh.positions);
  packed.materials = std::move(mesh.materials);
  packed.triangle_material = std::move(mesh.triangle_material);
  packed.triangles.resize(triangle_count);
  const size_t wedges = 3 * triangle_count;
  packed.wedge_position.resize(wedges);
  if (mesh.has_normals()) packed.normals.resize(wedges);
  if (mesh.has_colors()) packed.colors.resize(wedges);
  if (mesh.has_uvs(1)) packed.uvs[1].resize(wedges);
  packed.uvs[0].resize(wedges);
  for (size_t t = 0; t < triangle_count; ++t) {
    const size_t c = t / 2;
    const Vec2f origin(static_cast<float>((c % per_row) * cell), static_cast<float>((c / per_row) * cell));
    const auto& layout = t % 2 == 0 ? upper_left : lower_right;
    for (int k = 0; k < 3; ++k) {
      const int source_corner = (first_corner[t] + k) % 3;  // a rotation: the UV winding stays the mesh's
      const uint32_t source = mesh.triangles[t][source_corner];
      const uint32_t target = static_cast<uint32_t>(3 * t + source_corner);
      packed.triangles[t][source_corner] = target;
      packed.wedge_position[target] = mesh.wedge_position[source];
      if (mesh.has_normals()) packed.normals[target] = mesh.normals[source];
      if (mesh.has_colors()) packed.colors[target] = mesh.colors[source];
      if (mesh.has_uvs(1)) packed.uvs[1][target] = mesh.uvs[1][source];
      packed.uvs[0][target] = (origin + layout[k]) / static_cast<float>(size);
    }
  }
  mesh = std::move(packed);
}

}  // namespace meshlod
