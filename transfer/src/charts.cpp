// Chart atlas: the LOD is cut into charts of similar normals, each chart is flattened by least
// squares conformal maps (Lévy, Petitjean, Ray, Maillot 2002, through CGAL's
// Surface_mesh_parameterization), and the charts are packed into the square with gutters:
//  1. region growing: a chart starts at the lowest-numbered free triangle and takes
//     neighbours across manifold edges while their normal stays within a cone around the
//     seed's and the chart stays a topological disk;
//  2. flattening: a chart that is a topological disk goes through LSCM; one that is not (or
//     that CGAL refuses) falls apart into single-triangle charts, laid flat exactly;
//  3. packing: every chart scaled to its 3D area and turned to its smallest box; boxes placed
//     tallest first where they rest lowest on the skyline; the largest common scale that fits
//     found by bisection. Charts keep 8 texels of gutter on every side (16 between two
//     charts): beyond the baker's reach of sqrt(2) texels, and wide enough that the mip levels
//     down to a quarter of the size average no other chart into a chart (mips.h measures it).
//     Many small charts may not fit with that much: then 4 texels, then 2. Boxes are placed on
//     a grid of 4x4-texel cells, the block size of BC1-BC7, so that no compressed block holds
//     baked texels of two charts, and the gutter growths of two charts meet near a block
//     border (within the slack of a box rounded up to whole cells). A block's two endpoints
//     per channel then serve one chart's normals: the coral's many small charts gained most
//     (BC5 p99 6.5° -> 5.1°). Charts that fit only without the grid are packed without it.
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
#include <limits>
#include <map>
#include <numeric>

namespace meshlod {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using ChartMesh = CGAL::Surface_mesh<Kernel::Point_3>;
using VertexIndex = ChartMesh::Vertex_index;

// Packing attempts, best first: texels of padding on every side of a chart's box, and the
// grid the boxes are placed on (texels; 4 is one compression block).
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

// Step 1.
std::vector<std::vector<uint32_t>> grow_charts(const Mesh& mesh, float cone_cos) {
  const size_t triangle_count = mesh.triangles.size();
  std::vector<Vec3f> normal(triangle_count);
  for (size_t t = 0; t < triangle_count; ++t) normal[t] = triangle_area_vector(mesh, t).normalized();
  // Edge neighbours through positions; only edges with exactly two faces connect.
  std::map<std::pair<uint32_t, uint32_t>, std::vector<uint32_t>> edge_faces;
  for (uint32_t t = 0; t < triangle_count; ++t) {
    const Triangle p = mesh.position_triangle(t);
    for (int k = 0; k < 3; ++k) edge_faces[std::minmax(p[k], p[(k + 1) % 3])].push_back(t);
  }
  std::vector<std::array<uint32_t, 3>> neighbor(triangle_count, {UINT32_MAX, UINT32_MAX, UINT32_MAX});
  for (uint32_t t = 0; t < triangle_count; ++t) {
    const Triangle p = mesh.position_triangle(t);
    for (int k = 0; k < 3; ++k) {
      const auto& faces = edge_faces[std::minmax(p[k], p[(k + 1) % 3])];
      if (faces.size() == 2) neighbor[t][k] = faces[0] == t ? faces[1] : faces[0];
    }
  }
  std::vector<uint32_t> chart_of(triangle_count, UINT32_MAX);
  std::vector<uint32_t> vertex_chart(mesh.positions.size(), UINT32_MAX);  // chart holding the position
  std::map<std::pair<uint32_t, uint32_t>, int> chart_edge_faces;          // of the chart being grown
  std::vector<std::vector<uint32_t>> charts;
  auto add = [&](uint32_t t, uint32_t id) {
    chart_of[t] = id;
    charts[id].push_back(t);
    const Triangle p = mesh.position_triangle(t);
    for (int k = 0; k < 3; ++k) {
      vertex_chart[p[k]] = id;
      ++chart_edge_faces[std::minmax(p[k], p[(k + 1) % 3])];
    }
  };
  // A triangle joining across one edge keeps the chart a disk when its third corner is new, or
  // when it also shares a second (consecutive) border edge, filling a notch; it would pinch a
  // vertex or close a hole otherwise.
  auto keeps_disk = [&](uint32_t t, uint32_t id) {
    const Triangle p = mesh.position_triangle(t);
    int shared = 0, corners_in = 0;
    for (int k = 0; k < 3; ++k) {
      corners_in += vertex_chart[p[k]] == id;
      shared += chart_edge_faces.count(std::minmax(p[k], p[(k + 1) % 3])) > 0;
    }
    return corners_in == 2 || (corners_in == 3 && shared == 2);
  };
  for (uint32_t seed = 0; seed < triangle_count; ++seed) {
    if (chart_of[seed] != UINT32_MAX) continue;
    const uint32_t id = static_cast<uint32_t>(charts.size());
    charts.emplace_back();
    chart_edge_faces.clear();
    add(seed, id);
    const bool usable_seed = normal[seed].allFinite();
    for (size_t next = 0; usable_seed && next < charts[id].size(); ++next)  // breadth first
      for (uint32_t n : neighbor[charts[id][next]]) {
        if (n == UINT32_MAX || chart_of[n] != UINT32_MAX || !normal[n].allFinite()) continue;
        if (normal[n].dot(normal[seed]) < cone_cos || !keeps_disk(n, id)) continue;
        add(n, id);
      }
  }
  return charts;
}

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
    const Vec2f e1 = chart.corner_uv[i][1] - chart.corner_uv[i][0], e2 = chart.corner_uv[i][2] - chart.corner_uv[i][0];
    area_uv += 0.5 * std::fabs(double(e1.x()) * e2.y() - double(e1.y()) * e2.x());
    area_3d += 0.5 * triangle_area_vector(mesh, t).norm();
  }
  if (!(area_uv > 0) || !std::isfinite(area_uv)) return false;
  const float scale = static_cast<float>(std::sqrt(area_3d / area_uv));
  for (auto& corners : chart.corner_uv)
    for (Vec2f& c : corners) c *= scale;
  return true;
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

