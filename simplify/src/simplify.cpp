// Edge-collapse simplification, in the order it runs:
//   1. prepare: the centre and scale of a unit internal frame (positions stay in model units
//      and single precision, and are worked on in that frame in double); join a position's
//      wedges that carry the same attributes; drop faces with a repeated position;
//   2. quadrics: area-weighted face planes, plus constraint planes along open borders,
//      attribute seams (Garland & Heckbert 1997) and folds (thin fins' knife edges): they
//      measure the distance to the original that error bounds and reports speak of, and place
//      vertices along borders;
//   3. passes until a stop condition holds: build position -> triangle adjacency, classify
//      positions (once), list the edges and price each in parallel from the sums over its
//      ends' faces (their "stars", summed in a window that slides with the listing:
//      Lindstrom & Turk's volume-preserving placement and swept-volume cost, plus the
//      quadric distance, the ends' move off the surface and the attribute error), keeping
//      the cheap end of the list only, then choose the cheapest edges in cost order, at most
//      one collapse per position and pass, and collapse them in batches in edge order, each
//      priced again (on the surface as the pass has left it) and checked against the link
//      condition, face flips, slivers and seam consistency;
//   4. compact the wedges and positions that survive and return provenance.
//
// The state and its steps are declared in simplifier.h; the steps that change topology are in
// topology_change.cpp, the quadrics in quadrics.h. The small steps of pricing are defined
// `inline` here: the class is shared with topology_change.cpp, and GCC would otherwise keep
// them as calls (1-2% of the time on the dragon).
#include "meshlod/simplify.h"

#include "simplifier.h"

#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>

namespace meshlod {

namespace simplifier {

namespace {

// x^(1/3) for the costs, a few times faster than std::cbrt, which took a tenth of a price: an
// estimate from the exponent bits (within 5%, as in fdlibm's cbrt) and two steps of Halley's
// iteration, each of which cubes the relative error (to below 1e-12). The float cost it goes
// into then rounds as it did with std::cbrt except within 1e-12 of a rounding midpoint (the
// outputs of every scan tried were identical). Normal numbers up to 2^1000 only, where the
// estimate and the steps hold: others, which no cost reaches, go to std::cbrt.
double cube_root(double x) {
  if (!(x >= std::numeric_limits<double>::min() && x <= 0x1p1000)) return std::cbrt(x);
  uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  bits = (bits >> 32) / 3 + 715094163;  // fdlibm's B1: the exponent's bias, a third of it
  bits <<= 32;
  double y;
  std::memcpy(&y, &bits, sizeof y);
  for (int step = 0; step < 2; ++step) {
    const double y3 = y * y * y;
    y *= (y3 + 2 * x) / (2 * y3 + x);
  }
  return y;
}

// m^-1 r by cofactors for a symmetric 3x3 m, which is positive definite wherever it is used
// (regularised); NaN when singular.
Vec3d solve_symmetric(const Eigen::Matrix3d& m, const Vec3d& r) {
  const double c00 = m(1, 1) * m(2, 2) - m(1, 2) * m(1, 2), c01 = m(0, 2) * m(1, 2) - m(0, 1) * m(2, 2),
               c02 = m(0, 1) * m(1, 2) - m(0, 2) * m(1, 1), c11 = m(0, 0) * m(2, 2) - m(0, 2) * m(0, 2),
               c12 = m(0, 1) * m(0, 2) - m(0, 0) * m(1, 2), c22 = m(0, 0) * m(1, 1) - m(0, 1) * m(0, 1);
  const double det = m(0, 0) * c00 + m(0, 1) * c01 + m(0, 2) * c02;
  if (!(std::abs(det) > 0)) return Vec3d::Constant(std::numeric_limits<double>::quiet_NaN());
  return Vec3d(c00 * r.x() + c01 * r.y() + c02 * r.z(), c01 * r.x() + c11 * r.y() + c12 * r.z(),
               c02 * r.x() + c12 * r.y() + c22 * r.z()) /
         det;
}

// The mesh's positions in Morton order of their cells in a 2^21 grid over `box`, ties in the
// mesh's order: for each place in that order, the position's index in the mesh.
LargeVector<uint32_t> spatial_order(const Mesh& mesh, const BoundingBox& box) {
  constexpr int kBits = 21;
  const uint32_t n = static_cast<uint32_t>(mesh.positions.size());
  const float extent = (box.max - box.min).maxCoeff();
  const double to_cell = extent > 0 ? double((1u << kBits) - 1) / extent : 0.0;
  auto spread = [](uint64_t x) {  // the 21 bits of x to every third bit
    x = (x | x << 32) & 0x1f00000000ffffull;
    x = (x | x << 16) & 0x1f0000ff0000ffull;
    x = (x | x << 8) & 0x100f00f00f00f00full;
    x = (x | x << 4) & 0x10c30c30c30c30c3ull;
    return (x | x << 2) & 0x1249249249249249ull;
  };
  LargeVector<std::pair<uint64_t, uint32_t>> keyed(n);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n, 4096), [&](const tbb::blocked_range<uint32_t>& r) {
    for (uint32_t p = r.begin(); p < r.end(); ++p) {
      uint64_t key = 0;
      for (int k = 0; k < 3; ++k) {
        // Positions no face uses may lie outside the box, and NaN goes to cell 0.
        const double cell = (double(mesh.positions[p][k]) - box.min[k]) * to_cell;
        key |= spread(cell > 0 ? static_cast<uint64_t>(std::min(cell, double((1u << kBits) - 1))) : 0) << k;
      }
      keyed[p] = {key, p};
    }
  });
  // The pairs are distinct: one order for any thread count.
  tbb::parallel_sort(keyed.begin(), keyed.end());
  LargeVector<uint32_t> order(n);
  for (uint32_t i = 0; i < n; ++i) order[i] = keyed[i].second;
  return order;
}

// Whether a mesh lists its positions in no spatial order: a quarter or more of its faces'
// edges join positions more than 8,192 apart in its numbering. The scans have 0-22%, as
// loaded or in the order their faces first use their positions (the benchmark's; the
// armadillo the most), the dragon subdivided twice 58%, a shuffled mesh nearly all. (Only the
// positions' order is judged: the faces of a mesh so ordered are taken as they come.)
bool lacks_spatial_order(const Mesh& mesh) {
  constexpr uint32_t kFar = 8192;
  size_t far = 0;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Triangle p = mesh.position_triangle(t);
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = p[k], b = p[(k + 1) % 3];
      far += (a > b ? a - b : b - a) > kFar;
    }
  }
  return far > 0 && 4 * far >= 3 * mesh.triangles.size();  // a quarter of three edges per face
}

// The indices [0, count) in order of key(i), a place in [0, places) (ties in index order):
// for each place in that order, the index.
template <class Key>
LargeVector<uint32_t> counting_order(uint32_t count, uint32_t places, const Key& key) {
  LargeVector<uint32_t> start(size_t(places) + 1, 0), order(count);
  for (uint32_t i = 0; i < count; ++i) ++start[key(i) + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  for (uint32_t i = 0; i < count; ++i) order[start[key(i)]++] = i;
  return order;
}

}  // namespace

