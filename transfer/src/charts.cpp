// Chart atlas: the LOD is cut into charts of similar normals, each chart is flattened by least
// squares conformal maps (Lévy, Petitjean, Ray, Maillot 2002, through CGAL's
// Surface_mesh_parameterization), and the charts are packed into the square with gutters:
//  1. region growing: a chart starts at the lowest-numbered free triangle and takes first the
//     neighbour (across a manifold edge) closest in normal to the chart's mean normal, while
//     that stays within a cone (60°), the chart stays a topological disk, and no position on
//     its border gathers more than 0.9 of a turn of its triangles' angles (at a saddle of the
//     scan the chart could not lie flat without folding over itself);
//  2. flattening: a chart that is a topological disk goes through LSCM. One that comes out
//     folded (a triangle turned over, or a border that crosses itself) or stretched (a fifth
//     of its area at under half its mean texel density), that is not a disk, or that CGAL
//     refuses, is cut in two halves, grown from two triangles far apart, and each half is
//     grown and flattened again. What still fails after 12 cuts falls apart into
//     single-triangle charts, laid flat exactly;
//  3. packing: every chart scaled to its 3D area and turned to its smallest box, then packed
//     by its shape, largest first, at the lowest free spot (then the leftmost), straight or a
//     quarter turn round. Shapes, not boxes: small charts fill the bays of large ones. Each
//     chart is a mask of the cells of a grid of 4x4 texels (the block size of BC1-BC7; 8x8
//     at 2048², so that the work stays that of a 256 x 256 grid) that hold a texel centre
//     within 8 texels of its triangles (16 between two charts): beyond the baker's reach of
//     sqrt(2) texels, and wide enough that the mip levels down to a quarter of the size
//     average no other chart into a chart (mips.h measures it). Many small charts may not fit
//     with that much: then 4 texels, then 2. No compressed block holds baked texels of two
//     charts (the coral's many small charts gained most from that: BC5 p99 6.5° -> 5.1°).
//     Charts that fit only without the grid are packed without it. The texel density is the
//     largest found by stepping down from where the masks would fill 90% of the square, then
//     bisecting.
// Against seed-normal cones of 40° and boxes on a skyline (the atlas before), the charts cover
// 25% -> 35% of the square on the dragon's 1% LOD at 2048², 15% -> 19% on the armadillo's 10%
// LOD at 1024²: the 8-texel gutters round charts of some ten triangles take most of the rest.
#include "meshlod/transfer.h"

#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_parameterization/LSCM_parameterizer_3.h>
#include <CGAL/Surface_mesh_parameterization/parameterize.h>
#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <queue>

namespace meshlod {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using ChartMesh = CGAL::Surface_mesh<Kernel::Point_3>;
using VertexIndex = ChartMesh::Vertex_index;

// Packing attempts, best first: the gutter kept round a chart's triangles (texels), and the
// grid the charts' masks are placed on (texels; 4 is one compression block, 1 no grid).
struct Packing {
  float padding;
  int cell;
};
constexpr std::array<Packing, 4> packings = {{{8, 4}, {4, 4}, {2, 4}, {2, 1}}};

struct Chart {
  std::vector<uint32_t> triangles;
  std::vector<std::array<Vec2f, 3>> corner_uv;  // per triangle, in model units after scaling
  Vec2f min{0, 0}, max{0, 0};
};

// The signed area of a triangle in the UV plane (positive counter-clockwise).
double signed_uv_area(const std::array<Vec2f, 3>& c) {
  return 0.5 *
         (double(c[1].x() - c[0].x()) * (c[2].y() - c[0].y()) - double(c[1].y() - c[0].y()) * (c[2].x() - c[0].x()));
}

// Step 1: region growing. What it needs of the mesh is computed once: face normals, the
// neighbours across manifold edges, corner angles, faces per position.
class ChartGrower {
 public:
  explicit ChartGrower(const Mesh& mesh)
      : mesh_(mesh),
        area_normal_(mesh.triangles.size()),
        normal_(mesh.triangles.size()),
        neighbor_(mesh.triangles.size(), {UINT32_MAX, UINT32_MAX, UINT32_MAX}),
        corner_angle_(mesh.triangles.size()),
        mesh_faces_at_(mesh.positions.size(), 0),
        chart_faces_at_(mesh.positions.size(), 0),
        chart_angle_at_(mesh.positions.size(), 0),
        vertex_chart_(mesh.positions.size(), UINT32_MAX),
        chart_of_(mesh.triangles.size(), UINT32_MAX) {
    const uint32_t triangle_count = static_cast<uint32_t>(mesh.triangles.size());
    std::map<std::pair<uint32_t, uint32_t>, std::vector<uint32_t>> edge_faces;
    for (uint32_t t = 0; t < triangle_count; ++t) {
      area_normal_[t] = triangle_area_vector(mesh, t);
      normal_[t] = area_normal_[t].normalized();
      const Triangle p = mesh.position_triangle(t);
      for (int k = 0; k < 3; ++k) {
        edge_faces[std::minmax(p[k], p[(k + 1) % 3])].push_back(t);
        ++mesh_faces_at_[p[k]];
        const Vec3f u = mesh.positions[p[(k + 1) % 3]] - mesh.positions[p[k]],
                    v = mesh.positions[p[(k + 2) % 3]] - mesh.positions[p[k]];
        corner_angle_[t][k] = std::atan2(u.cross(v).norm(), u.dot(v));
      }
    }
    for (uint32_t t = 0; t < triangle_count; ++t) {
      const Triangle p = mesh.position_triangle(t);
      for (int k = 0; k < 3; ++k) {
        const auto& faces = edge_faces[std::minmax(p[k], p[(k + 1) % 3])];
        if (faces.size() == 2) neighbor_[t][k] = faces[0] == t ? faces[1] : faces[0];
      }
    }
  }

