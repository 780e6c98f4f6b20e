// meshlod core: repairing a raw scan's connectivity before simplification.
//
// Scans come with duplicate faces, faces that repeat a position, edges shared by three or
// more faces and vertices where separate fans of faces meet. The simplifier never moves such
// spots, so they survive as clusters of tiny triangles; repairing them first lets the whole
// surface simplify. Geometry is never moved: only faces are dropped, positions duplicated
// and face orientations made consistent.
#pragma once

#include "meshlod/mesh.h"

#include <string>
#include <vector>

namespace meshlod {

struct RepairReport {
  size_t dropped_degenerate = 0;   // faces using one position twice
  size_t dropped_duplicates = 0;   // faces with the same three positions as an earlier one
  size_t split_positions = 0;      // positions added so that every edge and vertex is manifold
  size_t flipped_faces = 0;        // faces reversed to agree with their neighbours
  bool changed() const { return dropped_degenerate + dropped_duplicates + split_positions + flipped_faces > 0; }
  // One line per kind of change, for reports and logs ("dropped 7 duplicate faces", ...).
  std::vector<std::string> lines() const;
};

// Repairs `mesh` in place: drops degenerate and duplicate faces, then, if any edge or vertex
// is non-manifold or the orientation is inconsistent, splits positions into their fans
// (split_into_fans) when that is enough, and otherwise splits positions and orients faces
// with CGAL's orient_polygon_soup. Wedges follow their positions: a wedge used on both sides
// of a split is duplicated, its attributes kept. Deterministic.
RepairReport repair_mesh(Mesh& mesh);

}  // namespace meshlod