void Simplifier::prepare() {
  const BoundingBox box = bounding_box(input_);
  centre_ = (0.5 * (box.min + box.max)).cast<double>();
  scale_ = std::max<double>(box.diagonal(), 1e-30);
  inverse_scale_ = 1.0 / scale_;
  // Cuts add positions, wedges and triangles (cut_handle), filled holes triangles
  // (fill_triangle_holes, from the first pass, the run's peak): with topology change the
  // arrays get room for them before they are filled, where growing a full one would hold two
  // copies at once (the half-resolution dragon's 2,199 border loops: 170 -> 160 B per vertex
  // at 10%). Mapped memory that is never written costs nothing.
  if (options_.allow_topology_change) {
    spare_positions_ = input_.positions.size() / 32 + 64;
    spare_wedges_ = input_.wedge_count() / 32 + 64;
    spare_triangles_ = input_.triangles.size() / 32 + 64;
  }
  // A mesh listed in no spatial order (subdivided, say, or written out of a hash table) is
  // numbered in one of the simplifier's own, positions and wedges: the faces around a
  // position, the far ends of its edges and their data then lie close by in memory, in the
  // listing's window of stars and in the caches (the shuffled dragon at 10%: 4-6 s -> 2.4 s on
  // one thread; subdivided twice, scale.md: 34.3 s -> 27.6 s on two). Other orders are kept:
  // on the scans Morton order gains as much on some (the armadillo: -12%) as it loses on
  // others (the horse: +6%).
  const uint32_t n = static_cast<uint32_t>(input_.positions.size());
  const uint32_t wedges = static_cast<uint32_t>(input_.wedge_count());
  // Per input position its place, and per place the input's wedge: empty while the input's
  // numbering is kept.
  LargeVector<uint32_t> rank, wedge_order;
  // Renumbered, wedges one per position in the positions' numbering keep that (their list
  // stays the identity); others are ordered by their positions' places.
  bool wedges_follow_positions = false;
  positions_.reserve(n + spare_positions_);
  if (lacks_spatial_order(input_)) {
    input_position_ = spatial_order(input_, box);
    rank.resize(n);
    positions_.resize(n);
    for (uint32_t i = 0; i < n; ++i) rank[input_position_[i]] = i, positions_[i] = input_.positions[input_position_[i]];
    wedges_follow_positions = wedges == n;
    for (uint32_t w = 0; w < wedges && wedges_follow_positions; ++w)
      wedges_follow_positions = input_.wedge_position[w] == w;
    if (wedges_follow_positions) {
      wedge_order.assign(input_position_.begin(), input_position_.end());
    } else {
      wedge_order = counting_order(wedges, n, [&](uint32_t w) { return rank[input_.wedge_position[w]]; });
      own_wedge_position_.reserve(wedges + spare_wedges_);
      own_wedge_position_.resize(wedges);
      for (uint32_t i = 0; i < wedges; ++i) own_wedge_position_[i] = rank[input_.wedge_position[wedge_order[i]]];
      wedge_position_.list = &own_wedge_position_;
    }
  } else {
    positions_.assign(input_.positions.begin(), input_.positions.end());
  }
  auto copy_with_room = [&](auto& to, const auto& from) {
    if (from.empty()) return;
    to.reserve(from.size() + spare_wedges_);
    if (wedge_order.empty()) return to.assign(from.begin(), from.end());
    to.resize(from.size());
    for (uint32_t i = 0; i < wedges; ++i) to[i] = from[wedge_order[i]];
  };
  copy_with_room(attributes_.normals, input_.normals);
  for (int s = 0; s < 2; ++s) copy_with_room(attributes_.uvs[s], input_.uvs[s]);
  copy_with_room(attributes_.colors, input_.colors);
  using Source = Channel::Source;
  for (int k = 0; k < 3 && attributes_.has_normals(); ++k)
    channels_.push_back({Source::normal, k, options_.normal_weight});
  for (int s = 0; s < 2; ++s)
    for (int k = 0; k < 2 && attributes_.has_uvs(s); ++k)
      channels_.push_back({s == 0 ? Source::uv0 : Source::uv1, k, options_.uv_weight});
  for (int k = 0; k < 4 && attributes_.has_colors(); ++k)
    channels_.push_back({Source::color, k, options_.color_weight});
  for (Channel& channel : channels_) {
    channel.low = std::numeric_limits<float>::infinity(), channel.high = -channel.low;
    for (uint32_t w = 0; w < wedges; ++w) {
      const float value = channel.at(input_, w);
      channel.low = std::min(channel.low, value), channel.high = std::max(channel.high, value);
    }
  }
  // Wedges of one position whose attributes are all equal split nothing (load_mesh joins them,
  // a mesh built in code may not): they become one, so that no seam holds the collapses to a
  // line that is not there. Each wedge takes the first one of its position with the same
  // values; the distinct ones of a position are chained.
  // In the input's numbering, then in the simplifier's.
  LargeVector<uint32_t> same_wedge(wedges), next_distinct(wedges, UINT32_MAX);
  {
    LargeVector<uint32_t> first_distinct(n, UINT32_MAX);
    auto same_values = [&](uint32_t v, uint32_t w) {
      for (const Channel& channel : channels_)
        if (!(channel.at(input_, v) == channel.at(input_, w))) return false;
      return true;
    };
    for (uint32_t w = 0; w < wedges; ++w) {
      uint32_t* link = &first_distinct[input_.wedge_position[w]];
      while (*link != UINT32_MAX && !same_values(*link, w)) link = &next_distinct[*link];
      if (*link == UINT32_MAX) *link = w;
      same_wedge[w] = *link;
    }
  }
  LargeVector<uint32_t>().swap(next_distinct);
  if (!wedge_order.empty()) {
    // Per input wedge its place (for wedges that follow the positions, the positions').
    LargeVector<uint32_t> wedge_rank;
    if (!wedges_follow_positions) {
      wedge_rank.resize(wedges);
      for (uint32_t i = 0; i < wedges; ++i) wedge_rank[wedge_order[i]] = i;
      input_wedge_ = std::move(wedge_order);
    }
    const LargeVector<uint32_t>& place = wedges_follow_positions ? rank : wedge_rank;
    for (uint32_t& w : same_wedge) w = place[w];
  }
  LargeVector<uint32_t>().swap(wedge_order);
  triangles_.reserve(input_.triangles.size() + spare_triangles_);
  auto degenerate = [&](uint32_t t) {
    const Triangle p = input_.position_triangle(t);
    return p[0] == p[1] || p[1] == p[2] || p[0] == p[2];
  };
  auto add = [&](uint32_t t) {
    const Triangle& corners = input_.triangles[t];
    triangles_.push_back({same_wedge[corners[0]], same_wedge[corners[1]], same_wedge[corners[2]]});
  };
  const uint32_t input_triangles = static_cast<uint32_t>(input_.triangles.size());
  if (!rank.empty()) {
    // Renumbered, the triangles follow their lowest corners' places (ties in the input's
    // order), and their origins are listed from the start.
    const LargeVector<uint32_t> order = counting_order(input_triangles, n, [&](uint32_t t) {
      const Triangle p = input_.position_triangle(t);
      return std::min({rank[p[0]], rank[p[1]], rank[p[2]]});
    });
    triangle_origin_.reserve(input_triangles + spare_triangles_);
    for (uint32_t t : order)
      if (!degenerate(t)) add(t), triangle_origin_.push_back(t);
  } else {
    bool identity = true;  // no face dropped so far
    for (uint32_t t = 0; t < input_triangles; ++t) {
      if (degenerate(t)) continue;
      if (identity && triangles_.size() != t) {
        identity = false;
        list_triangle_origins();
      }
      if (!identity) triangle_origin_.push_back(t);
      add(t);
    }
  }
  LargeVector<uint32_t>().swap(same_wedge);
  LargeVector<uint32_t>().swap(rank);
  triangle_alive_.reserve(triangles_.size() + spare_triangles_);
  triangle_alive_.assign(triangles_.size(), 1);
  live_triangles_ = triangles_.size();
  state_.reserve(positions_.size() + spare_positions_);
  state_.assign(positions_.size(), PositionState{});
  LargeVector<uint32_t> first_wedge(positions_.size(), UINT32_MAX), second_wedge(positions_.size(), UINT32_MAX);
  for (const Triangle& t : triangles_)
    for (uint32_t w : t) {
      const uint32_t p = wedge_position_[w];
      if (first_wedge[p] == UINT32_MAX) first_wedge[p] = w;
      if (first_wedge[p] == w) continue;
      if (second_wedge[p] == UINT32_MAX) second_wedge[p] = w;
      state_[p].on_seam = 1;
      state_[p].seam_corner |= second_wedge[p] != w;
    }
  position_forward_.reserve(positions_.size() + spare_positions_);
  position_forward_.resize(positions_.size());
  std::iota(position_forward_.begin(), position_forward_.end(), 0u);
  assign_blocks();
  max_error_internal_ = options_.max_error / scale_;
  cos_normal_change_ = std::cos(options_.max_normal_change_degrees * M_PI / 180.0);
}

// Weight of a full fold's constraint planes (see fold_share), relative to the faces' own
// planes like SimplifyOptions::border_weight, but larger: a fin's rim needs them to hold
// against the pull of its two flat sides, which carry all of the quadric's area.
constexpr double kFoldWeight = 300.0;

namespace {

// How much of a fold an interior edge is, from its two faces' normals: 0 up to a turn of
// 107 degrees (cosine -0.3), rising to 1 where the faces fold flat onto each other, the knife
// edge of a thin fin. There the faces' planes all contain the direction in which the edge
// would retreat across the fin, so their quadrics let it go for nothing.
double fold_share(const Vec3d& normal, const Vec3d& opposite_normal) {
  constexpr double kFoldStart = 0.3;
  const double dot = normal.dot(opposite_normal);
  if (!(dot < 0)) return 0;  // nearly every edge: a turn of at most 90 degrees
  const double cosine = dot / std::sqrt(normal.squaredNorm() * opposite_normal.squaredNorm());
  return std::isfinite(cosine) ? std::clamp((-cosine - kFoldStart) / (1 - kFoldStart), 0.0, 1.0) : 0.0;
}

}  // namespace

void Simplifier::compute_quadrics() {
  // Constraint planes through border, seam and fold edges, perpendicular to their face, keep
  // those curves in place. A seam edge is one whose two faces use different wedges at an end;
  // a fold edge one whose faces nearly fold onto each other (fold_share). They are found
  // first and added after the faces' planes.
  struct Constraint {
    uint32_t a, b;
    Vec3d normal;
    double weight;
  };
  build_adjacency();
  // Per position a, the edges of its faces that leave it and those that come into it: an edge
  // a -> b is interior and no seam when exactly one face runs b -> a, with the same wedges
  // (it may still be a fold). Blocks of positions are searched in parallel and their finds
  // joined in block order.
  struct HalfEdge {
    uint32_t other, wedge_other, wedge_a, wedge_third;  // the far end, the wedges, the face's third corner
  };
  constexpr uint32_t block = 4096;
  const uint32_t position_count = static_cast<uint32_t>(positions_.size());
  std::vector<std::vector<Constraint>> found((position_count + block - 1) / block);
  tbb::parallel_for(uint32_t(0), uint32_t(found.size()), [&](uint32_t block_index) {
    std::vector<HalfEdge> leaving, coming;
    for (uint32_t a = block_index * block; a < std::min(position_count, (block_index + 1) * block); ++a) {
      leaving.clear(), coming.clear();
      for (uint32_t i = adjacency_offset_[a]; i < adjacency_offset_[a + 1]; ++i) {
        const Triangle& t = triangles_[adjacency_[i]];
        for (int k = 0; k < 3; ++k)
          if (wedge_position_[t[k]] == a) {
            const uint32_t next = t[(k + 1) % 3], previous = t[(k + 2) % 3];
            leaving.push_back({wedge_position_[next], next, t[k], previous});
            coming.push_back({wedge_position_[previous], previous, t[k], next});
          }
      }
      for (const HalfEdge& edge : leaving) {
        int others = 0;
        bool seam = false;
        uint32_t opposite_third = UINT32_MAX;
        for (const HalfEdge& back : coming)
          if (back.other == edge.other) {
            ++others;
            seam |= back.wedge_other != edge.wedge_other || back.wedge_a != edge.wedge_a;
            opposite_third = back.wedge_third;
          }
        const uint32_t b = edge.other;
        const Vec3d pa = position(a), pb = position(b), pc = current(edge.wedge_third);
        const Vec3d face_normal = (pb - pa).cross(pc - pa);
        // A border, a seam, or an edge with more faces than one each way.
        double weight = options_.border_weight;
        if (others == 1) {
          const double fold = kFoldWeight * fold_share(face_normal, (pa - pb).cross(current(opposite_third) - pb));
          weight = seam ? std::max(weight, fold) : fold;
          if (!(weight > 0)) continue;
        }
        const Vec3d normal = (pb - pa).cross(face_normal).normalized();
        if (!normal.allFinite()) continue;
        // Each side adds its own plane for a seam or a fold; a border has one side.
        // The plane passes through a and, being perpendicular to the edge's face, through b.
        found[block_index].push_back({a, b, normal, weight * (pb - pa).squaredNorm()});
      }
    }
  });
  LargeVector<Constraint> constraints;
  size_t total = 0;
  for (const auto& list : found) total += list.size();
  constraints.reserve(total);
  for (const auto& list : found) constraints.insert(constraints.end(), list.begin(), list.end());
  std::vector<std::vector<Constraint>>().swap(found);
  // Each position's constraints, in the order they were found.
  LargeVector<std::pair<uint32_t, uint32_t>> constraints_at;  // (position, constraint)
  for (uint32_t i = 0; i < constraints.size(); ++i)
    constraints_at.push_back({constraints[i].a, i}), constraints_at.push_back({constraints[i].b, i});
  std::sort(constraints_at.begin(), constraints_at.end());
  // Each position sums the planes of its faces in double precision, in face order, then its
  // constraints, and keeps the sum in single precision: no array of double quadrics.
  auto face_plane = [&](const Triangle& t, double& area) {
    const Vec3d p0 = current(t[0]), p1 = current(t[1]), p2 = current(t[2]);
    const Vec3d cross = (p1 - p0).cross(p2 - p0);
    area = 0.5 * cross.norm();
    return cross.normalized();
  };
  quadrics_.clear();
  quadrics_.reserve(positions_.size() + spare_positions_);
  quadrics_.resize(positions_.size());
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, static_cast<uint32_t>(positions_.size()), 4096),
                    [&](const tbb::blocked_range<uint32_t>& r) {
                      auto constraint = std::lower_bound(constraints_at.begin(), constraints_at.end(),
                                                         std::pair<uint32_t, uint32_t>{r.begin(), 0});
                      for (uint32_t p = r.begin(); p < r.end(); ++p) {
                        Quadric sum;
                        for (uint32_t i = adjacency_offset_[p]; i < adjacency_offset_[p + 1]; ++i) {
                          double area;
                          const Vec3d n = face_plane(triangles_[adjacency_[i]], area);
                          // The plane passes through every corner: offset 0 in p's frame.
                          if (area > 0) sum += Quadric::plane(n, 0.0, area);
                        }
                        for (; constraint != constraints_at.end() && constraint->first == p; ++constraint) {
                          const Constraint& c = constraints[constraint->second];
                          sum += Quadric::plane(c.normal, 0.0, c.weight);
                        }
                        quadrics_[p] = StoredQuadric(sum);
                      }
                    });
  LargeVector<Constraint>().swap(constraints);
  LargeVector<std::pair<uint32_t, uint32_t>>().swap(constraints_at);
  if (channels_.empty()) return;
  const size_t floats = AttributeQuadric::floats(channels_.size());
  attribute_quadrics_.reserve((wedge_position_.size() + spare_wedges_) * floats);
  attribute_quadrics_.assign(wedge_position_.size() * floats, 0.0f);
  attribute_weight_.reserve(wedge_position_.size() + spare_wedges_);
  attribute_weight_.assign(wedge_position_.size(), 0.0);
  for (const Triangle& t : triangles_) {
    double area;
    const Vec3d n = face_plane(t, area);
    if (!(area > 0)) continue;
    const Vec3d p0 = current(t[0]), p1 = current(t[1]), p2 = current(t[2]);
    // Gradient of each channel within the face: g.(p1-p0) = s1-s0, g.(p2-p0) = s2-s0, g.n = 0.
    Eigen::Matrix3d frame;
    frame.row(0) = p1 - p0;
    frame.row(1) = p2 - p0;
    frame.row(2) = n;
    const Eigen::Matrix3d inverse = frame.inverse();
    if (!inverse.allFinite()) continue;
    std::array<Vec3d, kMaxChannels> gradient;
    std::array<double, kMaxChannels> value_at_p0;
    for (size_t j = 0; j < channels_.size(); ++j) {
      const Channel& ch = channels_[j];
      // The working copy holds the input's values (no collapse yet), in the simplifier's numbering.
      const double s0 = ch.weight * ch.at(attributes_, t[0]), s1 = ch.weight * ch.at(attributes_, t[1]),
                   s2 = ch.weight * ch.at(attributes_, t[2]);
      gradient[j] = inverse * Vec3d(s1 - s0, s2 - s0, 0.0);
      value_at_p0[j] = s0;
    }
    for (uint32_t w : t) {
      AttributeQuadric q;
      q.load(attribute_quadric(w), channels_.size());
      const Vec3d from_reference = p0 - reference_point(w);
      // The face's field relative to the wedge's reference: s - r = g.(p - o) + d.
      for (size_t j = 0; j < channels_.size(); ++j)
        q.add_face(j, gradient[j], value_at_p0[j] - reference_value(j, w) - gradient[j].dot(from_reference), area);
      q.store(attribute_quadric(w), channels_.size());
    }
    for (uint32_t w : t) attribute_weight_[w] += area;
  }
}