  // Charts over `allowed` (distinct triangles), each from the first free one in that order,
  // taking first the neighbour closest in normal to the chart's area-weighted mean normal while
  // it stays within the cone, the chart stays a topological disk and it stays flat enough.
  std::vector<std::vector<uint32_t>> grow(float cone_cos, const std::vector<uint32_t>& allowed) {
    for (uint32_t t : allowed) chart_of_[t] = kFree;
    std::vector<std::vector<uint32_t>> charts;
    for (uint32_t seed : allowed) {
      if (chart_of_[seed] != kFree) continue;
      const uint32_t id = next_id_++;
      charts.emplace_back();
      chart_edge_faces_.clear();
      normal_sum_ = Vec3f::Zero();
      add(seed, id, charts.back());
      if (!normal_[seed].allFinite()) continue;
      // (closeness to the mean normal when pushed, triangle): the closest first, then the
      // lowest-numbered. A triangle refused now may still join from another side later.
      using Entry = std::pair<float, uint32_t>;
      auto later = [](const Entry& x, const Entry& y) {
        return x.first < y.first || (x.first == y.first && x.second > y.second);
      };
      std::priority_queue<Entry, std::vector<Entry>, decltype(later)> front(later);
      auto push_neighbours = [&](uint32_t t) {
        const Vec3f mean = normal_sum_.normalized();
        for (uint32_t n : neighbor_[t])
          if (n != UINT32_MAX && chart_of_[n] == kFree && normal_[n].allFinite()) front.push({normal_[n].dot(mean), n});
      };
      push_neighbours(seed);
      while (!front.empty()) {
        const uint32_t n = front.top().second;
        front.pop();
        if (chart_of_[n] != kFree) continue;
        if (normal_[n].dot(normal_sum_.normalized()) < cone_cos || !keeps_disk(n, id) || !stays_flat(n, id)) continue;
        add(n, id, charts.back());
        push_neighbours(n);
      }
    }
    for (uint32_t t : allowed) chart_of_[t] = kTaken;
    return charts;
  }

  // A chart's triangles in two edge-connected halves, grown breadth first at once from two
  // triangles far apart (the farthest from the first, and the farthest from that).
  std::array<std::vector<uint32_t>, 2> split(const std::vector<uint32_t>& chart) {
    auto centroid = [&](uint32_t t) {
      return Vec3f((mesh_.corner_position(t, 0) + mesh_.corner_position(t, 1) + mesh_.corner_position(t, 2)) / 3);
    };
    auto farthest_from = [&](uint32_t from) {
      uint32_t best = from;
      float distance = -1;
      for (uint32_t t : chart)
        if ((centroid(t) - centroid(from)).squaredNorm() > distance)
          distance = (centroid(t) - centroid(from)).squaredNorm(), best = t;
      return best;
    };
    const uint32_t a = farthest_from(chart[0]);
    uint32_t b = farthest_from(a);
    if (b == a) b = chart[0] != a ? chart[0] : chart[1];  // every centroid the same
    for (uint32_t t : chart) chart_of_[t] = kFree;
    std::array<std::vector<uint32_t>, 2> halves;
    std::deque<std::pair<uint32_t, int>> queue = {{a, 0}, {b, 1}};
    chart_of_[a] = kTaken;
    chart_of_[b] = kTaken;
    while (!queue.empty()) {
      const auto [t, half] = queue.front();
      queue.pop_front();
      halves[half].push_back(t);
      for (uint32_t n : neighbor_[t])
        if (n != UINT32_MAX && chart_of_[n] == kFree) chart_of_[n] = kTaken, queue.push_back({n, half});
    }
    for (uint32_t t : chart)  // what the two searches missed (not edge-connected) joins the first
      if (chart_of_[t] == kFree) chart_of_[t] = kTaken, halves[0].push_back(t);
    for (auto& half : halves) std::sort(half.begin(), half.end());
    return halves;
  }