// Step 3: skyline packing at `scale` texels per model unit, on a grid of `packing.cell` texels.
// The skyline is the filled height of every cell column; each box goes where its top ends lowest
// (leftmost among equals). Fills the chart origins in texels; false when the charts do not fit
// into size x size.
bool skyline_pack(const std::vector<Chart>& charts, const std::vector<uint32_t>& tallest_first, float scale, int size,
                  const Packing& packing, std::vector<Vec2f>* origins) {
  const float padding = packing.padding;
  const int cell = packing.cell, cells = size / cell;
  std::vector<int> skyline(cells, 0);
  if (origins) origins->assign(charts.size(), Vec2f::Zero());
  for (uint32_t c : tallest_first) {
    const Vec2f extent = ((charts[c].max - charts[c].min) * scale + Vec2f::Constant(2 * padding)) / cell;
    const int width = static_cast<int>(std::ceil(extent.x())), height = static_cast<int>(std::ceil(extent.y()));
    if (width > cells || height > cells) return false;
    // The lowest base over every window of `width` columns: a sliding-window maximum.
    int best_x = -1, best_base = cells;
    std::deque<int> window;  // columns of the current window, their skyline heights decreasing
    for (int x = 0; x < cells; ++x) {
      while (!window.empty() && skyline[window.back()] <= skyline[x]) window.pop_back();
      window.push_back(x);
      if (window.front() <= x - width) window.pop_front();
      if (x + 1 < width) continue;
      const int base = skyline[window.front()];
      if (base < best_base) {
        best_base = base;
        best_x = x + 1 - width;
      }
    }
    if (best_x < 0 || best_base + height > cells) return false;
    std::fill(skyline.begin() + best_x, skyline.begin() + best_x + width, best_base + height);
    if (origins) (*origins)[c] = Vec2f(float(best_x * cell) + padding, float(best_base * cell) + padding);
  }
  return true;
}

}  // namespace

size_t pack_charts(Mesh& mesh, int size, double cone_degrees) {
  const float cone_cos = static_cast<float>(std::cos(cone_degrees * M_PI / 180.0));
  std::vector<Chart> charts;
  {
    const auto grown = grow_charts(mesh, cone_cos);
    std::vector<Chart> flattened(grown.size());
    tbb::parallel_for(size_t(0), grown.size(), [&](size_t c) {
      flattened[c].triangles = grown[c];
      if (grown[c].size() > 1 && flatten_with_lscm(mesh, flattened[c])) return;
      flattened[c].triangles.clear();  // not a disk: single-triangle charts instead
    });
    for (size_t c = 0; c < grown.size(); ++c) {
      if (!flattened[c].triangles.empty()) {
        charts.push_back(std::move(flattened[c]));
        continue;
      }
      for (uint32_t t : grown[c]) charts.push_back(Chart{{t}, {flatten_triangle(mesh, t)}, {}, {}});
    }
  }
  for (Chart& chart : charts) orient_and_box(chart);

  std::vector<uint32_t> tallest_first(charts.size());
  std::iota(tallest_first.begin(), tallest_first.end(), 0u);
  std::stable_sort(tallest_first.begin(), tallest_first.end(), [&](uint32_t a, uint32_t b) {
    return charts[a].max.y() - charts[a].min.y() > charts[b].max.y() - charts[b].min.y();
  });
  // Bisection on the texel density: the upper bound fills the square with the total area.
  double area = 0;
  for (const Chart& chart : charts) area += double(chart.max.x() - chart.min.x()) * (chart.max.y() - chart.min.y());
  double lo = 0;
  std::vector<Vec2f> origins;
  for (const Packing& packing : packings) {
    lo = 0;
    double hi = size / std::sqrt(std::max(area, 1e-30));
    for (int i = 0; i < 40; ++i) {
      const double mid = 0.5 * (lo + hi);
      (skyline_pack(charts, tallest_first, float(mid), size, packing, nullptr) ? lo : hi) = mid;
    }
    if (lo > 0 && skyline_pack(charts, tallest_first, float(lo), size, packing, &origins)) break;
    lo = 0;
  }
  if (lo <= 0)
    throw UsageError("", fmt::format("{} charts do not fit into a {}x{} texture (try a larger size or the "
                                     "per-triangle atlas)",
                                     charts.size(), size, size));
  const float scale = static_cast<float>(lo);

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
          packed.uvs[0].push_back((origins[c] + (charts[c].corner_uv[i][k] - charts[c].min) * scale) / float(size));
        }
        packed.triangles[t][k] = it->second;
      }
    }
  }
  mesh = std::move(packed);
  return charts.size();
}

}  // namespace meshlod