void Simplifier::build_adjacency() {
  adjacency_offset_.assign(positions_.size() + 1, 0);
  for (size_t t = 0; t < triangles_.size(); ++t)
    if (triangle_alive_[t])
      for (uint32_t w : triangles_[t]) ++adjacency_offset_[wedge_position_[w] + 1];
  std::partial_sum(adjacency_offset_.begin(), adjacency_offset_.end(), adjacency_offset_.begin());
  // Its contents are all written below: an array too small goes before the new one comes.
  if (adjacency_offset_.back() > adjacency_.capacity()) LargeVector<uint32_t>().swap(adjacency_);
  adjacency_.resize(adjacency_offset_.back());
  // Each position's start is its fill cursor, which ends at the next position's start: the
  // starts then move up one slot, without a second array of cursors.
  for (size_t t = 0; t < triangles_.size(); ++t)
    if (triangle_alive_[t])
      for (uint32_t w : triangles_[t]) adjacency_[adjacency_offset_[wedge_position_[w]]++] = static_cast<uint32_t>(t);
  std::copy_backward(adjacency_offset_.begin(), adjacency_offset_.end() - 1, adjacency_offset_.end());
  adjacency_offset_[0] = 0;
}

// The neighbours of position a, sorted, each once per face at a that has it as a corner, with
// that face's slot in a's adjacency (a neighbour listed once is across a border edge, three
// times or more across a non-manifold one). With `higher_only`, only the neighbours above a
// (the edges listed from a). On an adjacency just built, where every face is live.
inline void Simplifier::sorted_ring(uint32_t a, std::vector<std::pair<uint32_t, uint32_t>>& ring,
                                    bool higher_only) const {
  ring.clear();
  const uint32_t begin = adjacency_offset_[a], end = adjacency_offset_[a + 1];
  for (uint32_t i = begin; i < end; ++i) {
    const Triangle& t = triangles_[adjacency_[i]];
    for (int k = 0; k < 3; ++k)
      if (wedge_position_[t[k]] == a) {
        for (uint32_t c : {wedge_position_[t[(k + 1) % 3]], wedge_position_[t[(k + 2) % 3]]})
          if (!higher_only || c > a) ring.push_back({c, i - begin});
      }
  }
  std::sort(ring.begin(), ring.end());
}

// On the first pass: `fixed` when an edge at a position has 3+ faces or its faces form more
// than one fan, `border` when an edge at it has one face. Once is enough: a collapse that
// passes the link condition and the pinch guard leaves every other position's class as it
// was, and the survivor takes the stricter class of the two (try_collapse).
void Simplifier::classify_positions() {
  const uint32_t n = static_cast<uint32_t>(positions_.size());
  for (PositionState& state : state_) state.kind = uint8_t(PositionKind::free);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n, 4096), [&](const tbb::blocked_range<uint32_t>& r) {
    std::vector<std::pair<uint32_t, uint32_t>> ring;
    std::vector<uint32_t> parent;
    for (uint32_t a = r.begin(); a < r.end(); ++a) {
      sorted_ring(a, ring);
      if (ring.empty()) continue;
      // Fans: triangles sharing an edge at `a` are joined (tiny union-find over the ring).
      parent.resize(adjacency_offset_[a + 1] - adjacency_offset_[a]);
      std::iota(parent.begin(), parent.end(), 0u);
      auto find = [&](uint32_t x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
      };
      bool fixed = false, border = false;
      for (size_t i = 0; i < ring.size();) {
        size_t j = i;
        while (j < ring.size() && ring[j].first == ring[i].first) ++j;
        if (j - i == 1) border = true;
        if (j - i > 2) fixed = true;
        if (j - i == 2) parent[find(ring[i].second)] = find(ring[i + 1].second);
        i = j;
      }
      size_t fans = 0;
      for (uint32_t i = 0; i < parent.size(); ++i) fans += find(i) == i;
      if (fans > 1 || (border && options_.lock_border)) fixed = true;
      state_[a].kind = uint8_t(fixed ? PositionKind::fixed : border ? PositionKind::border : PositionKind::free);
    }
  });
}

// Prices the edges listed from position a (to its higher neighbours), while its faces are at
// hand, into `found`: those that cost at most `keep_up_to`. Returns how many have a finite cost.
size_t Simplifier::price_edges_at(uint32_t a, const StarWindow& window,
                                  std::vector<std::pair<uint32_t, uint32_t>>& ring, std::vector<Candidate>& found,
                                  float keep_up_to) const {
  sorted_ring(a, ring, /*higher_only=*/true);
  const StarArea star_a = listing_star(window, a);
  // The far ends' data lie anywhere in memory: ask for all of it before pricing any.
  auto prefetch = [](const auto& item) {
    __builtin_prefetch(&item);
    __builtin_prefetch(reinterpret_cast<const char*>(&item) + sizeof(item) - 1);
  };
  for (size_t k = 0; k < ring.size(); ++k) {
    const uint32_t b = ring[k].first;
    if (k > 0 && b == ring[k - 1].first) continue;
    prefetch(quadrics_[b]), prefetch(positions_[b]), prefetch(face_count_[b]);
  }
  size_t finite = 0;
  for (size_t i = 0; i < ring.size();) {
    size_t j = i;
    while (j < ring.size() && ring[j].first == ring[i].first) ++j;
    const Edge e{a, ring[i].first, static_cast<uint8_t>(std::min<size_t>(j - i, 3))};
    std::array<uint32_t, 2> faces{UINT32_MAX, UINT32_MAX};
    for (size_t k = i; k < std::min(j, i + 2); ++k) faces[k - i] = adjacency_[adjacency_offset_[a] + ring[k].second];
    const float cost = price(e, faces, star_a, listing_star(window, e.b)).cost;
    if (std::isfinite(cost)) {
      ++finite;
      if (cost <= keep_up_to) found.push_back(Candidate::of(e, cost));
    }
    i = j;
  }
  return finite;
}

// The cost below which about `share` of the collapsible edges lie, from the edges of the
// first 64 positions of every `period` (in runs that keep the cache as the full listing does;
// a prime period, which no grid's row width lines up with a column). The period is the
// longest that still gives a sample of twice kMinSample edges from the positions left: a
// thirty-second more pricing on the dragon's first pass, an eighth on the bunny's, where
// 2039 would have left the sample too small and the pass keeping every edge. Infinite when
// even the densest sample is too small to tell.
float Simplifier::estimate_cost_quantile(double share) const {
  constexpr uint32_t run = 64;
  constexpr size_t kMinSample = 4096;
  size_t live_positions = 0;
  for (size_t p = 0; p < positions_.size(); ++p) live_positions += adjacency_offset_[p + 1] > adjacency_offset_[p];
  uint32_t period = 2039;
  // About three edges per position listed.
  for (uint32_t denser : {1021u, 509u, 251u, 127u})
    if (live_positions * run * 3 / period < 2 * kMinSample) period = denser;
  const uint32_t runs = static_cast<uint32_t>((positions_.size() + period - 1) / period);
  std::vector<std::vector<Candidate>> found(runs);
  tbb::parallel_for(uint32_t(0), runs, [&](uint32_t r) {
    std::vector<std::pair<uint32_t, uint32_t>> ring;
    const StarWindow none;
    const uint32_t end = static_cast<uint32_t>(std::min<size_t>(positions_.size(), r * period + run));
    for (uint32_t a = r * period; a < end; ++a)
      price_edges_at(a, none, ring, found[r], std::numeric_limits<float>::infinity());
  });
  std::vector<float> costs;
  for (const auto& list : found)
    for (const Candidate& candidate : list) costs.push_back(candidate.cost);
  if (costs.size() < kMinSample) return std::numeric_limits<float>::infinity();
  const size_t rank = std::min(costs.size() - 1, static_cast<size_t>(share * double(costs.size())));
  std::nth_element(costs.begin(), costs.begin() + rank, costs.end());
  return costs[rank];
}

