// Topology statistics on position indices, with flat arrays: a sorted half-edge list gives
// edge valences and orientation, union-find gives components, fans and boundary loops;
// is_oriented_manifold needs only the corners at each position.
#include "meshlod/topology.h"

#include "meshlod/memory.h"

#include <fmt/format.h>

#include <algorithm>
#include <numeric>
#include <stdexcept>

namespace meshlod {

namespace {

class UnionFind {
 public:
  explicit UnionFind(size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0u); }
  uint32_t find(uint32_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  void unite(uint32_t a, uint32_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  LargeVector<uint32_t> parent_;
};

// A half-edge in 8 bytes: its lower position is the group it is listed in (HalfEdges).
struct HalfEdge {
  uint32_t higher;  // the edge's higher position
  uint32_t bits;    // corner << 1 | forward
  // 3 * face + k: the edge runs from corner k to corner k+1 of the face.
  uint32_t corner() const { return bits >> 1; }
  bool forward() const { return bits & 1; }  // runs from the lower to the higher position
};

// The half-edges of position v, the lower end of each, are list[start[v]..start[v+1]).
struct HalfEdges {
  LargeVector<uint32_t> start;
  LargeVector<HalfEdge> list;

  // Calls edge(lower, higher, first, last) for each undirected edge, whose half-edges are
  // list[first..last), in ascending order of (lower, higher).
  template <typename EdgeFn>
  void for_each_edge(EdgeFn edge) const {
    for (uint32_t v = 0; v + 1 < start.size(); ++v)
      for (size_t i = start[v], j = i; i < start[v + 1]; i = j) {
        while (j < start[v + 1] && list[j].higher == list[i].higher) ++j;
        edge(v, list[i].higher, i, j);
      }
  }
};

// The corner after `corner` in its face (3 * face + k).
uint32_t next_corner(uint32_t corner) {
  return 3 * (corner / 3) + (corner % 3 + 1) % 3;
}

// Joins the fans of the two faces on a two-face edge, at each of its ends: x and y are the
// corners starting the edge in either face (corner k starts it, corner k+1 ends it).
void join_fans(UnionFind& fans, uint32_t x, uint32_t y, bool same_way) {
  if (same_way)
    fans.unite(x, y), fans.unite(next_corner(x), next_corner(y));
  else
    fans.unite(x, next_corner(y)), fans.unite(next_corner(x), y);
}

bool index_degenerate(const Triangle& p) {
  return p[0] == p[1] || p[1] == p[2] || p[0] == p[2];
}

// Counting-sort offsets: start[k]..start[k+1] is bucket k's range, for keys below `buckets`.
template <typename KeyOf>
LargeVector<uint32_t> bucket_starts(size_t buckets, size_t items, KeyOf key_of) {
  LargeVector<uint32_t> start(buckets + 1, 0);
  for (size_t i = 0; i < items; ++i)
    if (const uint32_t key = key_of(i); key != UINT32_MAX) ++start[key + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  return start;
}

// Half-edges of all faces without a repeated position, sorted by undirected edge and then by
// corner: a counting sort on the lower position, then a sort of each (small) bucket, which
// takes a fraction of the time one sort of the whole list does.
HalfEdges sorted_half_edges(const Mesh& mesh) {
  const size_t corners = 3 * mesh.triangles.size();
  if (corners >= (size_t(1) << 31)) throw std::length_error("topology: more than 715 million faces");
  auto lower_end = [&](size_t corner) {
    const uint32_t f = static_cast<uint32_t>(corner / 3), k = static_cast<uint32_t>(corner % 3);
    const Triangle p = mesh.position_triangle(f);
    return index_degenerate(p) ? UINT32_MAX : std::min(p[k], p[(k + 1) % 3]);
  };
  HalfEdges half_edges;
  half_edges.start = bucket_starts(mesh.positions.size(), corners, lower_end);
  half_edges.list.resize(half_edges.start.back());
  LargeVector<uint32_t> fill(half_edges.start.begin(), half_edges.start.end() - 1);
  for (size_t corner = 0; corner < corners; ++corner) {
    const uint32_t lower = lower_end(corner);
    if (lower == UINT32_MAX) continue;
    const Triangle p = mesh.position_triangle(corner / 3);
    const uint32_t a = p[corner % 3], b = p[(corner + 1) % 3];
    half_edges.list[fill[lower]++] = {std::max(a, b), static_cast<uint32_t>(corner) << 1 | uint32_t(a < b)};
  }
  // (higher, corner) order is (higher, bits) order: the corner is the bits' high part.
  for (size_t v = 0; v + 1 < half_edges.start.size(); ++v)
    std::sort(half_edges.list.begin() + half_edges.start[v], half_edges.list.begin() + half_edges.start[v + 1],
              [](const HalfEdge& x, const HalfEdge& y) {
                return x.higher != y.higher ? x.higher < y.higher : x.bits < y.bits;
              });
  return half_edges;
}

// Adds the edge statistics to `info`'s counts: edges, boundary edges and loops, non-manifold
// edges and vertices, inconsistently oriented edges.
void count_edges_and_fans(const Mesh& mesh, TopologyInfo& info) {
  const size_t face_count = mesh.triangles.size();
  const size_t position_count = mesh.positions.size();
  // Edges: valence, orientation, and the corner fans they join.
  const HalfEdges half_edges = sorted_half_edges(mesh);
  UnionFind fans(3 * face_count);
  UnionFind boundary(position_count);
  LargeVector<char> on_boundary(position_count, 0);
  half_edges.for_each_edge([&](uint32_t a, uint32_t b, size_t first, size_t last) {
    ++info.edges;
    if (last - first == 1) {
      ++info.boundary_edges;
      boundary.unite(a, b);
      on_boundary[a] = on_boundary[b] = 1;
    } else if (last - first == 2) {
      const HalfEdge& x = half_edges.list[first];
      const HalfEdge& y = half_edges.list[first + 1];
      if (x.forward() == y.forward()) ++info.inconsistently_oriented_edges;
      join_fans(fans, x.corner(), y.corner(), x.forward() == y.forward());
    } else {
      ++info.non_manifold_edges;
    }
  });
  for (size_t v = 0; v < position_count; ++v)
    if (on_boundary[v] && boundary.find(static_cast<uint32_t>(v)) == v) ++info.boundary_loops;

  // A vertex is non-manifold when its corners fall into more than one fan.
  LargeVector<uint32_t> first_fan(position_count, UINT32_MAX);
  LargeVector<char> counted(position_count, 0);
  for (size_t f = 0; f < face_count; ++f) {
    const Triangle p = mesh.position_triangle(f);
    if (index_degenerate(p)) continue;
    for (int k = 0; k < 3; ++k) {
      const uint32_t fan = fans.find(static_cast<uint32_t>(3 * f + k));
      uint32_t& first = first_fan[p[k]];
      if (first == UINT32_MAX)
        first = fan;
      else if (first != fan && !counted[p[k]]) {
        counted[p[k]] = 1;
        ++info.non_manifold_vertices;
      }
    }
  }
}

}  // namespace

std::vector<uint32_t> find_duplicate_faces(const Mesh& mesh) {
  const size_t face_count = mesh.triangles.size();
  auto sorted_positions = [&](size_t f) {
    Triangle p = mesh.position_triangle(f);
    std::sort(p.begin(), p.end());
    return p;
  };
  // Grouped by lowest position (a counting sort), each group sorted by the other two and
  // then by face: a face repeats its predecessor's positions exactly when it is a duplicate.
  const LargeVector<uint32_t> start =
      bucket_starts(mesh.positions.size(), face_count, [&](size_t f) { return sorted_positions(f)[0]; });
  // (second << 32 | third, face)
  LargeVector<std::pair<uint64_t, uint32_t>> keys(face_count);
  LargeVector<uint32_t> fill(start.begin(), start.end() - 1);
  for (size_t f = 0; f < face_count; ++f) {
    const Triangle p = sorted_positions(f);
    keys[fill[p[0]]++] = {(uint64_t{p[1]} << 32) | p[2], static_cast<uint32_t>(f)};
  }
  std::vector<uint32_t> duplicates;
  for (size_t v = 0; v + 1 < start.size(); ++v) {
    if (start[v + 1] - start[v] < 2) continue;
    std::sort(keys.begin() + start[v], keys.begin() + start[v + 1]);
    for (uint32_t i = start[v] + 1; i < start[v + 1]; ++i)
      if (keys[i].first == keys[i - 1].first) duplicates.push_back(keys[i].second);
  }
  std::sort(duplicates.begin(), duplicates.end());
  return duplicates;
}

std::optional<FanSplit> split_into_fans(const Mesh& mesh) {
  const size_t face_count = mesh.triangles.size(), corners = 3 * face_count;
  auto position = [&](uint32_t corner) { return mesh.wedge_position[mesh.triangles[corner / 3][corner % 3]]; };
  // Per corner, the corner starting the same edge in the other face when the edge has two
  // faces; kNone on borders and on edges with three or more faces.
  constexpr uint32_t kNone = UINT32_MAX;
  LargeVector<uint32_t> across(corners, kNone);
  {
    const HalfEdges half_edges = sorted_half_edges(mesh);
    half_edges.for_each_edge([&](uint32_t, uint32_t, size_t first, size_t last) {
      if (last - first != 2) return;
      across[half_edges.list[first].corner()] = half_edges.list[first + 1].corner();
      across[half_edges.list[first + 1].corner()] = half_edges.list[first].corner();
    });
  }
  FanSplit split;
  // Orientation: faces joined by two-face edges must traverse them opposite ways. Each patch so
  // joined keeps the orientation most of its faces have (ties: its first face's), the fewest
  // reversals. Not the outward one: a closed patch may as well be a cavity's wall (turning each
  // to a positive volume reverses 202 more faces of the half-resolution dragon than CGAL's
  // orient_polygon_soup does). A patch that cannot agree (a Moebius strip) is left to CGAL.
  LargeVector<char> flip(face_count, 0), seen(face_count, 0);
  LargeVector<uint32_t> patch;
  for (uint32_t seed = 0; seed < face_count; ++seed) {
    if (seen[seed]) continue;
    patch.assign(1, seed);
    seen[seed] = 1;
    size_t flipped = 0;
    for (size_t i = 0; i < patch.size(); ++i) {
      const uint32_t f = patch[i];
      for (uint32_t c = 3 * f; c < 3 * f + 3; ++c) {
        const uint32_t d = across[c];
        if (d == kNone) continue;
        const uint32_t g = d / 3;
        const char want = char(flip[f] ^ (position(c) == position(d)));  // same way: one turns
        if (!seen[g]) {
          seen[g] = 1, flip[g] = want, flipped += want;
          patch.push_back(g);
        } else if (flip[g] != want) {
          return std::nullopt;
        }
      }
    }
    const bool invert = 2 * flipped > patch.size();
    for (uint32_t f : patch)
      if ((flip[f] ^= char(invert))) split.flipped_faces.push_back(f);
  }
  std::sort(split.flipped_faces.begin(), split.flipped_faces.end());
  // Fans: the corners at one position in two faces on a two-face edge belong together.
  UnionFind fans(corners);
  for (uint32_t c = 0; c < corners; ++c) {
    const uint32_t d = across[c];
    if (d == kNone || d < c) continue;
    join_fans(fans, c, d, position(c) == position(d));
  }
  LargeVector<uint32_t>().swap(across);
  // A fan's root is its lowest corner (unite keeps the lower index), so corners in ascending
  // order meet each root before the rest of its fan.
  split.corner_position.resize(corners);
  split.positions = mesh.positions.size();
  LargeVector<char> has_fan(mesh.positions.size(), 0);
  for (uint32_t c = 0; c < corners; ++c) {
    const uint32_t p = position(c);
    const uint32_t root = fans.find(c);
    if (index_degenerate(mesh.position_triangle(c / 3)))
      split.corner_position[c] = p;
    else if (root != c)
      split.corner_position[c] = split.corner_position[root];
    else if (!has_fan[p])
      split.corner_position[c] = p, has_fan[p] = 1;
    else if (split.positions < UINT32_MAX)
      split.corner_position[c] = static_cast<uint32_t>(split.positions++);
    else
      throw std::length_error("topology: splitting the fans needs more than 2^32 positions");
  }
  // Why that leaves no bad edge: around a position, each two-face edge joins two corners, so a
  // fan is a ring or a chain of faces, and a face on an edge with three or more faces can only
  // end a chain. Two such faces share an edge afterwards only if they end the same chains at
  // both of its positions; walking an oriented chain from one end (a -> b) to the other gives
  // b -> a. So no edge keeps three faces or two running the same way, and an edge with two
  // faces keeps them, oriented by the search above.
  return split;
}

std::vector<EdgeUse> count_edge_uses(const Mesh& mesh) {
  std::vector<EdgeUse> edges;
  sorted_half_edges(mesh).for_each_edge([&](uint32_t a, uint32_t b, size_t first, size_t last) {
    edges.push_back({a, b, static_cast<uint32_t>(last - first)});
  });
  return edges;
}

void check_no_new_non_manifold(const TopologyInfo& input, const Mesh& level, const std::string& what) {
  const TopologyInfo t = analyze_topology(level);
  if (t.non_manifold_edges > input.non_manifold_edges || t.non_manifold_vertices > input.non_manifold_vertices)
    throw std::runtime_error(fmt::format("{} has {} non-manifold edges and {} vertices, its input {} and {}", what,
                                         t.non_manifold_edges, t.non_manifold_vertices, input.non_manifold_edges,
                                         input.non_manifold_vertices));
}

// Position by position, from the corners at it, without the sorted half-edges and the
// union-find over every corner that analyze_topology's counts need (half the time on
// the dragon). At position v each face's corner gives the edge leaving v and the one coming
// in. No two leave for the same position and no two come from the same one: then every edge
// has at most two faces, traversing it in opposite directions. Each face's leaving edge is
// the next face's coming edge: one fan is one path (from the one face whose coming edge
// has no other face) or one cycle through all the faces.
bool is_oriented_manifold(const Mesh& mesh) {
  const size_t face_count = mesh.triangles.size();
  if (3 * face_count >= (size_t(1) << 32)) throw std::length_error("topology: more than 1.4 billion faces");
  const LargeVector<uint32_t> start = bucket_starts(mesh.positions.size(), 3 * face_count, [&](size_t corner) {
    const Triangle p = mesh.position_triangle(corner / 3);
    return index_degenerate(p) ? UINT32_MAX : p[corner % 3];
  });
  LargeVector<uint32_t> corners(start.back());
  {
    LargeVector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t f = 0; f < face_count; ++f) {
      const Triangle p = mesh.position_triangle(f);
      if (index_degenerate(p)) continue;
      for (uint32_t k = 0; k < 3; ++k) corners[fill[p[k]]++] = static_cast<uint32_t>(3 * f + k);
    }
  }
  // Per face at v: the far ends of its two edges at v; above a few faces (a polygon's fan
  // triangulation can put thousands at one corner) the lookups go through sorted copies.
  std::vector<uint32_t> leaving, coming, sorted_leaving;
  std::vector<std::pair<uint32_t, uint32_t>> by_coming;  // (coming, face)
  constexpr uint32_t kFewFaces = 16;
  for (size_t v = 0; v + 1 < start.size(); ++v) {
    const uint32_t n = start[v + 1] - start[v];
    if (n == 0) continue;
    leaving.clear(), coming.clear();
    for (uint32_t i = start[v]; i < start[v + 1]; ++i) {
      const Triangle p = mesh.position_triangle(corners[i] / 3);
      const uint32_t k = corners[i] % 3;
      leaving.push_back(p[(k + 1) % 3]), coming.push_back(p[(k + 2) % 3]);
    }
    const bool few = n <= kFewFaces;
    if (few) {
      for (uint32_t i = 0; i < n; ++i)
        for (uint32_t j = i + 1; j < n; ++j)
          if (leaving[j] == leaving[i] || coming[j] == coming[i]) return false;
    } else {
      sorted_leaving = leaving;
      std::sort(sorted_leaving.begin(), sorted_leaving.end());
      by_coming.clear();
      for (uint32_t i = 0; i < n; ++i) by_coming.push_back({coming[i], i});
      std::sort(by_coming.begin(), by_coming.end());
      for (uint32_t i = 1; i < n; ++i)
        if (sorted_leaving[i] == sorted_leaving[i - 1] || by_coming[i].first == by_coming[i - 1].first) return false;
    }
    auto some_face_leaves_for = [&](uint32_t x) {
      if (!few) return std::binary_search(sorted_leaving.begin(), sorted_leaving.end(), x);
      return std::find(leaving.begin(), leaving.end(), x) != leaving.end();
    };
    auto face_coming_from = [&](uint32_t x) {  // n for none
      if (!few) {
        const auto it = std::lower_bound(by_coming.begin(), by_coming.end(), std::pair<uint32_t, uint32_t>{x, 0});
        return it != by_coming.end() && it->first == x ? it->second : n;
      }
      return static_cast<uint32_t>(std::find(coming.begin(), coming.end(), x) - coming.begin());
    };
    uint32_t first = 0, path_starts = 0;
    for (uint32_t i = 0; i < n; ++i)
      if (!some_face_leaves_for(coming[i])) first = i, ++path_starts;
    if (path_starts > 1) return false;
    // Walk the fan from its first face: it must reach every face at v.
    uint32_t visited = 1;
    for (uint32_t i = first;; ++visited) {
      const uint32_t next = face_coming_from(leaving[i]);
      if (next == n || next == first) break;
      i = next;
    }
    if (visited != n) return false;
  }
  return true;
}

TopologyInfo analyze_topology(const Mesh& mesh) {
  TopologyInfo info;
  const size_t face_count = mesh.triangles.size();
  const size_t position_count = mesh.positions.size();

  // Degenerate and duplicate faces.
  for (size_t f = 0; f < face_count; ++f)
    if (index_degenerate(mesh.position_triangle(f)) || triangle_area_vector(mesh, f).squaredNorm() == 0.0f)
      ++info.degenerate_faces;
  info.duplicate_faces = find_duplicate_faces(mesh).size();

  // Referenced positions and connected components.
  LargeVector<char> referenced(position_count, 0);
  UnionFind components(position_count);
  for (size_t f = 0; f < face_count; ++f) {
    const Triangle p = mesh.position_triangle(f);
    for (uint32_t v : p) referenced[v] = 1;
    components.unite(p[0], p[1]);
    components.unite(p[1], p[2]);
  }
  for (size_t v = 0; v < position_count; ++v) {
    if (!referenced[v]) continue;
    ++info.referenced_positions;
    if (components.find(static_cast<uint32_t>(v)) == v) ++info.connected_components;
  }

  count_edges_and_fans(mesh, info);

  if (info.non_manifold_edges == 0 && info.non_manifold_vertices == 0 && info.degenerate_faces == 0 &&
      info.inconsistently_oriented_edges == 0) {
    const long euler =
        static_cast<long>(info.referenced_positions) - static_cast<long>(info.edges) + static_cast<long>(face_count);
    const long twice_genus =
        2 * static_cast<long>(info.connected_components) - static_cast<long>(info.boundary_loops) - euler;
    if (twice_genus >= 0 && twice_genus % 2 == 0) info.genus = twice_genus / 2;
  }
  return info;
}

}  // namespace meshlod
