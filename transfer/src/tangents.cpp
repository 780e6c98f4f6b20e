// MikkTSpace tangents, written from Mikkelsen's description ("Simulation of wrinkled surfaces
// revisited", 2008, and the notes of the reference implementation at mikktspace.com), so that a
// normal map baked here decodes exactly in every engine that uses the same basis:
//
//  1. Corners are welded into vertices by exact (position, normal, UV) equality.
//  2. Each triangle gets the unit direction of increasing u (dP/du) and its UV orientation;
//     triangles of zero UV area carry no direction and join whatever group reaches them.
//  3. Around each vertex, the triangles connected through shared edges that have the same
//     UV orientation form a group (mirrored UVs meeting at a vertex give two groups).
//  4. A group's tangent is the sum of its triangles' directions, each projected onto the
//     plane of the vertex normal and weighted by the triangle's angle at the vertex.
//
// UVs are in glTF's convention (v down), MikkTSpace's are OpenGL's (v up): v is negated on the
// way in, which keeps every tangent and flips the orientation, i.e. the sign w that glTF wants.
// Not reproduced: the reference's split of a group into sub-groups whose directions are exactly
// opposite (its default angular threshold of 180 degrees merges everything else).
#include "meshlod/transfer.h"

#include "wedges.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <numeric>

namespace meshlod {

namespace {

constexpr uint32_t no_neighbor = UINT32_MAX;
constexpr uint32_t no_group = UINT32_MAX;

bool not_zero(float x) {
  return std::fabs(x) > FLT_MIN;
}
bool not_zero(const Vec3f& v) {
  return not_zero(v.x()) || not_zero(v.y()) || not_zero(v.z());
}
Vec3f normalized_if_not_zero(const Vec3f& v) {
  return not_zero(v) ? Vec3f(v.normalized()) : v;
}
Vec3f project_onto_plane(const Vec3f& v, const Vec3f& normal) {
  return v - normal.dot(v) * normal;
}

struct CornerInput {
  Vec3f position, normal;
  Vec2f uv;  // v negated: OpenGL's convention
};

// Step 1: a vertex id per corner; corners with bit-identical attributes share one.
std::vector<uint32_t> weld_corners(const std::vector<CornerInput>& corners) {
  auto key = [&](uint32_t c) {
    const CornerInput& k = corners[c];
    return std::array<float, 8>{k.position.x(), k.position.y(), k.position.z(), k.normal.x(),
                                k.normal.y(),   k.normal.z(),   k.uv.x(),       k.uv.y()};
  };
  std::vector<uint32_t> order(corners.size());
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
    const auto ka = key(a), kb = key(b);
    return ka != kb ? ka < kb : a < b;
  });
  std::vector<uint32_t> vertex(corners.size());
  uint32_t id = 0;
  for (size_t i = 0; i < order.size(); ++i) {
    if (i > 0 && key(order[i]) != key(order[i - 1])) ++id;
    vertex[order[i]] = id;
  }
  return vertex;
}

struct TriangleFrame {
  Vec3f direction{0, 0, 0};             // unit dP/du, or zero
  bool orientation_preserving = false;  // positive UV area
  bool groups_with_any = true;          // zero UV area: takes the orientation of its group
  bool degenerate = false;              // two corners welded into one vertex
};

// Step 2.
TriangleFrame triangle_frame(const CornerInput* c) {
  TriangleFrame frame;
  const Vec2f t21 = c[1].uv - c[0].uv, t31 = c[2].uv - c[0].uv;
  const Vec3f d1 = c[1].position - c[0].position, d2 = c[2].position - c[0].position;
  const float signed_area = t21.x() * t31.y() - t21.y() * t31.x();
  Vec3f direction = t31.y() * d1 - t21.y() * d2;
  Vec3f bidirection = -t31.x() * d1 + t21.x() * d2;
  frame.orientation_preserving = signed_area > 0;
  if (not_zero(signed_area)) {
    const float sign = frame.orientation_preserving ? 1.0f : -1.0f;
    const float length = direction.norm(), bilength = bidirection.norm();
    if (not_zero(length)) direction *= sign / length;
    const float magnitude = length / std::fabs(signed_area), bimagnitude = bilength / std::fabs(signed_area);
    if (not_zero(magnitude) && not_zero(bimagnitude)) frame.groups_with_any = false;
  }
  frame.direction = direction;
  return frame;
}