// Lists every edge once, from its lower position, with its face count and its price, keeping
// those that may collapse at a cost of at most `keep_up_to`; returns how many may collapse.
// Blocks of positions are listed one after the other, their chunks in parallel, each chunk
// into a scratch list, and appended in chunk order: the same list for any thread count,
// without a second copy of it. The stars a block needs are summed first, in parallel: its
// own and those of the block's reach beyond it, where most edges from it end on a scan
// (the dragon's 99% within 8,192 positions, the bunny's 66% within 1,024). They slide on with
// the blocks, so each is summed once, and the window stays under 1 MB where a star per
// position would take 48 bytes per vertex at the run's peak.
size_t Simplifier::list_and_price_edges(float keep_up_to) {
  const uint32_t n = static_cast<uint32_t>(positions_.size());
  constexpr uint32_t chunk = 1024;
  // Smaller meshes get a smaller window: a thirty-second of the positions each for the block
  // and its reach, in whole chunks.
  const uint32_t chunks_per_block = std::clamp<uint32_t>(n / 32 / chunk, 1, 8);
  const uint32_t block = chunk * chunks_per_block, reach = block;
  const uint32_t chunks = (n + chunk - 1) / chunk;
  chunk_scratch_.resize(chunks_per_block);
  std::vector<size_t> finite(chunks_per_block);
  StarWindow& window = star_window_;
  window.first = 0;
  window.stars.clear();
  size_t collapsible = 0;
  // A surface has 3/2 edges per face, and a few more along borders: room for that much (or
  // for the share kept), more only where that was not enough. A list with less room, kept
  // from the pass before or cut in this one (run_pass lists every edge again when the cut
  // fell short), goes first: growing it would hold both blocks at once.
  const size_t edges = live_triangles_ * 3 / 2 + live_triangles_ / 64 + 1024;
  const size_t expected = std::isfinite(keep_up_to) ? size_t(double(edges) * (kept_share_ + 0.1)) : edges;
  candidates_.clear();
  if (candidates_.capacity() < expected) LargeVector<Candidate>().swap(candidates_);
  for (uint32_t first = 0; first < n; first += block) {
    // Slide the window to [first, first + block + reach), keeping the stars it already has.
    const uint32_t kept = window.stars.size() > block ? uint32_t(window.stars.size() - block) : 0;
    std::copy(window.stars.end() - kept, window.stars.end(), window.stars.begin());
    const uint32_t end = static_cast<uint32_t>(std::min<size_t>(n, size_t(first) + block + reach));
    window.first = first;
    window.stars.resize(end - first);
    tbb::parallel_for(tbb::blocked_range<uint32_t>(first + kept, end, chunk),
                      [&](const tbb::blocked_range<uint32_t>& r) {
                        for (uint32_t p = r.begin(); p < r.end(); ++p) window.stars[p - first] = star_of(p);
                      });
    const uint32_t first_chunk = first / chunk, last_chunk = std::min(chunks, first_chunk + chunks_per_block);
    tbb::parallel_for(first_chunk, last_chunk, [&](uint32_t c) {
      std::vector<std::pair<uint32_t, uint32_t>> ring;
      std::vector<Candidate>& found = chunk_scratch_[c - first_chunk];
      found.clear();
      finite[c - first_chunk] = 0;
      for (uint32_t a = c * chunk; a < std::min(n, (c + 1) * chunk); ++a)
        finite[c - first_chunk] += price_edges_at(a, window, ring, found, keep_up_to);
    });
    size_t listed = candidates_.size();
    for (uint32_t c = first_chunk; c < last_chunk; ++c)
      listed += chunk_scratch_[c - first_chunk].size(), collapsible += finite[c - first_chunk];
    if (listed > candidates_.capacity()) candidates_.reserve(std::max(listed + listed / 4, expected));
    for (uint32_t c = first_chunk; c < last_chunk; ++c)
      candidates_.insert(candidates_.end(), chunk_scratch_[c - first_chunk].begin(),
                         chunk_scratch_[c - first_chunk].end());
  }
  return collapsible;
}

// Which ends of an edge may move: free positions anywhere, border ones only along a border;
// and where a seam passes, only along it: where the two faces on the edge hold different
// wedges of it. Those two pair with the other end's (try_collapse). A seam corner, where three
// or more UV charts or normal seams meet, has wedges that no face on the edge pairs: they go
// to the position that stays, keeping their values.
// `faces` are the live triangles on the edge, as price takes them.
inline std::pair<bool, bool> Simplifier::movable_ends(const Edge& e, const std::array<uint32_t, 2>& faces) const {
  auto movable = [&](uint32_t p) {
    if (kind(p) != PositionKind::free && !(kind(p) == PositionKind::border && e.faces == 1)) return false;
    if (!state_[p].on_seam) return true;
    if (state_[p].seam_corner && options_.lock_seam_corners) return false;
    return faces[1] != UINT32_MAX && wedge_of(faces[0], p) != wedge_of(faces[1], p);
  };
  return {movable(e.a), movable(e.b)};
}

inline Vec3d SweptVolume::placement(const Vec3d& a, const Vec3d& b) const {
  constexpr double kVolumeWeight = 1e-1, kShapeWeight = 1e-5;
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
  Vec3d r = Vec3d::Zero();
  const double n2 = normal_sum.squaredNorm(), trace = hessian.trace();
  if (n2 > 0) m += normal_sum * normal_sum.transpose() / n2, r += normal_sum * (offset_sum / n2);
  if (trace > 0) m += kVolumeWeight / trace * hessian, r += kVolumeWeight / trace * linear;
  if (neighbours > 0) m += kShapeWeight * Eigen::Matrix3d::Identity(), r += kShapeWeight / neighbours * neighbour_sum;
  const Vec3d v = solve_symmetric(m, r);
  const Vec3d middle = 0.5 * (a + b);
  return v.allFinite() && (v - middle).squaredNorm() <= (b - a).squaredNorm() ? v : middle;
}

// The weights of the quadric distance and of the ends' move off the surface in a cost (see price).
constexpr double kDistanceWeight = 4.0, kHeightWeight = 1.0;

// Where the merged vertex goes and what it costs. A border position may only slide along a
// border edge, so an interior edge with one border end keeps that end in place.
// `faces` are the live triangles on the edge when it has at most two (UINT32_MAX for none).
Placement Simplifier::price(const Edge& e, const std::array<uint32_t, 2>& faces, const StarArea& star_a,
                            const StarArea& star_b) const {
  Placement c{Vec3d::Zero(), std::numeric_limits<float>::infinity()};
  const bool border_edge = e.faces == 1;
  if (e.faces > 2) return c;
  const auto [a_moves, b_moves] = movable_ends(e, faces);
  if (!a_moves && !b_moves) return c;
  // An interior edge joining two border positions would pinch the surface.
  if (!border_edge && kind(e.a) != PositionKind::free && kind(e.b) != PositionKind::free) return c;
  const Vec3d pa = position(e.a);
  const Vec3d pb = position(e.b);
  const Quadric q = quadrics_[e.a].expand() + quadric_at(e.b, pa);   // centred on a
  const SweptVolume swept = swept_volume(e, faces, star_a, star_b);  // centred on a
  Vec3d point;
  if (a_moves && b_moves) {
    // On borders and seams the constraint planes of the quadric hold those curves in place.
    point = pa + (border_edge || state_[e.a].on_seam || state_[e.b].on_seam ? optimal_point(q, Vec3d::Zero(), pb - pa)
                                                                            : swept.placement(Vec3d::Zero(), pb - pa));
  } else {
    point = a_moves ? pb : pa;
  }
  const double distance = quadric_distance(q, point - pa);
  if (!(distance <= max_error_internal_)) return c;
  c.point = point;
  // The order is Lindstrom & Turk's: the swept volume, plus the swept border area times the
  // edge length, so that both are volumes; as a length (its cube root), plus the quadric
  // distance to the original, which the memoryless volume alone lets drift at thin features.
  // On the scans at 10% and 1%, ordering by the volume gives a 25% lower RMS distance than
  // ordering by the quadric (GH97); the distance term (weight 4) lowers the Hausdorff maximum
  // by 15-30% at the cost of about 1% of RMS.
  double cost = swept.squared_volume(point - pa);
  if (border_edge) cost += (pb - pa).squaredNorm() * std::pow(swept_border_area(e, point), 2);
  if (!channels_.empty()) {
    // Wedge pairs of the faces on the edge; each merged pair leaves an attribute error, a
    // distance in the units the weights set, which the faces' area turns into a volume.
    double squared = 0;
    for (uint32_t face : faces) {
      if (face == UINT32_MAX) continue;
      const Triangle& t = triangles_[face];
      int ka = -1, kb = -1;
      for (int k = 0; k < 3; ++k) {
        if (wedge_position_[t[k]] == e.a) ka = k;
        if (wedge_position_[t[k]] == e.b) kb = k;
      }
      const uint32_t wa = t[ka], wb = t[kb];
      const double w = attribute_weight_[wa] + attribute_weight_[wb];
      if (!(w > 0)) continue;
      squared += merged_attributes(wa, wb, point - reference_point(wa), point - reference_point(wb)) / w;
    }
    for (uint32_t p : {e.a, e.b})
      if (state_[p].seam_corner && (p == e.a ? a_moves : b_moves)) squared += unpaired_wedge_error(p, faces, point);
    cost += swept.area * swept.area * squared;
  }
  // How far the collapse moves the edge's ends off the surface, along the merged faces' mean
  // normal: the quadric sees almost nothing of a spike or a fin's tip flattened, as the
  // planes of its faces run nearly along its axis, and the volume is small where it is thin.
  // On the laser scans at 10% and 1% (each target also 3% above and below) this term lowers
  // the Hausdorff maximum by 11% on average for the same RMS (the dragon at 10% and the
  // horse at 10% by about a third); 0.75 or 1.5 times the weight lowers it less. Where the
  // faces nearly close around the edge their mean normal is rounding noise, and left out.
  const double normal_length = swept.normal_sum.norm();
  double height = 0;
  if (normal_length * normal_length > 1e-6 * swept.hessian.trace()) {
    const Vec3d unit_normal = swept.normal_sum / normal_length;
    height = std::max(std::abs(unit_normal.dot(point - pa)), std::abs(unit_normal.dot(point - pb)));
  }
  c.cost = static_cast<float>(cube_root(std::sqrt(cost)) + kDistanceWeight * distance + kHeightWeight * height);
  return c;
}

