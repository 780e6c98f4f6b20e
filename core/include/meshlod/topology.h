// meshlod core: topology statistics over position indices (seams do not count as borders).
#pragma once

#include "meshlod/memory.h"
#include "meshlod/mesh.h"

#include <optional>
#include <string>

namespace meshlod {

struct TopologyInfo {
  size_t referenced_positions = 0;
  size_t edges = 0;
  size_t boundary_edges = 0;         // edges with one face
  size_t non_manifold_edges = 0;     // edges with three or more faces
  size_t non_manifold_vertices = 0;  // vertices whose faces form more than one fan
  size_t boundary_loops = 0;
  size_t connected_components = 0;           // faces connected through shared positions
  size_t degenerate_faces = 0;               // a repeated position or zero area
  size_t duplicate_faces = 0;                // same three positions as an earlier face, any order
  size_t inconsistently_oriented_edges = 0;  // manifold edges whose faces traverse it the same way
  // Genus from Euler's formula, V - E + F = 2(C - g) - B, only for an oriented 2-manifold
  // (with or without boundary) free of degenerate faces.
  std::optional<long> genus;

  bool is_closed_manifold() const {
    return boundary_edges == 0 && non_manifold_edges == 0 && non_manifold_vertices == 0;
  }
};

TopologyInfo analyze_topology(const Mesh& mesh);

// No edge with three or more faces, no vertex with more than one fan of faces, and no two
// faces traversing an edge the same way (borders allowed): what repair_mesh needs to know of
// analyze_topology, without its face and component counts.
bool is_oriented_manifold(const Mesh& mesh);

// What makes a surface an oriented manifold when it is one except at a few spots, as scans
// are: faces reversed where they disagree with the faces they share an edge with, and every
// position split into its fans (the faces around it, joined across edges with two faces and
// cut at edges with three or more).
// - `flipped_faces`: ascending. Each patch of faces joined by two-face edges keeps the
//   orientation most of its faces have.
// - `corner_position`: per corner (3 * face + k), its position afterwards. A position keeps the
//   fan of its lowest corner; each other fan gets a new position, numbered from
//   positions.size() on in the order of the fans' lowest corners. Faces with a repeated
//   position keep theirs.
// Afterwards every edge has at most two faces, traversing it opposite ways, and every position
// one fan (faces with a repeated position aside). nullopt when a patch cannot agree on an
// orientation (a Moebius strip).
struct FanSplit {
  std::vector<uint32_t> flipped_faces;
  LargeVector<uint32_t> corner_position;
  size_t positions = 0;  // old and new
};
std::optional<FanSplit> split_into_fans(const Mesh& mesh);

// Faces that use the same three positions, in any order, as an earlier face; ascending.
std::vector<uint32_t> find_duplicate_faces(const Mesh& mesh);

// Output integrity: throws std::runtime_error (an internal error: exit code 3) naming `what`
// when `level` has more non-manifold edges or vertices than its input had.
void check_no_new_non_manifold(const TopologyInfo& input, const Mesh& level, const std::string& what);

// Unique undirected edges between positions, each with the number of faces using it.
// Sorted by (lower index, higher index); the order later stages can rely on.
struct EdgeUse {
  uint32_t a, b;  // a < b
  uint32_t faces;
};
std::vector<EdgeUse> count_edge_uses(const Mesh& mesh);

}  // namespace meshlod