// Triangle neighbours across each edge (edge k runs from corner k to corner k+1): the first
// other triangle that traverses the same two vertices in the opposite direction.
std::vector<uint32_t> find_neighbors(const std::vector<uint32_t>& vertex, const std::vector<TriangleFrame>& frames) {
  const size_t triangle_count = frames.size();
  struct DirectedEdge {
    uint32_t from, to, corner;
  };
  std::vector<DirectedEdge> edges;
  edges.reserve(vertex.size());
  for (uint32_t t = 0; t < triangle_count; ++t) {
    if (frames[t].degenerate) continue;
    for (uint32_t k = 0; k < 3; ++k) edges.push_back({vertex[3 * t + k], vertex[3 * t + (k + 1) % 3], 3 * t + k});
  }
  std::sort(edges.begin(), edges.end(), [](const DirectedEdge& a, const DirectedEdge& b) {
    return std::tie(a.from, a.to, a.corner) < std::tie(b.from, b.to, b.corner);
  });
  std::vector<uint32_t> neighbor(vertex.size(), no_neighbor);
  for (uint32_t t = 0; t < triangle_count; ++t) {
    if (frames[t].degenerate) continue;
    for (uint32_t k = 0; k < 3; ++k) {
      const uint32_t corner = 3 * t + k;
      if (neighbor[corner] != no_neighbor) continue;
      const DirectedEdge opposite{vertex[3 * t + (k + 1) % 3], vertex[corner], 0};
      auto it =
          std::lower_bound(edges.begin(), edges.end(), opposite, [](const DirectedEdge& a, const DirectedEdge& b) {
            return std::tie(a.from, a.to, a.corner) < std::tie(b.from, b.to, b.corner);
          });
      for (; it != edges.end() && it->from == opposite.from && it->to == opposite.to; ++it) {
        if (neighbor[it->corner] != no_neighbor || it->corner / 3 == t) continue;
        neighbor[corner] = it->corner / 3;
        neighbor[it->corner] = t;
        break;
      }
    }
  }
  return neighbor;
}

struct Group {
  uint32_t vertex;
  bool orientation_preserving;
  std::vector<uint32_t> triangles;
};

// Step 3: grows groups around each vertex through edge neighbours of equal orientation.
class GroupBuilder {
 public:
  GroupBuilder(const std::vector<uint32_t>& vertex, const std::vector<uint32_t>& neighbor,
               std::vector<TriangleFrame>& frames)
      : vertex_(vertex), neighbor_(neighbor), frames_(frames), corner_group_(vertex.size(), no_group) {}

  void build() {
    for (uint32_t t = 0; t < frames_.size(); ++t) {
      if (frames_[t].degenerate) continue;
      for (uint32_t k = 0; k < 3; ++k) {
        const uint32_t corner = 3 * t + k;
        if (corner_group_[corner] != no_group) continue;
        const uint32_t g = static_cast<uint32_t>(groups_.size());
        groups_.push_back({vertex_[corner], frames_[t].orientation_preserving, {t}});
        corner_group_[corner] = g;
        grow(neighbor_[corner], g);
        grow(neighbor_[3 * t + (k + 2) % 3], g);
      }
    }
  }
  const std::vector<Group>& groups() const { return groups_; }
  const std::vector<uint32_t>& corner_group() const { return corner_group_; }

 private:
  // Adds triangle t to group g if it belongs there; continues through t's two edges at the
  // group's vertex. Returns whether t is in g.
  bool grow(uint32_t t, uint32_t g) {
    if (t == no_neighbor) return false;
    Group& group = groups_[g];
    const uint32_t k = vertex_[3 * t] == group.vertex ? 0 : vertex_[3 * t + 1] == group.vertex ? 1 : 2;
    const uint32_t corner = 3 * t + k;
    if (corner_group_[corner] == g) return true;
    if (corner_group_[corner] != no_group) return false;
    TriangleFrame& frame = frames_[t];
    const bool untouched = corner_group_[3 * t] == no_group && corner_group_[3 * t + 1] == no_group &&
                           corner_group_[3 * t + 2] == no_group;
    if (frame.groups_with_any && untouched) frame.orientation_preserving = group.orientation_preserving;
    if (frame.orientation_preserving != group.orientation_preserving) return false;
    group.triangles.push_back(t);
    corner_group_[corner] = g;
    grow(neighbor_[corner], g);
    grow(neighbor_[3 * t + (k + 2) % 3], g);
    return true;
  }

  const std::vector<uint32_t>& vertex_;
  const std::vector<uint32_t>& neighbor_;
  std::vector<TriangleFrame>& frames_;
  std::vector<uint32_t> corner_group_;
  std::vector<Group> groups_;
};

// Step 4.
Vec3f group_tangent(const Group& group, const std::vector<CornerInput>& corners, const std::vector<uint32_t>& vertex,
                    const std::vector<TriangleFrame>& frames) {
  Vec3f sum(0, 0, 0);
  for (uint32_t t : group.triangles) {
    if (frames[t].groups_with_any) continue;
    const uint32_t k = vertex[3 * t] == group.vertex ? 0 : vertex[3 * t + 1] == group.vertex ? 1 : 2;
    const Vec3f& normal = corners[3 * t + k].normal;
    const Vec3f direction = normalized_if_not_zero(project_onto_plane(frames[t].direction, normal));
    const Vec3f& here = corners[3 * t + k].position;
    const Vec3f to_previous =
        normalized_if_not_zero(project_onto_plane(corners[3 * t + (k + 2) % 3].position - here, normal));
    const Vec3f to_next =
        normalized_if_not_zero(project_onto_plane(corners[3 * t + (k + 1) % 3].position - here, normal));
    const float angle = std::acos(std::clamp(to_previous.dot(to_next), -1.0f, 1.0f));
    sum += angle * direction;
  }
  return normalized_if_not_zero(sum);
}

}  // namespace