inline double Simplifier::merged_attributes(uint32_t wa, uint32_t wb, const Vec3d& at_a, const Vec3d& at_b,
                                            double* values) const {
  const float *qa = attribute_quadric(wa), *qb = attribute_quadric(wb);
  const double area_a = attribute_weight_[wa], area_b = attribute_weight_[wb];
  const double inverse_area = 1.0 / (area_a + area_b);
  double error = attribute_squares(qa, at_a) + attribute_squares(qb, at_b);
  for (size_t j = 0; j < channels_.size(); ++j) {
    const double ra = reference_value(j, wa), rb = reference_value(j, wb);
    const double sum_a = attribute_sum(qa, j, at_a), sum_b = attribute_sum(qb, j, at_b);
    const double value = (sum_a + ra * area_a + sum_b + rb * area_b) * inverse_area;
    const double sa = value - ra, sb = value - rb;
    error += area_a * sa * sa - 2 * sa * sum_a + area_b * sb * sb - 2 * sb * sum_b;
    if (values) values[j] = value;
  }
  return std::max(0.0, error);
}

// The attribute error of the wedges of seam corner p that the faces on an edge do not pair,
// when p moves to v (see movable_ends): they keep their values, so that their charts' faces
// stretch their texture over the new corner rather than reach outside the chart for it.
double Simplifier::unpaired_wedge_error(uint32_t p, const std::array<uint32_t, 2>& faces, const Vec3d& v) const {
  auto wedge_at = [&](uint32_t face) { return face == UINT32_MAX ? UINT32_MAX : wedge_of(face, p); };
  const std::array<uint32_t, 2> paired{wedge_at(faces[0]), wedge_at(faces[1])};
  // Each wedge once, at its first live face (no list: price runs in parallel, many times).
  double squared = 0;
  for (uint32_t i = adjacency_offset_[p]; i < adjacency_offset_[p + 1]; ++i) {
    if (!triangle_alive_[adjacency_[i]]) continue;
    const uint32_t w = wedge_at(adjacency_[i]);
    if (w == UINT32_MAX || w == paired[0] || w == paired[1]) continue;
    bool seen = false;
    for (uint32_t j = adjacency_offset_[p]; j < i && !seen; ++j)
      seen = triangle_alive_[adjacency_[j]] && wedge_at(adjacency_[j]) == w;
    const double weight = attribute_weight_[w];
    if (seen || !(weight > 0)) continue;
    const Vec3d at_w = v - reference_point(w);
    const float* q = attribute_quadric(w);
    double error = attribute_squares(q, at_w);
    for (size_t j = 0; j < channels_.size(); ++j) {
      const double value = channels_[j].weight * channels_[j].at(attributes_, w) - reference_value(j, w);
      error += weight * value * value - 2 * value * attribute_sum(q, j, at_w);
    }
    squared += std::max(0.0, error) / weight;
  }
  return squared;
}

// The faces around a and b, as Lindstrom & Turk see them: moving a (or b) to v sweeps, for
// each of its faces (x0 = a, x1, x2), the tetrahedron (v, x0, x1, x2) of signed volume
// n.(v - x0) / 6 with n = (x1 - x0) x (x2 - x0). Assembled from the two stars in a frame
// centred on a; the faces on the edge belong to both stars and count once, on a's side.
inline SweptVolume Simplifier::swept_volume(const Edge& e, const std::array<uint32_t, 2>& faces, const StarArea& a,
                                            const StarArea& b) const {
  const Star &sa = a.star, &sb = b.star;
  Vec3d normal_b(sb.normal[0], sb.normal[1], sb.normal[2]);
  Eigen::Matrix3d hessian_b;
  hessian_b << sb.hessian[0], sb.hessian[1], sb.hessian[2], sb.hessian[1], sb.hessian[3], sb.hessian[4], sb.hessian[2],
      sb.hessian[4], sb.hessian[5];
  Vec3d neighbour_b(sb.neighbour[0], sb.neighbour[1], sb.neighbour[2]);
  double area_b = b.area, corners_b = 2.0 * face_count_[e.b];
  const Vec3d pa = position(e.a);
  const Vec3d pb = position(e.b);
  int shared = 0;
  for (uint32_t t : faces) {
    if (t == UINT32_MAX) continue;
    const Triangle& tri = triangles_[t];
    const Vec3d x0 = current(tri[0]), x1 = current(tri[1]), x2 = current(tri[2]);
    const Vec3d n = (x1 - x0).cross(x2 - x0);
    normal_b -= n;
    hessian_b -= n * n.transpose();
    if (!channels_.empty()) area_b -= 0.5 * n.norm();
    neighbour_b -= x0 + x1 + x2 - 3 * pb;  // its corners other than b, relative to b
    corners_b -= 2;
    ++shared;
  }
  const Vec3d delta = pb - pa;
  SweptVolume s;
  s.normal_sum = Vec3d(sa.normal[0], sa.normal[1], sa.normal[2]) + normal_b;
  s.offset_sum = normal_b.dot(delta);
  s.hessian << sa.hessian[0], sa.hessian[1], sa.hessian[2], sa.hessian[1], sa.hessian[3], sa.hessian[4], sa.hessian[2],
      sa.hessian[4], sa.hessian[5];
  s.hessian += hessian_b;
  s.linear = hessian_b * delta;
  s.constant = delta.dot(hessian_b * delta);
  s.area = a.area + area_b;
  // Neighbours other than a and b: a's star counts b once per shared face.
  s.neighbour_sum =
      Vec3d(sa.neighbour[0], sa.neighbour[1], sa.neighbour[2]) - shared * delta + neighbour_b + corners_b * delta;
  s.neighbours = 2.0 * face_count_[e.a] - shared + corners_b;
  return s;
}

// Position p's star from its live faces.
Simplifier::StarArea Simplifier::star_of(uint32_t p) const {
  Star star;
  float area = 0;
  const Vec3d origin = position(p);
  for (uint32_t i = adjacency_offset_[p]; i < adjacency_offset_[p + 1]; ++i) {
    if (!triangle_alive_[adjacency_[i]]) continue;
    const Triangle& t = triangles_[adjacency_[i]];
    const Vec3d x0 = current(t[0]) - origin, x1 = current(t[1]) - origin, x2 = current(t[2]) - origin;
    const Vec3d n = (x1 - x0).cross(x2 - x0);
    const double h[6] = {n.x() * n.x(), n.x() * n.y(), n.x() * n.z(), n.y() * n.y(), n.y() * n.z(), n.z() * n.z()};
    for (int k = 0; k < 3; ++k) star.normal[k] += float(n[k]);
    for (int k = 0; k < 6; ++k) star.hessian[k] += float(h[k]);
    const Vec3d others = x0 + x1 + x2;  // the corner at p is the origin
    for (int k = 0; k < 3; ++k) star.neighbour[k] += float(others[k]);
    if (!channels_.empty()) area += float(0.5 * n.norm());
  }
  return {star, area};
}

// The seam flags of the positions that had them (a position that gains wedges gets its flags
// from try_collapse), from their faces' wedges, on an adjacency just built (every face in it
// live).
void Simplifier::recount_seams() {
  for (uint32_t p = 0; p < positions_.size(); ++p)
    if (state_[p].on_seam)
      set_seam_flags(p, distinct_wedges(p, adjacency_.begin() + adjacency_offset_[p],
                                        adjacency_.begin() + adjacency_offset_[p + 1]));
}

void Simplifier::reset_pass_marks() {
  for (PositionState& state : state_) state.faces_changed = 0;
}

// Area swept by the border edges at a and b (and by the edge itself) when they move to v.
double Simplifier::swept_border_area(const Edge& e, const Vec3d& v) const {
  double squared = 0;
  for (uint32_t p : {e.a, e.b}) {
    for (uint32_t i = adjacency_offset_[p]; i < adjacency_offset_[p + 1]; ++i) {
      if (!triangle_alive_[adjacency_[i]]) continue;
      const Triangle& t = triangles_[adjacency_[i]];
      for (int k = 0; k < 3; ++k) {
        const uint32_t from = wedge_position_[t[k]], to = wedge_position_[t[(k + 1) % 3]];
        if (from != p && to != p) continue;
        // A border edge has no face running the other way.
        bool opposite = false;
        for (uint32_t j = adjacency_offset_[p]; j < adjacency_offset_[p + 1] && !opposite; ++j) {
          if (!triangle_alive_[adjacency_[j]]) continue;
          const Triangle& u = triangles_[adjacency_[j]];
          for (int m = 0; m < 3; ++m)
            opposite |= wedge_position_[u[m]] == to && wedge_position_[u[(m + 1) % 3]] == from;
        }
        if (opposite || (p == e.b && (from == e.a || to == e.a))) continue;  // the edge itself once
        squared += 0.25 * (position(from) - v).cross(position(to) - v).squaredNorm();
      }
    }
  }
  return std::sqrt(squared);
}

// The most neighbours a collapse may leave the merged position (see try_collapse).
constexpr size_t kMaxValence = 24;

