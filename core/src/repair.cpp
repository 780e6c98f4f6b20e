#include "meshlod/repair.h"

#include "meshlod/memory.h"
#include "meshlod/topology.h"

#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Simple_cartesian.h>
#include <fmt/format.h>

#include <algorithm>
#include <numeric>
#include <unordered_map>

namespace meshlod {

namespace {

// Keeps the faces of `mesh` for which keep[f] is set, with their materials.
void keep_faces(Mesh& mesh, const LargeVector<char>& keep) {
  size_t kept = 0;
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    if (!keep[f]) continue;
    mesh.triangles[kept] = mesh.triangles[f];
    if (!mesh.triangle_material.empty()) mesh.triangle_material[kept] = mesh.triangle_material[f];
    ++kept;
  }
  mesh.triangles.resize(kept);
  if (!mesh.triangle_material.empty()) mesh.triangle_material.resize(kept);
}

// Drops faces that repeat a position, then faces whose positions an earlier face already uses.
void drop_degenerate_and_duplicates(Mesh& mesh, RepairReport& report) {
  LargeVector<char> keep(mesh.triangles.size(), 1);
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Triangle p = mesh.position_triangle(f);
    if (p[0] == p[1] || p[1] == p[2] || p[0] == p[2]) {
      keep[f] = 0;
      ++report.dropped_degenerate;
    }
  }
  if (report.dropped_degenerate > 0) keep_faces(mesh, keep);
  const std::vector<uint32_t> duplicates = find_duplicate_faces(mesh);
  if (duplicates.empty()) return;
  keep.assign(mesh.triangles.size(), 1);
  for (uint32_t f : duplicates) keep[f] = 0;
  report.dropped_duplicates = duplicates.size();
  keep_faces(mesh, keep);
}

// Room for `extra` more wedges with their attributes in one step: growing one at a time would
// double the arrays.
void reserve_wedges(Mesh& mesh, size_t extra) {
  const size_t wedges = mesh.wedge_position.size() + extra;
  mesh.wedge_position.reserve(wedges);
  if (mesh.has_normals()) mesh.normals.reserve(wedges);
  for (auto& uv : mesh.uvs)
    if (!uv.empty()) uv.reserve(wedges);
  if (mesh.has_colors()) mesh.colors.reserve(wedges);
  if (!mesh.tangents.empty()) mesh.tangents.reserve(wedges);
}

// Corners moving to new positions take their wedges along; a wedge left with corners at two
// positions gets a copy, attributes included, for each new one.
class WedgeMover {
 public:
  explicit WedgeMover(Mesh& mesh) : mesh_(mesh) {}
  uint32_t wedge_at(uint32_t wedge, uint32_t position) {
    if (mesh_.wedge_position[wedge] == position) return wedge;
    const uint64_t key = (uint64_t(wedge) << 32) | position;
    auto [it, inserted] = moved_.try_emplace(key, static_cast<uint32_t>(mesh_.wedge_position.size()));
    if (inserted) {
      mesh_.wedge_position.push_back(position);
      if (mesh_.has_normals()) mesh_.normals.push_back(mesh_.normals[wedge]);
      for (auto& uv : mesh_.uvs)
        if (!uv.empty()) uv.push_back(uv[wedge]);
      if (mesh_.has_colors()) mesh_.colors.push_back(mesh_.colors[wedge]);
      if (!mesh_.tangents.empty()) mesh_.tangents.push_back(mesh_.tangents[wedge]);
    }
    return it->second;
  }

 private:
  Mesh& mesh_;
  std::unordered_map<uint64_t, uint32_t> moved_;  // (wedge << 32 | new position) -> wedge
};