std::vector<Vec3f> smooth_position_normals(const Mesh& mesh) {
  std::vector<Vec3f> sum(mesh.positions.size(), Vec3f::Zero());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Vec3f area = triangle_area_vector(mesh, t);
    for (uint32_t p : mesh.position_triangle(t)) sum[p] += area;
  }
  for (Vec3f& n : sum) n = n.squaredNorm() > 0 ? Vec3f(n.normalized()) : Vec3f(0, 0, 1);
  return sum;
}

void compute_smooth_normals(Mesh& mesh) {
  const std::vector<Vec3f> normals = smooth_position_normals(mesh);
  mesh.normals.resize(mesh.wedge_count());
  for (size_t w = 0; w < mesh.wedge_count(); ++w) mesh.normals[w] = normals[mesh.wedge_position[w]];
}

void compute_tangents(Mesh& mesh, const std::string& name) {
  if (!mesh.has_normals()) throw InputError(name, "tangents need normals");
  if (!mesh.has_uvs(0)) throw InputError(name, "tangents need texture coordinates");
  const size_t triangle_count = mesh.triangles.size();
  std::vector<CornerInput> corners(3 * triangle_count);
  for (size_t t = 0; t < triangle_count; ++t)
    for (int k = 0; k < 3; ++k) {
      const uint32_t w = mesh.triangles[t][k];
      const Vec2f& uv = mesh.uvs[0][w];
      corners[3 * t + k] = {mesh.positions[mesh.wedge_position[w]], mesh.normals[w], Vec2f(uv.x(), -uv.y())};
    }
  const std::vector<uint32_t> vertex = weld_corners(corners);

  std::vector<TriangleFrame> frames(triangle_count);
  tbb::parallel_for(size_t(0), triangle_count, [&](size_t t) {
    frames[t] = triangle_frame(&corners[3 * t]);
    frames[t].degenerate = vertex[3 * t] == vertex[3 * t + 1] || vertex[3 * t + 1] == vertex[3 * t + 2] ||
                           vertex[3 * t] == vertex[3 * t + 2];
  });
  const std::vector<uint32_t> neighbor = find_neighbors(vertex, frames);
  GroupBuilder builder(vertex, neighbor, frames);
  builder.build();
  const std::vector<Group>& groups = builder.groups();
  std::vector<Vec4f> group_value(groups.size());
  tbb::parallel_for(size_t(0), groups.size(), [&](size_t g) {
    const Vec3f t = group_tangent(groups[g], corners, vertex, frames);
    group_value[g] = Vec4f(t.x(), t.y(), t.z(), groups[g].orientation_preserving ? 1.0f : -1.0f);
  });

  // Corners of degenerate triangles copy the first good corner of the same vertex.
  std::vector<Vec4f> corner_tangent(corners.size(), Vec4f(1, 0, 0, 1));
  std::vector<uint32_t> first_good_corner(corners.size(), UINT32_MAX);
  for (uint32_t c = 0; c < corners.size(); ++c) {
    const uint32_t g = builder.corner_group()[c];
    if (g == no_group) continue;
    corner_tangent[c] = group_value[g];
    if (first_good_corner[vertex[c]] == UINT32_MAX) first_good_corner[vertex[c]] = c;
  }
  for (uint32_t c = 0; c < corners.size(); ++c)
    if (builder.corner_group()[c] == no_group && first_good_corner[vertex[c]] != UINT32_MAX)
      corner_tangent[c] = corner_tangent[first_good_corner[vertex[c]]];

  // One tangent per wedge: a wedge whose corners fall into different groups is split.
  mesh.tangents.clear();
  mesh.tangents = detail::split_wedges_by(mesh, corner_tangent, [](const Vec4f& a, const Vec4f& b) { return a == b; });
  // Where the reference leaves a zero tangent (a group whose directions cancel, or UVs without
  // area), glTF requires a unit one: any direction perpendicular to the normal will do, since
  // the normal map has no usable basis there anyway.
  for (size_t w = 0; w < mesh.tangents.size(); ++w) {
    Vec4f& t = mesh.tangents[w];
    if (t.head<3>().squaredNorm() > 1e-12f) continue;
    const Vec3f& n = mesh.normals[w];
    const Vec3f axis = std::abs(n.x()) < 0.9f ? Vec3f(1, 0, 0) : Vec3f(0, 1, 0);
    const Vec3f perpendicular = (axis - axis.dot(n) * n).normalized();
    t.head<3>() = perpendicular.allFinite() ? perpendicular : Vec3f(1, 0, 0);
  }
}

}  // namespace meshlod