// Collapses e unless its cost, priced again, exceeds cost_limit or a check fails (kept). Given
// a block, it leaves the collapse for later (reaches_out), before changing anything, where
// the other end, a seam corner, or a corner of the ends' faces lies outside the block.
Simplifier::Outcome Simplifier::try_collapse(const Edge& e, float cost_limit, CollapseTally& tally, uint32_t block) {
  const uint32_t a = e.a, b = e.b;
  // Within a block, nothing outside it is read before it is known to be inside (another
  // block's collapses may be changing it), and a seam corner's collapse, which may copy the
  // wedges' positions (own_wedge_positions), waits for those in order.
  if (block != kAnyBlock && (block_of(b) != block || state_[a].seam_corner || state_[b].seam_corner))
    return Outcome::reaches_out;
  auto triangles_of = [&](uint32_t p) {
    return std::pair(adjacency_.begin() + adjacency_offset_[p], adjacency_.begin() + adjacency_offset_[p + 1]);
  };

  // Wedge pairing: every face on the edge pairs its wedge at a with its wedge at b. A moving
  // position's wedges must all be paired, consistently, or a seam through it would be dragged;
  // all but a seam corner's, whose others keep their values (see movable_ends).
  auto& pairs = tally.pairs;  // (wedge at a, wedge at b)
  auto& a_wedges = tally.a_wedges;
  auto& b_wedges = tally.b_wedges;
  auto& neighbours_a = tally.neighbours_a;
  auto& neighbours_b = tally.neighbours_b;
  auto& common = tally.common;
  for (auto* list : {&a_wedges, &b_wedges, &neighbours_a, &neighbours_b, &common}) list->clear();
  pairs.clear();
  size_t shared_faces = 0;
  std::array<uint32_t, 2> faces{UINT32_MAX, UINT32_MAX};  // on the edge
  // Neighbours listed once each, through marks: a's, b's, and both's (the common ones).
  // Every marked position is on one of the two lists: they are cleared on the way out, by
  // whichever return, so that no stamp is ever needed.
  constexpr uint8_t of_a = 1, of_b = 2, of_both = 3;
  struct ClearMarks {
    LargeVector<PositionState>& state;
    const std::vector<uint32_t>&a, &b;
    ~ClearMarks() {
      for (uint32_t c : a) state[c].mark = 0;
      for (uint32_t c : b) state[c].mark = 0;
    }
  } clear_marks{state_, neighbours_a, neighbours_b};
  auto add_neighbour = [&](uint32_t c, bool side_a) {
    PositionState& state = state_[c];
    if (side_a) {
      if (state.mark != of_a) state.mark = of_a, neighbours_a.push_back(c);
    } else if (state.mark == of_a) {
      state.mark = of_both, neighbours_b.push_back(c), common.push_back(c);
    } else if (state.mark != of_b && state.mark != of_both) {
      state.mark = of_b, neighbours_b.push_back(c);
    }
  };
  for (uint32_t p : {a, b}) {
    auto [first, last] = triangles_of(p);
    for (auto it = first; it != last; ++it) {
      if (!triangle_alive_[*it]) continue;
      const Triangle& t = triangles_[*it];
      int ka = -1, kb = -1;
      for (int k = 0; k < 3; ++k) {
        if (block != kAnyBlock && block_of(wedge_position_[t[k]]) != block) return Outcome::reaches_out;
        if (wedge_position_[t[k]] == a) ka = k;
        if (wedge_position_[t[k]] == b) kb = k;
      }
      if (p == a) {
        if (ka < 0) continue;  // stale entry
        a_wedges.push_back(t[ka]);
        for (int k = 0; k < 3; ++k)
          if (k != ka) add_neighbour(wedge_position_[t[k]], true);
        if (kb >= 0) {
          pairs.push_back({t[ka], t[kb]});
          if (shared_faces < 2) faces[shared_faces] = *it;
          ++shared_faces;
        }
      } else {
        if (kb < 0) continue;
        b_wedges.push_back(t[kb]);
        for (int k = 0; k < 3; ++k)
          if (k != kb) add_neighbour(wedge_position_[t[k]], false);
      }
    }
  }
  if (shared_faces == 0 || shared_faces != e.faces) return Outcome::kept;
  for (auto* list : {&a_wedges, &b_wedges}) {
    std::sort(list->begin(), list->end());
    list->erase(std::unique(list->begin(), list->end()), list->end());
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  const auto [a_moves, b_moves] = movable_ends(e, faces);
  if (!a_moves && !b_moves) return Outcome::kept;
  auto all_paired = [&](const std::vector<uint32_t>& wedges, bool side_a) {
    for (uint32_t w : wedges) {
      bool found = false;
      for (const auto& pr : pairs) found |= (side_a ? pr.first : pr.second) == w;
      if (!found) return false;
    }
    return true;
  };
  // A moving position's wedges must all be paired, but for a seam corner's: the position that
  // stays takes the wedges the edge does not pair, which keep their values.
  const bool a_unpaired = !all_paired(a_wedges, true), b_unpaired = !all_paired(b_wedges, false);
  if (a_moves && a_unpaired && !state_[a].seam_corner) return Outcome::kept;
  if (b_moves && b_unpaired && !state_[b].seam_corner) return Outcome::kept;
  // The position that goes is a, unless a has wedges that b's do not all pair with and b has
  // none (a seam corner, say): then b goes into a, which keeps them all. Where both have
  // such wedges, a's go to b.
  const bool into_a = a_unpaired && !b_unpaired;
  const uint32_t from = into_a ? b : a, to = into_a ? a : b;
  if (into_a)
    for (auto& [wa, wb] : pairs) std::swap(wa, wb);
  // The pairs must match wedges one to one: two wedges of `from` merging into one of `to`
  // would close a seam that ends at `from`, and one wedge of `from` split in two at `to` would
  // take one chart's attributes into another.
  for (size_t i = 0; i < pairs.size(); ++i)
    for (size_t j = i + 1; j < pairs.size(); ++j)
      if (pairs[i].first == pairs[j].first || pairs[i].second == pairs[j].second) return Outcome::kept;

  // Link condition: a and b may share only the neighbours opposite the edge, one per face.
  if (common.size() != shared_faces) {
    // One more common neighbour c: the edges a-b, b-c and c-a make a loop that no face
    // closes, which may go round a handle or pinch a tip off (see resolve_blocked_loops).
    if (options_.allow_topology_change && shared_faces == 2 && common.size() == 3)
      for (uint32_t c : common) {
        bool opposite = false;
        for (uint32_t f : faces)
          for (uint32_t w : triangles_[f]) opposite |= wedge_position_[w] == c;
        if (!opposite) tally.handle_loops.push_back({a, b, c});
      }
    return Outcome::kept;
  }
  // Merging an interior position into a border one must not join the border to itself
  // through the interior: that would pinch the surface at the border.
  const uint32_t moving = a_moves && !b_moves ? a : b_moves && !a_moves ? b : UINT32_MAX;
  if (moving != UINT32_MAX && kind(moving == a ? b : a) != PositionKind::free)
    for (uint32_t c : moving == a ? neighbours_a : neighbours_b)
      if (c != a && c != b && kind(c) != PositionKind::free && state_[c].mark != of_both) return Outcome::kept;
  // Valence cap: a position that cannot move (a non-manifold spot) would otherwise swallow
  // its neighbours pass after pass and become a hub of slivers.
  if (neighbours_a.size() + neighbours_b.size() - common.size() - 2 > kMaxValence) return Outcome::kept;
  // A closed component must keep at least a tetrahedron.
  if (e.faces == 2 && neighbours_a.size() + neighbours_b.size() <= 6) return Outcome::kept;
  // No position may lose its last face: a lone triangle would vanish, or an ear's tip with
  // everything it stood for, at no cost (the collapse's error knows only a's and b's planes).
  // Collapsing an edge at the tip instead prices what it takes away.
  for (uint32_t c : common)
    if (face_count_[c] < 2) return Outcome::kept;

  // Priced again on the surface as the pass's earlier collapses have left it, after the
  // checks of topology, which cost less. Unless a collapse next to a or b has changed their
  // faces, the price is the listed one: no limit to check.
  const bool changed = state_[a].faces_changed || state_[b].faces_changed;
  const Placement placement = price(e, faces, star_of(a), star_of(b));
  if (!std::isfinite(placement.cost) || (changed && !(placement.cost <= cost_limit))) return Outcome::kept;
  // The merged position as it will be stored, in model units: an end that does not move keeps
  // its exact place, and the checks and the quadric see the point as stored.
  const Vec3f stored = !b_moves ? positions_[b] : !a_moves ? positions_[a] : to_model(placement.point);
  const Vec3d v = to_internal(stored);

  // Geometry: no face may flip, turn too far, or become a sliver.
  for (uint32_t p : {a, b}) {
    auto [first, last] = triangles_of(p);
    for (auto it = first; it != last; ++it) {
      if (!triangle_alive_[*it]) continue;
      const Triangle& t = triangles_[*it];
      Vec3d before[3], after[3];
      bool has_a = false, has_b = false;
      for (int k = 0; k < 3; ++k) {
        const uint32_t q = wedge_position_[t[k]];
        has_a |= q == a;
        has_b |= q == b;
        before[k] = position(q);
        after[k] = (q == a || q == b) ? v : before[k];
      }
      if ((has_a && has_b) || (!has_a && !has_b)) continue;  // removed, or stale entry
      const Vec3d n0 = (before[1] - before[0]).cross(before[2] - before[0]);
      const Vec3d n1 = (after[1] - after[0]).cross(after[2] - after[0]);
      const double l0 = n0.norm(), l1 = n1.norm();
      if (!turn_allowed(n0, l0, n1, l1, cos_normal_change_)) return Outcome::kept;
      const double q1 = triangle_quality(after[0], after[1], after[2], l1);
      if (q1 < options_.min_triangle_quality && q1 < 0.5 * triangle_quality(before[0], before[1], before[2], l0))
        return Outcome::kept;
    }
  }

  // Apply: each surviving wedge takes the attribute values its merged quadric prefers at v;
  // the wedges of `from` are replaced by those of `to` (pairs now run from -> to).
  for (const auto& [wa, wb] : pairs) {
    if (channels_.empty()) break;
    const double w = attribute_weight_[wa] + attribute_weight_[wb];
    const Vec3d origin_a = reference_point(wa), origin_b = reference_point(wb);
    std::array<double, kMaxChannels> values;
    if (w > 0) merged_attributes(wa, wb, v - origin_a, v - origin_b, values.data());
    std::array<double, kMaxChannels> value_delta;
    for (size_t j = 0; j < channels_.size(); ++j) {
      // The optimum, kept within the input's range of the channel: where the linear fields
      // extrapolate, a UV must not leave [0, 1] when the input's all lie inside, nor a colour
      // its range.
      if (w > 0 && channels_[j].weight > 0) {
        const float value = static_cast<float>(values[j] / channels_[j].weight);
        channels_[j].at(attributes_, wb) = std::clamp(value, channels_[j].low, channels_[j].high);
      }
      value_delta[j] = reference_value(j, wb) - reference_value(j, wa);
    }
    // The merged quadric, relative to wb's reference.
    AttributeQuadric merged, from_a;
    merged.load(attribute_quadric(wb), channels_.size());
    from_a.load(attribute_quadric(wa), channels_.size());
    from_a.reframe(attribute_weight_[wa], origin_b - origin_a, value_delta.data(), channels_.size());
    merged.add(from_a, channels_.size());
    merged.store(attribute_quadric(wb), channels_.size());
    attribute_weight_[wb] = w;
    if (attributes_.has_normals() && attributes_.normals[wb].norm() > 0) attributes_.normals[wb].normalize();
  }
  // The faces of `from` take the wedges of `to` its own are paired with; the others, a seam
  // corner's, become wedges of `to` (only a's can be left: into_a means b has none).
  const bool from_unpaired = !into_a && a_unpaired;
  auto [first, last] = triangles_of(from);
  for (auto it = first; it != last; ++it) {
    if (!triangle_alive_[*it]) continue;
    Triangle& tri = triangles_[*it];
    bool on_edge = false;
    for (uint32_t w : tri) on_edge |= wedge_position_[w] == to;
    if (on_edge) {
      triangle_alive_[*it] = 0;
      ++tally.removed_triangles;
      for (uint32_t w : tri) --face_count_[wedge_position_[w]];
      continue;
    }
    for (uint32_t& w : tri)
      if (wedge_position_[w] == from)
        for (const auto& pr : pairs)
          if (pr.first == w) {
            w = pr.second;
            break;
          }
    --face_count_[from], ++face_count_[to];
  }
  if (from_unpaired) {
    for (uint32_t w : a_wedges)
      if (std::none_of(pairs.begin(), pairs.end(), [&](const auto& pr) { return pr.first == w; }))
        own_wedge_positions()[w] = to;
    state_[to].on_seam = state_[to].seam_corner = 1;
  }
  for (uint32_t c : neighbours_a) state_[c].faces_changed = 1;
  for (uint32_t c : neighbours_b) state_[c].faces_changed = 1;
  const Quadric merged = quadric_at(a, v) + quadric_at(b, v);  // centred on v
  quadrics_[to] = StoredQuadric(merged);
  positions_[to] = stored;
  position_forward_[from] = to;
  // The seam flags of `to` stand: its wedges are those it had, plus those of `from` that no face
  // paired (flagged above), less any whose last faces were on the edge.
  state_[to].kind = uint8_t(std::max(kind(a), kind(b)));
  tally.collapse_error = std::max(tally.collapse_error, quadric_distance(merged, Vec3d::Zero()));
  ++tally.collapses;
  return Outcome::collapsed;
}

void Simplifier::add_up(CollapseTally& tally) {
  live_triangles_ -= tally.removed_triangles;
  collapses_ += tally.collapses;
  collapse_error_ = std::max(collapse_error_, tally.collapse_error);
  reached_error_ = std::max(reached_error_, collapse_error_);
  handle_loops_.insert(handle_loops_.end(), tally.handle_loops.begin(), tally.handle_loops.end());
  tally.removed_triangles = tally.collapses = 0;
  tally.collapse_error = 0;
  tally.handle_loops.clear();
}

// Patches of nearby positions whose collapses may run in parallel (collapse_in_blocks): a
// collapse reads and writes only its two ends, their faces and those faces' corners
// (try_collapse), so that collapses within different patches never meet. The patches are cut
// from the positions in the Morton order of a 32^3 grid over the internal frame, at cell
// boundaries, into at most 128 of about equal size and of about 32,768 positions or more: on
// the dragon 13 patches, with 7% of the collapses reaching past theirs (with 8,192, 53 patches
// and 14%). Only the labels matter for correctness; that the patches are compact only makes
// fewer collapses reach out. The same patches for any thread count. A mesh of fewer than
// 65,536 positions is one patch, whose batches collapse in order.
void Simplifier::assign_blocks() {
  constexpr uint32_t kMinBlock = 32768, kMaxBlocks = 128, kCellBits = 5;
  static_assert(kMaxBlocks <= 256, "position_block_ holds a byte per position");
  const size_t n = positions_.size();
  blocks_ = static_cast<uint32_t>(std::clamp<size_t>(n / kMinBlock, 1, kMaxBlocks));
  if (blocks_ == 1) return;       // block_of() is 0 for every position
  auto spread = [](uint32_t x) {  // the 5 bits of x to every third bit
    uint32_t y = 0;
    for (uint32_t k = 0; k < kCellBits; ++k) y |= ((x >> k) & 1u) << (3 * k);
    return y;
  };
  auto cell_of = [&](uint32_t p) {
    // The internal frame lies within [-0.5, 0.5] (a unit diagonal): each axis takes the cells
    // its extent covers.
    const Vec3d unit = position(p) + Vec3d::Constant(0.5);
    uint32_t code = 0;
    for (int k = 0; k < 3; ++k) {
      const double cell = unit[k] * (1u << kCellBits);
      code |= spread(cell >= 1 ? static_cast<uint32_t>(std::min(cell, double((1u << kCellBits) - 1))) : 0) << k;
    }
    return code;
  };
  std::vector<uint32_t> start(size_t(1) << (3 * kCellBits), 0);
  for (uint32_t p = 0; p < n; ++p) ++start[cell_of(p)];
  std::exclusive_scan(start.begin(), start.end(), start.begin(), 0u);
  position_block_.reserve(n + spare_positions_);
  position_block_.resize(n);
  for (uint32_t p = 0; p < n; ++p) position_block_[p] = static_cast<uint8_t>(uint64_t(start[cell_of(p)]) * blocks_ / n);
}

// How many collapses ahead in a batch their faces are fetched (2 and 4 measured the same).
constexpr size_t kPrefetchAhead = 4;

// The collapses wait on memory more than on arithmetic: their faces are fetched a few ahead.
void Simplifier::prefetch_faces(const Edge& e) const {
  for (uint32_t p : {e.a, e.b})
    for (uint32_t k = adjacency_offset_[p]; k < adjacency_offset_[p + 1]; ++k) {
      __builtin_prefetch(&triangles_[adjacency_[k]]);
      __builtin_prefetch(&triangle_alive_[adjacency_[k]]);
    }
}

// Collapses a batch (sorted by edge) block by block, the blocks in parallel, each in the
// batch's order; then, in the batch's order, those that reach past their block. A collapse
// within a block changes only faces whose corners all lie in it, so that the block's later
// collapses stay within it too, and each one finds the same surface for any thread count.
// The dragon at 10%: 9-11% less time on two threads, 3-4% more on one (the collapses that
// reach out are tried twice, and last, when their faces have left the cache).
void Simplifier::collapse_in_blocks(const LargeVector<uint32_t>& batch, float pass_limit) {
  const LargeVector<Candidate>& order = candidates_;
  // The batch's entries by block, in the batch's order (a counting sort).
  std::vector<uint32_t> start(blocks_ + 1, 0), by_block(batch.size());
  for (uint32_t index : batch) ++start[block_of(order[index].a) + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (uint32_t i = 0; i < batch.size(); ++i) by_block[fill[block_of(order[batch[i]].a)]++] = i;
  }
  std::vector<char> reaches_out(batch.size(), 0);
  if (block_tallies_.size() < blocks_) block_tallies_.resize(blocks_);
  auto collapse = [&](uint32_t i, CollapseTally& tally, uint32_t block) {
    const Edge e = order[batch[i]].edge();
    const Outcome outcome = try_collapse(e, std::max(pass_limit, order[batch[i]].cost), tally, block);
    if (outcome == Outcome::reaches_out)
      reaches_out[i] = 1;
    else
      state_[e.a].pass = state_[e.b].pass = outcome == Outcome::collapsed ? kCollapsed : kFree;
  };
  tbb::parallel_for(uint32_t(0), blocks_, [&](uint32_t block) {
    for (uint32_t k = start[block]; k < start[block + 1]; ++k) {
      if (k + kPrefetchAhead < start[block + 1]) prefetch_faces(order[batch[by_block[k + kPrefetchAhead]]].edge());
      collapse(by_block[k], block_tallies_[block], block);
    }
  });
  for (uint32_t block = 0; block < blocks_; ++block) add_up(block_tallies_[block]);
  std::vector<uint32_t> in_order;
  for (uint32_t i = 0; i < batch.size(); ++i)
    if (reaches_out[i]) in_order.push_back(i);
  for (size_t k = 0; k < in_order.size(); ++k) {
    if (k + kPrefetchAhead < in_order.size()) prefetch_faces(order[batch[in_order[k + kPrefetchAhead]]].edge());
    collapse(in_order[k], in_order_, kAnyBlock);
    add_up(in_order_);
  }
}

bool Simplifier::run_pass() {
  build_adjacency();
  if (passes_ == 0) classify_positions();
  if (options_.allow_topology_change) {
    if (resolve_blocked_loops(/*last_resort=*/false)) build_adjacency();
    if (fill_triangle_holes()) build_adjacency();
  }
  if (passes_ > 0) recount_seams();
  reset_pass_marks();
  face_count_.resize(positions_.size());
  for (size_t p = 0; p < positions_.size(); ++p) face_count_[p] = adjacency_offset_[p + 1] - adjacency_offset_[p];
  // Collapse the cheapest quarter of the list only, so that each pass stays close to the
  // greedy order a priority queue would follow (a half per pass costs 5-10% of RMS on the
  // scans, a tenth gains 1-3% and takes twice as long). The passes near the target decide
  // most of the output's error and are small: there a tenth (on the laser scans at 10% and
  // 1%, each target also 3% above and below: RMS 0.9% lower, Hausdorff 0.7% lower, 0.6% more
  // time; a twentieth, or a tenth from 3 or 4 times the target on, gain no more and take
  // 6-11% longer).
  // Near means at most twice the target's triangles and a quarter of the input's: a level
  // of a halving chain, or any run to more than a quarter of its input, keeps a quarter
  // throughout (a tenth would take about twice as long).
  const size_t target = options_.target_triangles;
  const bool near_target = target > 0 && live_triangles_ <= std::min(2 * target, input_.triangles.size() / 4);
  const double share = near_target ? kNearTargetShare : kPassShare;
  // Only the cheap end of the list is used: the edges dearer than the share and a margin (an
  // estimate from a sample) are counted but not kept, and all are kept again when the
  // estimate falls short of the share. The first pass's list is the largest structure of
  // the run.
  kept_share_ = share + kKeptMargin;
  const float estimate =
      keep_every_edge_ ? std::numeric_limits<float>::infinity() : estimate_cost_quantile(kept_share_);
  size_t collapsible = list_and_price_edges(estimate);
  if (collapsible == 0) return false;
  LargeVector<Candidate>& order = candidates_;
  const size_t last = static_cast<size_t>(double(collapsible - 1) * share);  // of the share
  if (order.size() <= last) collapsible = list_and_price_edges(std::numeric_limits<float>::infinity());
  auto cheaper = [](const Candidate& x, const Candidate& y) {
    return x.cost != y.cost ? x.cost < y.cost : x.a != y.a ? x.a < y.a : x.edge().b < y.edge().b;
  };
  // Only the front of the list is ever used: sort that, and more when a pass goes past it.
  std::nth_element(order.begin(), order.begin() + last, order.end(), cheaper);
  // In parallel: `cheaper` is a total order (no two entries are the same edge), so the order is one.
  tbb::parallel_sort(order.begin(), order.begin() + last + 1, cheaper);
  size_t sorted = last + 1;
  const float pass_limit = order[last].cost;
  for (PositionState& state : state_) state.pass = kFree;
  const size_t before = collapses_;
  // Cheap edges that fail their checks stay cheap: past the limit a pass goes on until it
  // has done a useful share of work, or the same blocked edges would end every pass.
  const size_t useful = collapsible / 32 + 1;
  LargeVector<uint32_t>& batch = batch_;
  LargeVector<uint32_t>& deferred = deferred_;
  LargeVector<uint32_t>& deferred_next = deferred_next_;
  deferred.clear();
  size_t next = 0;
  while (next < order.size() && !(target > 0 && live_triangles_ <= target)) {
    // Choose in cost order the edges whose ends no earlier choice of this pass holds, no
    // more than reach the target (a collapse removes one or two triangles), then collapse
    // them in edge order: it follows the input's vertex order, so neighbouring collapses
    // find each other's data in the cache, where cost order jumps across the whole mesh
    // (on a large mesh, edge order within each block, the blocks in parallel: see
    // collapse_in_blocks).
    const size_t needed = target > 0 ? (live_triangles_ - target + 1) / 2 : SIZE_MAX;
    batch.clear();
    // An edge passed over because a choice still pending held one of its ends comes back in
    // the next batch, before anything dearer: that choice may fail its checks. Without this
    // a failing choice blocks its neighbours for the pass, and at 1% of the triangles, where
    // many fail, a pass does half the work and the order drifts from the greedy one (dragon:
    // twice the passes, RMS 40% higher).
    auto choose = [&](uint32_t index) {
      const Edge e = order[index].edge();
      PositionState &state_a = state_[e.a], &state_b = state_[e.b];
      if (state_a.pass == kPending || state_b.pass == kPending) {
        if (state_a.pass != kCollapsed && state_b.pass != kCollapsed) deferred_next.push_back(index);
      } else if (state_a.pass == kFree && state_b.pass == kFree) {
        state_a.pass = state_b.pass = kPending;
        batch.push_back(index);
      }
    };
    deferred_next.clear();
    for (uint32_t index : deferred) {
      if (batch.size() < needed)
        choose(index);
      else
        deferred_next.push_back(index);
    }
    for (; next < order.size() && batch.size() < needed; ++next) {
      if (next == sorted) {
        const size_t end = std::min(order.size(), sorted + sorted / 4 + 1024);
        std::nth_element(order.begin() + sorted, order.begin() + (end - 1), order.end(), cheaper);
        tbb::parallel_sort(order.begin() + sorted, order.begin() + end, cheaper);
        sorted = end;
      }
      if (order[next].cost > pass_limit && collapses_ - before + batch.size() >= useful) break;
      choose(static_cast<uint32_t>(next));
    }
    std::swap(deferred, deferred_next);
    if (batch.empty()) break;
    std::sort(batch.begin(), batch.end(), [&](uint32_t x, uint32_t y) {
      return order[x].a != order[y].a ? order[x].a < order[y].a : order[x].edge().b < order[y].edge().b;
    });
    // Where the batch cannot reach the target (a collapse removes at most two triangles), its
    // blocks collapse in parallel; the last batch before the target goes in order, to stop there.
    if (blocks_ > 1 && (target == 0 || live_triangles_ > target + 2 * batch.size())) {
      collapse_in_blocks(batch, pass_limit);
      continue;
    }
    for (size_t i = 0; i < batch.size(); ++i) {
      const uint32_t index = batch[i];
      const Edge e = order[index].edge();
      if (target > 0 && live_triangles_ <= target) break;
      if (i + kPrefetchAhead < batch.size()) prefetch_faces(order[batch[i + kPrefetchAhead]].edge());
      // A collapse that the pass's earlier ones have made dearer than what the pass allows
      // waits for the next pass, which orders it anew (on the scans at 1% and 10%: RMS 1-2%
      // lower, and lower Hausdorff maxima in most cases).
      const bool collapsed = try_collapse(e, std::max(pass_limit, order[index].cost), in_order_) == Outcome::collapsed;
      add_up(in_order_);
      state_[e.a].pass = state_[e.b].pass = collapsed ? kCollapsed : kFree;
    }
  }
  // A cut list that ran out before the pass did a useful share of work leaves the dearer
  // edges untried: the cheap ones fail their checks (closed tetrahedra, say, which may not
  // collapse), and would crowd every cut list. From the next pass on, every edge is kept.
  const bool ran_out = order.size() < collapsible && next == order.size() && collapses_ - before < useful;
  if (ran_out) keep_every_edge_ = true;
  ++passes_;
  compact_triangles();
  return collapses_ > before || ran_out;
}

// Drops the dead triangles, for the next pass and for the output. The first time, the pass's
// edge list and adjacency go first: the memory they return to the system (LargeVector) makes
// room for the origins, and for the next pass's arrays, which would otherwise raise the run's
// peak above the first pass's (the dragon: by 8 bytes per vertex). Later passes keep the
// memory of the lists, which shrink from pass to pass: fresh memory costs a page fault per
// page, and zeroing it (list_and_price_edges replaces a list that has become too small).
void Simplifier::compact_triangles() {
  if (live_triangles_ == triangles_.size()) return;
  if (!lists_trimmed_) {
    LargeVector<Candidate>().swap(candidates_);
    LargeVector<uint32_t>().swap(adjacency_);
    lists_trimmed_ = true;
  }
  const bool identity = triangle_origin_.empty();
  const size_t identity_end = triangles_.size() - added_origin_.size();  // while identity
  if (identity) triangle_origin_.reserve(live_triangles_ + spare_triangles_);
  size_t kept = 0;
  for (size_t t = 0; t < triangles_.size(); ++t)
    if (triangle_alive_[t]) {
      triangles_[kept] = triangles_[t];
      if (identity)
        triangle_origin_.push_back(t < identity_end ? static_cast<uint32_t>(t) : added_origin_[t - identity_end]);
      else
        triangle_origin_[kept] = triangle_origin_[t];
      ++kept;
    }
  std::vector<uint32_t>().swap(added_origin_);
  triangles_.resize(kept);
  triangle_origin_.resize(kept);
  triangle_alive_.assign(kept, 1);
}

void Simplifier::list_triangle_origins() {
  if (!triangle_origin_.empty()) return;
  const size_t identity_end = triangles_.size() - added_origin_.size();
  triangle_origin_.reserve(triangles_.size() + spare_triangles_);
  triangle_origin_.resize(identity_end);
  std::iota(triangle_origin_.begin(), triangle_origin_.end(), 0u);
  triangle_origin_.insert(triangle_origin_.end(), added_origin_.begin(), added_origin_.end());
  std::vector<uint32_t>().swap(added_origin_);
}

SimplifyResult Simplifier::finish() {
  compact_triangles();  // components removed after the last pass
  list_triangle_origins();
  SimplifyResult result;
  Mesh& out = result.mesh;
  LargeVector<uint32_t> new_wedge(wedge_position_.size(), UINT32_MAX), new_position(positions_.size(), UINT32_MAX);
  for (const Triangle& t : triangles_)
    for (uint32_t w : t) {
      const uint32_t p = wedge_position_[w];
      if (new_position[p] == UINT32_MAX) {
        new_position[p] = static_cast<uint32_t>(out.positions.size());
        out.positions.push_back(positions_[p]);
      }
      if (new_wedge[w] == UINT32_MAX) {
        new_wedge[w] = static_cast<uint32_t>(out.wedge_position.size());
        out.wedge_position.push_back(new_position[p]);
        if (attributes_.has_normals()) out.normals.push_back(attributes_.normals[w]);
        for (int s = 0; s < 2; ++s)
          if (attributes_.has_uvs(s)) out.uvs[s].push_back(attributes_.uvs[s][w]);
        if (attributes_.has_colors()) out.colors.push_back(attributes_.colors[w]);
      }
    }
  for (const Triangle& t : triangles_) out.triangles.push_back({new_wedge[t[0]], new_wedge[t[1]], new_wedge[t[2]]});
  std::vector<uint8_t> wedges_at(out.positions.size(), 0);
  for (uint32_t p : out.wedge_position) wedges_at[p] = uint8_t(std::min(3, wedges_at[p] + 1));
  result.seam_corners = size_t(std::count(wedges_at.begin(), wedges_at.end(), uint8_t(3)));
  out.materials = input_.materials;
  if (!input_.triangle_material.empty())
    for (uint32_t origin : triangle_origin_) out.triangle_material.push_back(input_.triangle_material[origin]);
  result.triangle_origin.assign(triangle_origin_.begin(), triangle_origin_.end());
  // The input's positions only: where a handle was cut, its copy on the far side is no input's.
  result.position_map.resize(input_.positions.size());
  for (uint32_t i = 0; i < input_.positions.size(); ++i) {
    uint32_t q = i;
    while (position_forward_[q] != q) q = position_forward_[q];
    result.position_map[input_position_.empty() ? i : input_position_[i]] = new_position[q];
  }
  result.error = reached_error_ * scale_;
  result.relative_error = reached_error_;
  result.collapses = collapses_;
  result.target_triangles = options_.target_triangles;
  result.handles_cut = handles_cut_;
  result.tips_flattened = tips_flattened_;
  result.passes = passes_;
  return result;
}

SimplifyResult Simplifier::run() {
  prepare();
  compute_quadrics();
  if (options_.allow_topology_change && options_.target_triangles > 0) drop_components(Removal::debris);
  while (!(options_.target_triangles > 0 && live_triangles_ <= options_.target_triangles))
    if (!run_pass()) {
      // No collapse is left anywhere: the handles and tips that blocked the last pass's
      // collapses are cut, or go, the cheapest tips first, which lets collapses go on; then
      // components, whose removal never allows one elsewhere.
      if (options_.allow_topology_change && options_.target_triangles > 0 && !handle_loops_.empty()) {
        build_adjacency();
        if (resolve_blocked_loops(/*last_resort=*/true)) {
          ++passes_;
          continue;
        }
      }
      if (!options_.allow_topology_change || options_.target_triangles == 0 || !drop_components(Removal::until_target))
        break;
      ++passes_;
    }
  // The passes' lists go before the output is built: they would add to its peak memory.
  LargeVector<Candidate>().swap(candidates_);
  LargeVector<uint32_t>().swap(adjacency_);
  std::vector<StarArea>().swap(star_window_.stars);
  return finish();
}

}  // namespace simplifier