 private:
  static constexpr uint32_t kFree = UINT32_MAX, kTaken = UINT32_MAX - 1;

  void add(uint32_t t, uint32_t id, std::vector<uint32_t>& chart) {
    chart_of_[t] = id;
    chart.push_back(t);
    normal_sum_ += area_normal_[t];
    const Triangle p = mesh_.position_triangle(t);
    for (int k = 0; k < 3; ++k) {
      if (vertex_chart_[p[k]] != id) chart_faces_at_[p[k]] = 0, chart_angle_at_[p[k]] = 0;
      vertex_chart_[p[k]] = id;
      ++chart_faces_at_[p[k]];
      chart_angle_at_[p[k]] += corner_angle_[t][k];
      ++chart_edge_faces_[std::minmax(p[k], p[(k + 1) % 3])];
    }
  }
  // A triangle joining across one edge keeps the chart a disk when its third corner is new, or
  // when it also shares a second (consecutive) border edge, filling a notch; it would pinch a
  // vertex or close a hole otherwise.
  bool keeps_disk(uint32_t t, uint32_t id) const {
    const Triangle p = mesh_.position_triangle(t);
    int shared = 0, corners_in = 0;
    for (int k = 0; k < 3; ++k) {
      corners_in += vertex_chart_[p[k]] == id;
      shared += chart_edge_faces_.count(std::minmax(p[k], p[(k + 1) % 3])) > 0;
    }
    return corners_in == 2 || (corners_in == 3 && shared == 2);
  }
  // A chart that wraps more than most of a turn round a position on its border cannot lie
  // flat there without folding over itself (a saddle of the scan): such a position must be
  // closed (all its faces in the chart) or stay under 0.9 of a turn.
  bool stays_flat(uint32_t t, uint32_t id) const {
    const Triangle p = mesh_.position_triangle(t);
    for (int k = 0; k < 3; ++k) {
      const bool in = vertex_chart_[p[k]] == id;
      const float angle = (in ? chart_angle_at_[p[k]] : 0) + corner_angle_[t][k];
      const uint32_t faces = (in ? chart_faces_at_[p[k]] : 0) + 1;
      if (faces < mesh_faces_at_[p[k]] && angle > float(0.9 * 2 * M_PI)) return false;
    }
    return true;
  }