// Reverses faces and splits positions into their fans (split_into_fans) when that makes the
// surface an oriented manifold, as on scans that are one but at a few spots. On flat arrays
// it needs about a fifth of the memory CGAL's soup does. Returns false, the mesh untouched,
// otherwise.
bool split_fans(Mesh& mesh, RepairReport& report) {
  const std::optional<FanSplit> split = split_into_fans(mesh);
  if (!split) return false;
  const size_t original_positions = mesh.positions.size();
  // Room for the copies in one step: growing one at a time would double the arrays.
  size_t moved_corners = 0;
  for (size_t c = 0; c < split->corner_position.size(); ++c)
    moved_corners += split->corner_position[c] != mesh.wedge_position[mesh.triangles[c / 3][c % 3]];
  mesh.positions.reserve(split->positions);  // exactly: resize alone would double the capacity
  mesh.positions.resize(split->positions);
  reserve_wedges(mesh, moved_corners);
  WedgeMover mover(mesh);
  for (size_t c = 0; c < split->corner_position.size(); ++c) {
    uint32_t& wedge = mesh.triangles[c / 3][c % 3];
    const uint32_t position = split->corner_position[c];
    if (position >= original_positions) mesh.positions[position] = mesh.positions[mesh.wedge_position[wedge]];
    wedge = mover.wedge_at(wedge, position);
  }
  for (uint32_t f : split->flipped_faces) std::swap(mesh.triangles[f][1], mesh.triangles[f][2]);
  report.split_positions = split->positions - original_positions;
  report.flipped_faces = split->flipped_faces.size();
  return true;
}

// CGAL orients the soup of position triangles, duplicating positions where the surface is
// not manifold; new positions are copies appended after the existing ones. Each corner's
// wedge then moves to the corner's new position.
void orient(Mesh& mesh, RepairReport& report) {
  using Point = CGAL::Simple_cartesian<double>::Point_3;
  std::vector<Point> points;
  points.reserve(mesh.positions.size());
  for (const Vec3f& p : mesh.positions) points.emplace_back(p.x(), p.y(), p.z());
  std::vector<std::array<size_t, 3>> polygons(mesh.triangles.size());
  for (size_t f = 0; f < polygons.size(); ++f) {
    const Triangle p = mesh.position_triangle(f);
    polygons[f] = {p[0], p[1], p[2]};
  }
  const size_t original_points = points.size();
  CGAL::Polygon_mesh_processing::orient_polygon_soup(points, polygons);
  if (polygons.size() != mesh.triangles.size())
    throw std::runtime_error("repair: orienting the faces changed their number");

  mesh.positions.reserve(points.size());  // exactly, as in split_fans
  for (size_t p = original_points; p < points.size(); ++p)
    mesh.positions.emplace_back(float(points[p].x()), float(points[p].y()), float(points[p].z()));
  report.split_positions = points.size() - original_points;

  // A corner's new position is either its own or a copy with the same coordinates; only those
  // at a copy can need a new wedge.
  size_t moved_corners = 0;
  for (const auto& polygon : polygons)
    for (size_t p : polygon) moved_corners += p >= original_points;
  reserve_wedges(mesh, moved_corners);
  WedgeMover mover(mesh);
  for (size_t f = 0; f < polygons.size(); ++f) {
    const Triangle old = mesh.triangles[f];
    std::array<int, 3> corner{};  // the old corner at each new corner: the one at the same point
    for (int k = 0; k < 3; ++k) {
      const Vec3f& at = mesh.positions[polygons[f][k]];
      for (int c = 0; c < 3; ++c)
        if (mesh.positions[mesh.wedge_position[old[c]]] == at) corner[k] = c;
    }
    for (int k = 0; k < 3; ++k)
      mesh.triangles[f][k] = mover.wedge_at(old[corner[k]], static_cast<uint32_t>(polygons[f][k]));
    if ((corner[1] - corner[0] + 3) % 3 != 1) ++report.flipped_faces;
  }
}

}  // namespace

std::vector<std::string> RepairReport::lines() const {
  std::vector<std::string> out;
  if (dropped_degenerate) out.push_back(fmt::format("dropped {} faces that repeat a position", dropped_degenerate));
  if (dropped_duplicates) out.push_back(fmt::format("dropped {} duplicate faces", dropped_duplicates));
  if (split_positions) out.push_back(fmt::format("split {} non-manifold positions", split_positions));
  if (flipped_faces) out.push_back(fmt::format("reversed {} faces to orient the surface", flipped_faces));
  return out;
}

RepairReport repair_mesh(Mesh& mesh) {
  RepairReport report;
  // The steps' tables (up to about 90 bytes per vertex) go back to the system as they are
  // freed (LargeVector): kept in the heap they would stay resident, and the next step's peak,
  // or the simplifier's, would stack on them. What is left in the heap at the end (the
  // loader's tables, the mesh's arrays that a split or CGAL's soup outgrew) is returned too.
  drop_degenerate_and_duplicates(mesh, report);
  if (!is_oriented_manifold(mesh) && !split_fans(mesh, report)) orient(mesh, report);
  return_free_memory();
  return report;
}

}  // namespace meshlod