SimplifyResult simplify(const Mesh& mesh, const SimplifyOptions& options) {
  if (!(options.max_error >= 0)) throw UsageError("", "the error bound must be zero or positive");
  if (!(options.border_weight >= 0) || !std::isfinite(options.border_weight))
    throw UsageError("", "the border weight must be a finite non-negative number");
  if (!(options.max_normal_change_degrees > 0 && options.max_normal_change_degrees <= 180))
    throw UsageError("", "the normal-change limit must be in (0, 180] degrees");
  for (double w : {options.normal_weight, options.uv_weight, options.color_weight})
    if (!(w >= 0) || !std::isfinite(w)) throw UsageError("", "attribute weights must be finite and non-negative");
  if (!(options.min_triangle_quality >= 0 && options.min_triangle_quality < 1))
    throw UsageError("", "the triangle-quality limit must be in [0, 1)");
  if (!(options.fit_iterations >= 0 && options.fit_iterations <= 100))
    throw UsageError("", "the fit iterations must be in [0, 100]");
  if (mesh.positions.size() >= (size_t(1) << simplifier::kPositionBits))
    throw InputError("", fmt::format("{} positions: the simplifier takes fewer than {}", mesh.positions.size(),
                                     size_t(1) << simplifier::kPositionBits));
  if (mesh.triangles.size() >= UINT32_MAX || mesh.wedge_count() >= UINT32_MAX)
    throw InputError("", fmt::format("{} triangles and {} wedges: the simplifier takes fewer than 2^32 of each",
                                     mesh.triangles.size(), mesh.wedge_count()));
  SimplifyResult result = simplifier::Simplifier(mesh, options).run();
  if (options.fit_iterations > 0) SurfaceFitter(mesh).fit(result.mesh, options.lock_border, options.fit_iterations);
  return result;
}

}  // namespace meshlod