  const Mesh& mesh_;
  std::vector<Vec3f> area_normal_, normal_;
  std::vector<std::array<uint32_t, 3>> neighbor_;
  std::vector<std::array<float, 3>> corner_angle_;
  std::vector<uint32_t> mesh_faces_at_, chart_faces_at_;
  std::vector<float> chart_angle_at_;
  std::vector<uint32_t> vertex_chart_;                             // the chart that last took a corner at the position
  std::vector<uint32_t> chart_of_;                                 // per triangle: a chart id, kFree, or kTaken
  std::map<std::pair<uint32_t, uint32_t>, int> chart_edge_faces_;  // of the chart being grown
  Vec3f normal_sum_ = Vec3f::Zero();
  uint32_t next_id_ = 0;
};

// A single triangle laid flat exactly: corner 0 at the origin, corner 1 on the x axis.
std::array<Vec2f, 3> flatten_triangle(const Mesh& mesh, uint32_t t) {
  const Vec3f a = mesh.corner_position(t, 0), b = mesh.corner_position(t, 1), c = mesh.corner_position(t, 2);
  const float ab = (b - a).norm();
  const Vec3f x = ab > 0 ? Vec3f((b - a) / ab) : Vec3f(1, 0, 0);
  const float cx = (c - a).dot(x), cy = ((c - a) - cx * x).norm();
  return {Vec2f(0, 0), Vec2f(ab, 0), Vec2f(cx, cy)};
}

// Step 2 for one chart: LSCM when the chart is a disk CGAL accepts; false otherwise.
bool flatten_with_lscm(const Mesh& mesh, Chart& chart) {
  ChartMesh sm;
  std::map<uint32_t, VertexIndex> vertex_of;
  for (uint32_t t : chart.triangles)
    for (uint32_t p : mesh.position_triangle(t))
      if (!vertex_of.count(p)) {
        const Vec3f& q = mesh.positions[p];
        vertex_of[p] = sm.add_vertex(Kernel::Point_3(q.x(), q.y(), q.z()));
      }
  for (uint32_t t : chart.triangles) {
    const Triangle p = mesh.position_triangle(t);
    if (sm.add_face(vertex_of[p[0]], vertex_of[p[1]], vertex_of[p[2]]) == ChartMesh::null_face()) return false;
  }
  // A disk: one border loop and Euler characteristic 1.
  const long euler = long(sm.number_of_vertices()) - long(sm.number_of_edges()) + long(sm.number_of_faces());
  if (euler != 1) return false;
  const auto border = CGAL::Polygon_mesh_processing::longest_border(sm).first;
  if (border == ChartMesh::null_halfedge()) return false;
  auto uv = sm.add_property_map<VertexIndex, Kernel::Point_2>("v:uv").first;
  namespace smp = CGAL::Surface_mesh_parameterization;
  if (smp::parameterize(sm, smp::LSCM_parameterizer_3<ChartMesh>(), border, uv) != smp::OK) return false;

  // LSCM is conformal up to a scale: scale the chart back to its 3D area.
  double area_3d = 0, area_uv = 0;
  chart.corner_uv.resize(chart.triangles.size());
  for (size_t i = 0; i < chart.triangles.size(); ++i) {
    const uint32_t t = chart.triangles[i];
    const Triangle p = mesh.position_triangle(t);
    for (int k = 0; k < 3; ++k) {
      const Kernel::Point_2& q = uv[vertex_of[p[k]]];
      chart.corner_uv[i][k] = Vec2f(float(q.x()), float(q.y()));
    }
    area_uv += std::fabs(signed_uv_area(chart.corner_uv[i]));
    area_3d += 0.5 * triangle_area_vector(mesh, t).norm();
  }
  if (!(area_uv > 0) || !std::isfinite(area_uv)) return false;
  const float scale = static_cast<float>(std::sqrt(area_3d / area_uv));
  for (auto& corners : chart.corner_uv)
    for (Vec2f& c : corners) c *= scale;
  return true;
}

// Whether the border of a flattened chart is a simple curve: no two of its edges that share no
// corner cross. With no triangle turned over, that makes the map one-to-one; LSCM can fold a
// long chart back over itself without turning any triangle.
bool border_is_simple(const Mesh& mesh, const Chart& chart) {
  std::map<std::pair<uint32_t, uint32_t>, int> uses;
  for (uint32_t t : chart.triangles) {
    const Triangle p = mesh.position_triangle(t);
    for (int k = 0; k < 3; ++k) ++uses[std::minmax(p[k], p[(k + 1) % 3])];
  }
  struct Segment {
    uint32_t from, to;
    Vec2f a, b;
  };
  std::vector<Segment> border;
  for (size_t i = 0; i < chart.triangles.size(); ++i) {
    const Triangle p = mesh.position_triangle(chart.triangles[i]);
    for (int k = 0; k < 3; ++k)
      if (uses[std::minmax(p[k], p[(k + 1) % 3])] == 1)
        border.push_back({p[k], p[(k + 1) % 3], chart.corner_uv[i][k], chart.corner_uv[i][(k + 1) % 3]});
  }
  auto side = [](const Vec2f& a, const Vec2f& b, const Vec2f& c) {
    return double(b.x() - a.x()) * (c.y() - a.y()) - double(b.y() - a.y()) * (c.x() - a.x());
  };
  for (size_t i = 0; i < border.size(); ++i)
    for (size_t j = i + 1; j < border.size(); ++j) {
      const Segment &s = border[i], &t = border[j];
      if (s.from == t.from || s.from == t.to || s.to == t.from || s.to == t.to) continue;
      if (side(s.a, s.b, t.a) * side(s.a, s.b, t.b) < 0 && side(t.a, t.b, s.a) * side(t.a, t.b, s.b) < 0) {
        return false;
      }
    }
  return true;
}

// Whether a flattened chart spends its texels evenly: one-to-one (no triangle turned over, a
// simple border) and at most a fifth of its area at under half of its mean texel density
// (LSCM stretches a chart that bends too far). A fifth, not a twentieth: in trials on the
// armadillo's 10% LOD the stricter limit cut more charts and covered less of the square; with a
// fifth, 0.9% of that LOD's area ends up at under half density.
bool evenly_flattened(const Mesh& mesh, const Chart& chart) {
  double area_3d = 0, area_uv = 0;
  std::vector<double> uv_area(chart.triangles.size()), surface_area(chart.triangles.size());
  int flipped = 0;
  for (size_t i = 0; i < chart.triangles.size(); ++i) {
    const double signed_area = signed_uv_area(chart.corner_uv[i]);
    flipped += signed_area < 0;
    uv_area[i] = std::fabs(signed_area);
    surface_area[i] = 0.5 * triangle_area_vector(mesh, chart.triangles[i]).norm();
    area_uv += uv_area[i];
    area_3d += surface_area[i];
  }
  if ((flipped != 0 && flipped != int(chart.triangles.size())) || !border_is_simple(mesh, chart)) return false;
  double sparse = 0;
  for (size_t i = 0; i < chart.triangles.size(); ++i)
    if (uv_area[i] * area_3d < 0.5 * area_uv * surface_area[i]) sparse += surface_area[i];
  return sparse <= 0.2 * area_3d;
}

// Turns the chart to the smallest of 16 bounding boxes over a quarter turn (less wasted
// atlas space), then records that box.
void orient_and_box(Chart& chart) {
  float best_area = std::numeric_limits<float>::infinity(), best_angle = 0;
  for (int i = 0; i < 16; ++i) {
    const float angle = float(M_PI / 2) * i / 16;
    const Eigen::Rotation2Df rotation(angle);
    Vec2f lo = Vec2f::Constant(std::numeric_limits<float>::infinity()), hi = -lo;
    for (const auto& corners : chart.corner_uv)
      for (const Vec2f& c : corners) {
        const Vec2f r = rotation * c;
        lo = lo.cwiseMin(r);
        hi = hi.cwiseMax(r);
      }
    const float area = (hi - lo).prod();
    if (area < best_area) {
      best_area = area;
      best_angle = angle;
    }
  }
  const Eigen::Rotation2Df rotation(best_angle);
  chart.min = Vec2f::Constant(std::numeric_limits<float>::infinity());
  chart.max = -chart.min;
  for (auto& corners : chart.corner_uv)
    for (Vec2f& c : corners) {
      c = rotation * c;
      chart.min = chart.min.cwiseMin(c);
      chart.max = chart.max.cwiseMax(c);
    }
}

// Step 3, one chart at one scale: the cells of the packing grid that hold a texel centre
// within `reach` texels of its triangles (a square around them), as rows of bits. `turned`:
// the chart a quarter turn round, for a second try at placing it. Two charts whose masks
// share no cell are about 2 * reach texels apart, and every texel the baker covers for a
// chart (its centre within sqrt(2) texels of it, less than the reach) lies in that chart's
// cells.
struct CellMask {
  int width = 0, height = 0, words = 0;  // cells; 64-bit words per row
  int offset = 0;                        // texels from the mask's corner to the chart's
  bool turned = false;
  std::vector<uint64_t> bits;  // row-major, `words` per row
  bool get(int x, int y) const { return bits[size_t(y) * words + (x >> 6)] >> (x & 63) & 1; }
  void set(int x, int y) { bits[size_t(y) * words + (x >> 6)] |= uint64_t(1) << (x & 63); }
};

// A chart corner in texels relative to its mask's corner.
Vec2f texel_of(const Chart& chart, const Vec2f& uv, float scale, const CellMask& mask) {
  const Vec2f local = mask.turned ? Vec2f(uv.y() - chart.min.y(), chart.max.x() - uv.x()) : Vec2f(uv - chart.min);
  return local * scale + Vec2f::Constant(float(mask.offset));
}

// Calls mark(x, y) for every texel whose centre lies within `reach` (a square) of triangle t:
// per row of texels, the x range of the triangle within the row's band, widened by the reach.
template <typename Mark>
void mark_triangle(const std::array<Vec2f, 3>& t, float reach, Mark mark) {
  const float y_low = std::min({t[0].y(), t[1].y(), t[2].y()}), y_high = std::max({t[0].y(), t[1].y(), t[2].y()});
  for (int y = int(std::ceil(y_low - reach - 0.5f)); y <= int(std::floor(y_high + reach - 0.5f)); ++y) {
    const float band_low = y + 0.5f - reach, band_high = y + 0.5f + reach;
    float x_low = std::numeric_limits<float>::infinity(), x_high = -x_low;
    for (int k = 0; k < 3; ++k) {
      const Vec2f a = t[k], b = t[(k + 1) % 3];
      // The part of edge ab inside the band, if any.
      float s0 = 0, s1 = 1;
      const float dy = b.y() - a.y();
      if (dy != 0) {
        float enter = (band_low - a.y()) / dy, leave = (band_high - a.y()) / dy;
        if (enter > leave) std::swap(enter, leave);
        s0 = std::max(s0, enter), s1 = std::min(s1, leave);
      } else if (a.y() < band_low || a.y() > band_high) {
        continue;
      }
      if (s0 > s1) continue;
      const float xa = a.x() + s0 * (b.x() - a.x()), xb = a.x() + s1 * (b.x() - a.x());
      x_low = std::min({x_low, xa, xb}), x_high = std::max({x_high, xa, xb});
    }
    if (!(x_low <= x_high)) continue;
    for (int x = int(std::ceil(x_low - reach - 0.5f)); x <= int(std::floor(x_high + reach - 0.5f)); ++x) mark(x, y);
  }
}

// A mask wider or taller than `limit` cells comes back with only its size set (no cells), so
// that no scale, however large, allocates or overflows.
CellMask rasterize(const Chart& chart, float scale, int cell, float padding, bool turned, int limit) {
  CellMask mask;
  mask.turned = turned;
  const float reach = std::max(padding, 1.5f);
  mask.offset = static_cast<int>(std::ceil(reach));
  const Vec2f extent = (chart.max - chart.min) * scale;
  const float extent_x = turned ? extent.y() : extent.x(), extent_y = turned ? extent.x() : extent.y();
  if (!(std::max(extent_x, extent_y) <= float(limit) * cell)) {
    mask.width = mask.height = limit + 1;
    return mask;
  }
  mask.width = (static_cast<int>(std::ceil(extent_x)) + 2 * mask.offset + 1 + cell - 1) / cell;
  mask.height = (static_cast<int>(std::ceil(extent_y)) + 2 * mask.offset + 1 + cell - 1) / cell;
  mask.words = (mask.width + 63) / 64;
  mask.bits.assign(size_t(mask.height) * mask.words, 0);
  int used_width = 0, used_height = 0;
  for (const auto& corners : chart.corner_uv) {
    std::array<Vec2f, 3> t;
    for (int k = 0; k < 3; ++k) t[k] = texel_of(chart, corners[k], scale, mask);
    mark_triangle(t, reach, [&](int x, int y) {
      const int cx = std::clamp(x / cell, 0, mask.width - 1), cy = std::clamp(y / cell, 0, mask.height - 1);
      mask.set(cx, cy);
      used_width = std::max(used_width, cx + 1), used_height = std::max(used_height, cy + 1);
    });
  }
  // Empty last rows and columns would only keep the chart from the atlas's edges.
  CellMask trimmed = mask;
  trimmed.width = used_width, trimmed.height = used_height;
  trimmed.words = (used_width + 63) / 64;
  trimmed.bits.assign(size_t(used_height) * trimmed.words, 0);
  for (int y = 0; y < used_height; ++y)
    for (int x = 0; x < used_width; ++x)
      if (mask.get(x, y)) trimmed.set(x, y);
  return trimmed;
}

// The atlas's occupied cells, rows of bits with one spare word so that any 64 cells from a
// column can be read as one word.
struct Occupancy {
  int cells = 0, words = 0;
  std::vector<uint64_t> bits;
  std::vector<int> free_in_row;
  explicit Occupancy(int n) : cells(n), words((n + 63) / 64 + 1), bits(size_t(n) * words, 0), free_in_row(n, n) {}
  uint64_t read(int y, int x) const {  // cells x .. x + 63 of row y
    const uint64_t* row = &bits[size_t(y) * words];
    const int word = x >> 6, shift = x & 63;
    return shift ? row[word] >> shift | row[word + 1] << (64 - shift) : row[word];
  }
  // The first free cell of row y at or after x (cells when none).
  int next_free(int y, int x) const {
    const uint64_t* row = &bits[size_t(y) * words];
    for (int word = x >> 6; word * 64 < cells; ++word) {
      uint64_t free = ~row[word];
      if (word == x >> 6) free &= ~uint64_t(0) << (x & 63);
      if (free) return std::min(cells, word * 64 + __builtin_ctzll(free));
    }
    return cells;
  }
  bool fits(const CellMask& m, int x, int y) const {
    for (int r = 0; r < m.height; ++r)
      for (int j = 0; j < m.words; ++j)
        if (read(y + r, x + 64 * j) & m.bits[size_t(r) * m.words + j]) return false;
    return true;
  }
  void place(const CellMask& m, int x, int y) {
    for (int r = 0; r < m.height; ++r)
      for (int c = 0; c < m.width; ++c)
        if (m.get(c, r)) {
          bits[size_t(y + r) * words + ((x + c) >> 6)] |= uint64_t(1) << ((x + c) & 63);
          --free_in_row[y + r];
        }
  }
};

// Cells a mask takes in each of its rows.
std::vector<int> row_counts(const CellMask& m) {
  std::vector<int> counts(m.height, 0);
  for (int r = 0; r < m.height; ++r)
    for (int j = 0; j < m.words; ++j) counts[r] += __builtin_popcountll(m.bits[size_t(r) * m.words + j]);
  return counts;
}

struct Placement {
  int x = 0, y = 0;  // cells
  CellMask mask;
};

// Every chart, largest first, at the lowest free spot, then the leftmost, trying both turns:
// shapes rather than boxes, so that small charts fill the bays of large ones. False when a
// chart finds no room in size x size.
bool pack_shapes(const std::vector<Chart>& charts, const std::vector<uint32_t>& largest_first, float scale, int size,
                 const Packing& packing, std::vector<Placement>* placements) {
  const int cells = size / packing.cell;
  Occupancy atlas(cells);
  if (placements) placements->assign(charts.size(), Placement{});
  for (uint32_t c : largest_first) {
    Placement best;
    bool found = false;
    for (bool turned : {false, true}) {
      CellMask mask = rasterize(charts[c], scale, packing.cell, packing.padding, turned, cells);
      if (mask.width > cells || mask.height > cells) continue;
      const int y_limit = found ? std::min(best.y, cells - mask.height) : cells - mask.height;
      const std::vector<int> counts = row_counts(mask);
      std::vector<int> leftmost(mask.height, -1);  // per mask row, its first cell
      for (int r = 0; r < mask.height; ++r)
        for (int x = 0; x < mask.width && leftmost[r] < 0; ++x)
          if (mask.get(x, r)) leftmost[r] = x;
      for (int y = 0; y <= y_limit; ++y) {
        bool room = true;  // every row has as many free cells as the mask takes there
        for (int r = 0; r < mask.height && room; ++r) room = atlas.free_in_row[y + r] >= counts[r];
        if (!room) continue;
        // Candidates where every row's first cell is free, found by jumping to free cells;
        // then the whole mask is checked.
        int x = 0;
        while (x <= cells - mask.width) {
          int moved = x;
          for (int r = 0; r < mask.height; ++r)
            if (leftmost[r] >= 0) moved = std::max(moved, atlas.next_free(y + r, moved + leftmost[r]) - leftmost[r]);
          if (moved != x) {
            x = moved;
            continue;
          }
          if (atlas.fits(mask, x, y)) break;
          ++x;
        }
        if (x > cells - mask.width) continue;
        if (!found || y < best.y || (y == best.y && x < best.x)) best = {x, y, std::move(mask)}, found = true;
        break;
      }
    }
    if (!found) return false;
    atlas.place(best.mask, best.x, best.y);
    if (placements) (*placements)[c] = std::move(best);
  }
  return true;
}

}  // namespace

size_t pack_charts(Mesh& mesh, int size, double cone_degrees) {
  // Charts grown within the cone and flattened. One that LSCM cannot flatten, or flattens
  // folded or unevenly, is cut in two halves, each grown again; after 12 rounds what still
  // fails becomes single-triangle charts.
  std::vector<Chart> charts;
  ChartGrower grower(mesh);
  const float cone_cos = static_cast<float>(std::cos(cone_degrees * M_PI / 180.0));
  std::vector<uint32_t> all(mesh.triangles.size());
  std::iota(all.begin(), all.end(), 0u);
  std::vector<std::vector<uint32_t>> grown = grower.grow(cone_cos, all);
  for (int round = 0; !grown.empty(); ++round) {
    std::vector<Chart> flattened(grown.size());
    std::vector<char> even(grown.size(), 0);
    tbb::parallel_for(size_t(0), grown.size(), [&](size_t c) {
      flattened[c].triangles = grown[c];
      even[c] = grown[c].size() > 1 && flatten_with_lscm(mesh, flattened[c]) && evenly_flattened(mesh, flattened[c]);
    });
    std::vector<std::vector<uint32_t>> again;
    for (size_t c = 0; c < grown.size(); ++c) {
      if (even[c]) {
        charts.push_back(std::move(flattened[c]));
      } else if (grown[c].size() > 1 && round < 12) {
        for (const auto& half : grower.split(grown[c]))
          for (auto& part : grower.grow(cone_cos, half)) again.push_back(std::move(part));
      } else {
        for (uint32_t t : grown[c]) charts.push_back(Chart{{t}, {flatten_triangle(mesh, t)}, {}, {}});
      }
    }
    grown = std::move(again);
  }
  for (Chart& chart : charts) orient_and_box(chart);

  std::vector<uint32_t> largest_first(charts.size());
  std::iota(largest_first.begin(), largest_first.end(), 0u);
  double area = 0;  // of the charts in model units, what the square holds at 100% fill
  std::vector<double> chart_area(charts.size(), 0);
  for (size_t c = 0; c < charts.size(); ++c) {
    for (const auto& t : charts[c].corner_uv) chart_area[c] += std::fabs(signed_uv_area(t));
    area += chart_area[c];
  }
  std::stable_sort(largest_first.begin(), largest_first.end(),
                   [&](uint32_t a, uint32_t b) { return chart_area[a] > chart_area[b]; });
  // The texel density: down from the full square's in steps of 6% until the charts fit, then
  // bisected between the last step that failed and the one that fitted.
  double scale = 0;
  std::vector<Placement> placements;
  std::optional<Packing> used;
  for (Packing packing : packings) {
    // Past 2047², the grid grows with the size in whole blocks (8 texels at 2048², 16 at
    // 4096²), so that the packing's work stays about that of a 256 x 256 grid.
    if (packing.cell > 1) packing.cell *= std::max(1, size / 1024);
    // Start where the masks alone (charts and their growth) would take 90% of the cells.
    const int cells = size / packing.cell;
    auto mask_cells = [&](double scale) {
      double total = 0;
      for (const Chart& chart : charts) {
        const CellMask mask = rasterize(chart, float(scale), packing.cell, packing.padding, false, cells);
        if (mask.bits.empty()) return double(cells) * cells * 2;  // a chart larger than the square
        for (int count : row_counts(mask)) total += count;
      }
      return total;
    };
    double low = 0, high = size / std::sqrt(std::max(area, 1e-30));
    for (int i = 0; i < 12; ++i) {
      const double mid = 0.5 * (low + high);
      (mask_cells(mid) <= 0.9 * cells * cells ? low : high) = mid;
    }
    const double full = low;
    std::vector<Placement> trial;
    double fail = full / 0.94, fit = 0;
    for (double s = full; s > full * 1e-3 && fit == 0; s *= 0.94) {
      if (pack_shapes(charts, largest_first, float(s), size, packing, &trial))
        fit = s, placements.swap(trial);
      else
        fail = s;
    }
    if (fit == 0) continue;
    for (int i = 0; i < 4; ++i) {
      const double mid = 0.5 * (fit + fail);
      if (pack_shapes(charts, largest_first, float(mid), size, packing, &trial))
        fit = mid, placements.swap(trial);
      else
        fail = mid;
    }
    scale = fit;
    used = packing;
    break;
  }
  if (!used)
    throw UsageError("", fmt::format("{} charts do not fit into a {}x{} texture (try a larger size or the "
                                     "per-triangle atlas)",
                                     charts.size(), size, size));

  // New wedges: one per (chart, old wedge), so seams appear exactly at chart borders.
  Mesh packed;
  packed.positions = mesh.positions;
  packed.materials = mesh.materials;
  packed.triangle_material = mesh.triangle_material;
  packed.triangles.resize(mesh.triangles.size());
  for (size_t c = 0; c < charts.size(); ++c) {
    std::map<uint32_t, uint32_t> wedge_of;
    for (size_t i = 0; i < charts[c].triangles.size(); ++i) {
      const uint32_t t = charts[c].triangles[i];
      for (int k = 0; k < 3; ++k) {
        const uint32_t old = mesh.triangles[t][k];
        auto [it, added] = wedge_of.emplace(old, static_cast<uint32_t>(packed.wedge_position.size()));
        if (added) {
          packed.wedge_position.push_back(mesh.wedge_position[old]);
          if (mesh.has_normals()) packed.normals.push_back(mesh.normals[old]);
          if (mesh.has_colors()) packed.colors.push_back(mesh.colors[old]);
          if (mesh.has_uvs(1)) packed.uvs[1].push_back(mesh.uvs[1][old]);
          const Placement& at = placements[c];
          const Vec2f texel = Vec2f(float(at.x * used->cell), float(at.y * used->cell)) +
                              texel_of(charts[c], charts[c].corner_uv[i][k], float(scale), at.mask);
          packed.uvs[0].push_back(texel / float(size));
        }
        packed.triangles[t][k] = it->second;
      }
    }
  }
  mesh = std::move(packed);
  return charts.size();
}

}  // namespace meshlod
