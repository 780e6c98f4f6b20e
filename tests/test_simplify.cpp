// The simplifier's promises: topology kept, no flips, seams closed, borders in place, targets
// reached, errors honest, attributes carried, output deterministic, dirty scans survive.
#include "../simplify/src/surface_runs.h"  // internal: the fit's search, tested against one tree
#include "fixtures.h"
#include "meshlod/closest_point.h"
#include "meshlod/io.h"
#include "meshlod/metrics.h"
#include "meshlod/repair.h"
#include "meshlod/simplify.h"
#include "meshlod/topology.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <map>
#include <numeric>
#include <random>
#include <set>

namespace meshlod {
namespace {

SimplifyResult simplify_to(const Mesh& mesh, double ratio, SimplifyOptions options = {}) {
  options.target_triangles = std::max<size_t>(1, size_t(ratio * mesh.triangles.size()));
  return simplify(mesh, options);
}

// The same simplification on one thread and on two.
std::pair<SimplifyResult, SimplifyResult> on_one_and_two_threads(const Mesh& mesh, double ratio,
                                                                 const SimplifyOptions& options = {}) {
  std::pair<SimplifyResult, SimplifyResult> results;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    results.first = simplify_to(mesh, ratio, options);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    results.second = simplify_to(mesh, ratio, options);
  }
  return results;
}

// Fraction of output faces facing against the original surface at the closest original
// point of their centre.
double flipped_fraction(const Mesh& original, const Mesh& lod) {
  const SurfaceQuery query(original);
  size_t flipped = 0;
  for (size_t t = 0; t < lod.triangles.size(); ++t) {
    const Vec3f centre = (lod.corner_position(t, 0) + lod.corner_position(t, 1) + lod.corner_position(t, 2)) / 3.0f;
    const SurfacePoint hit = query.closest_point(centre);
    if (triangle_area_vector(lod, t).dot(triangle_area_vector(original, hit.triangle)) < 0) ++flipped;
  }
  return double(flipped) / lod.triangles.size();
}

TEST(Simplify, ClosedManifoldKeepsGenusAndOrientation) {
  // The flip proxy is exact on the convex sphere; on the torus's saddle-shaped inner ring it
  // can flag a face or two of a very coarse level.
  struct Case {
    Mesh mesh;
    double allowed_flipped;
  };
  for (const Case& c : {Case{test::make_icosphere(5), 0.0}, Case{test::make_torus(96, 48), 0.01}}) {
    const TopologyInfo before = analyze_topology(c.mesh);
    // 0.03 is about 100 triangles for the torus: coarser, a chord face can lie closer to the
    // opposite wall of the tube than to its own, and the flip proxy stops meaning much.
    for (double ratio : {0.1, 0.03}) {
      const SimplifyResult r = simplify_to(c.mesh, ratio);
      const TopologyInfo after = analyze_topology(r.mesh);
      EXPECT_TRUE(after.is_closed_manifold()) << "ratio " << ratio;
      EXPECT_EQ(after.genus, before.genus) << "ratio " << ratio;
      EXPECT_EQ(after.inconsistently_oriented_edges, 0u);
      EXPECT_EQ(after.degenerate_faces, 0u);
      EXPECT_LE(flipped_fraction(c.mesh, r.mesh), c.allowed_flipped);
    }
  }
}

TEST(Simplify, ReachesTheTargetWithinOnePercent) {
  const Mesh sphere = test::make_icosphere(6);  // 81,920 triangles
  for (size_t target : {8192u, 820u}) {
    SimplifyOptions o;
    o.target_triangles = target;
    const size_t got = simplify(sphere, o).mesh.triangles.size();
    EXPECT_LE(got, target);
    EXPECT_GE(got, target * 0.99);
  }
}

// A pass keeps only the edges below a cost estimated from a sample: the first 64 positions of
// every 2039 (simplify.cpp, estimate_cost_quantile). Here those and their neighbours lie on
// flat patches (cost 0) of an otherwise rough sheet, so the estimate falls far short of the
// share of the edges a pass needs and every edge has to be listed again; the target must
// still be reached, the same way for any thread count.
TEST(Simplify, ReachesTheTargetWhereTheSampledCostsMislead) {
  constexpr int n = 255;  // 256 x 256 positions, numbered by rows
  Mesh sheet = test::make_grid(n);
  auto sampled = [](int p) { return p >= 0 && p % 2039 < 64; };
  for (int p = 0; p < int(sheet.positions.size()); ++p) {
    bool near_sample = false;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) near_sample |= sampled(p + dy * (n + 1) + dx);
    const uint32_t hash = uint32_t(p) * 2654435761u;
    sheet.positions[p].z() = near_sample ? 0.0f : 0.02f * float(hash >> 24) / 255.0f;
  }
  const size_t target = sheet.triangles.size() / 10;
  SimplifyOptions o;
  o.target_triangles = target;
  const SimplifyResult one = [&] {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    return simplify(sheet, o);
  }();
  const SimplifyResult all = simplify(sheet, o);
  EXPECT_LE(one.mesh.triangles.size(), target);
  EXPECT_GE(one.mesh.triangles.size(), target * 0.99);
  EXPECT_EQ(one.mesh.positions, all.mesh.positions);
  EXPECT_EQ(one.mesh.triangles, all.mesh.triangles);
  const TopologyInfo after = analyze_topology(one.mesh);
  EXPECT_EQ(after.non_manifold_edges, 0u);
  EXPECT_EQ(after.connected_components, 1u);
}

// The cheapest edges of this mesh are those of 12,000 tiny closed tetrahedra, which may not
// collapse (a closed component keeps at least a tetrahedron): they fill the cut list a pass
// keeps (its cheapest 30%, 15% near the target). The pass that finds only those must not end
// the run: the sphere still reaches its target, and every tetrahedron stays.
TEST(Simplify, CheapEdgesThatMayNotCollapseDoNotEndTheRun) {
  Mesh mesh = test::make_icosphere(6);  // 81,920 triangles of radius 1
  const size_t sphere_triangles = mesh.triangles.size();
  constexpr int tetrahedra = 12000;
  const float size = 1e-5f;
  for (int i = 0; i < tetrahedra; ++i) {
    const Vec3f at(0.5f * float(i % 20) / 20 - 0.25f, 0.5f * float(i / 20 % 30) / 30 - 0.25f,
                   0.5f * float(i / 600) / 20 - 0.25f);
    Mesh tetrahedron;
    for (const Vec3f& corner : {Vec3f(1, 1, 1), Vec3f(1, -1, -1), Vec3f(-1, 1, -1), Vec3f(-1, -1, 1)}) {
      tetrahedron.positions.push_back(at + size * corner);
      tetrahedron.wedge_position.push_back(uint32_t(tetrahedron.positions.size() - 1));
    }
    tetrahedron.triangles = {{0, 1, 2}, {0, 3, 1}, {0, 2, 3}, {1, 3, 2}};
    test::append(mesh, tetrahedron);
  }
  const size_t target = sphere_triangles / 10 + 4 * tetrahedra;
  SimplifyOptions o;
  o.target_triangles = target;
  const SimplifyResult r = simplify(mesh, o);
  EXPECT_LE(r.mesh.triangles.size(), target);
  EXPECT_GE(r.mesh.triangles.size(), target * 0.99);
  EXPECT_EQ(analyze_topology(r.mesh).connected_components, size_t(tetrahedra) + 1);
}

TEST(Simplify, WedgesThatSplitNothingAreNoSeams) {
  // Every corner its own wedge, with its wedge's attributes copied (as a mesh built in code may
  // come): the copies split nothing, and the result is the unsplit mesh's, position for
  // position, with as many wedges. The sphere's UV seam keeps its own distinct wedges.
  for (const Mesh& mesh : {test::make_icosphere(4), test::make_uv_sphere(24, 48)}) {
    Mesh split = mesh;
    split.wedge_position.clear(), split.normals.clear(), split.colors.clear();
    for (auto& uv : split.uvs) uv.clear();
    for (Triangle& t : split.triangles)
      for (uint32_t& w : t) {
        split.wedge_position.push_back(mesh.wedge_position[w]);
        if (mesh.has_normals()) split.normals.push_back(mesh.normals[w]);
        for (int s = 0; s < 2; ++s)
          if (mesh.has_uvs(s)) split.uvs[s].push_back(mesh.uvs[s][w]);
        if (mesh.has_colors()) split.colors.push_back(mesh.colors[w]);
        w = uint32_t(split.wedge_position.size() - 1);
      }
    const SimplifyResult from_mesh = simplify_to(mesh, 0.1), from_split = simplify_to(split, 0.1);
    EXPECT_EQ(from_split.mesh.positions, from_mesh.mesh.positions);
    ASSERT_EQ(from_split.mesh.triangles.size(), from_mesh.mesh.triangles.size());
    for (size_t t = 0; t < from_split.mesh.triangles.size(); ++t)
      EXPECT_EQ(from_split.mesh.position_triangle(t), from_mesh.mesh.position_triangle(t));
    EXPECT_EQ(from_split.mesh.wedge_count(), from_mesh.mesh.wedge_count());
  }
}

// Seams: welding by position (which is what topology does) must find no border anywhere.
TEST(Simplify, SeamsStayClosedOnTexturedCubeAndUvSphere) {
  const Mesh cube = test::make_textured_cube(16);
  const Mesh sphere = test::make_uv_sphere(64, 128);
  for (const Mesh* mesh : {&cube, &sphere}) {
    for (double ratio : {0.25, 0.05}) {
      const SimplifyResult r = simplify_to(*mesh, ratio);
      const TopologyInfo info = analyze_topology(r.mesh);
      EXPECT_EQ(info.boundary_edges, 0u) << "ratio " << ratio;
      EXPECT_EQ(info.non_manifold_edges, 0u);
      EXPECT_TRUE(r.mesh.has_uvs());
      EXPECT_LT(r.mesh.triangles.size(), mesh->triangles.size() * ratio * 1.5);
    }
  }
  // The cube's 12 edges and 8 corners are seams between its faces: they keep their shape,
  // so the simplified cube is still exactly the cube.
  const SimplifyResult r = simplify_to(cube, 0.05);
  const SurfaceDistance d = measure_distance(cube, r.mesh);
  EXPECT_LT(d.symmetric.max, 1e-4);
}

// A locked seam corner, where three or more UV charts meet, does not move, but its neighbours
// collapse onto it: the textured cube goes down to its 12 triangles, the cube exactly (before,
// an edge from a seam position off its seam was priced as if both ends moved, then refused,
// and no collapse onto a corner was ever tried: the cube stopped at 48). The banana's atlas
// reaches 10% (it stopped at 2,304 triangles of a 1,573 target, Hausdorff 0.91% there; 0.41%
// at 1,572 with its corners locked, 0.34% with them moving).
TEST(Simplify, NeighboursCollapseOntoSeamCorners) {
  const Mesh cube = test::make_textured_cube(16);
  SimplifyOptions options;
  options.target_triangles = 12;
  options.lock_seam_corners = true;
  const SimplifyResult r = simplify(cube, options);
  EXPECT_EQ(r.mesh.triangles.size(), 12u);
  EXPECT_EQ(r.mesh.positions.size(), 8u);
  EXPECT_EQ(r.mesh.wedge_count(), 24u);  // three charts at each corner
  EXPECT_EQ(r.seam_corners, 8u);
  ASSERT_EQ(r.position_map.size(), cube.positions.size());
  for (uint32_t q : r.position_map) EXPECT_LT(q, r.mesh.positions.size());
  EXPECT_EQ(analyze_topology(r.mesh).boundary_edges, 0u);
  EXPECT_LT(measure_distance(cube, r.mesh).symmetric.max, 1e-4);
  for (const Vec3f& p : r.mesh.positions)
    for (int k = 0; k < 3; ++k) EXPECT_TRUE(p[k] == 0 || p[k] == 1) << p.transpose();

  MESHLOD_REQUIRE_SHARED(path, "ycb_011_banana/textured_simple_reoriented.obj");
  LoadOptions load;
  load.check_textures = false;
  const Mesh banana = load_mesh(path, load);
  SimplifyResult one_thread;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one_thread = simplify_to(banana, 0.1);
  }
  const SimplifyResult all = simplify_to(banana, 0.1);
  const size_t target = banana.triangles.size() / 10;
  EXPECT_LE(all.mesh.triangles.size(), target + target / 100);
  EXPECT_EQ(all.mesh.triangles, one_thread.mesh.triangles);
  EXPECT_EQ(all.mesh.uvs[0], one_thread.mesh.uvs[0]);
  EXPECT_EQ(analyze_topology(all.mesh).boundary_edges, 0u);
  const SurfaceDistance d = measure_distance(banana, all.mesh);
  EXPECT_LT(d.percent(d.symmetric.max), 0.75);  // measured 0.335%
}

// Seam corners move along their seams, and the wedges of their other charts keep their UVs:
// on a sphere whose every triangle is a UV chart of its own, where every position is a seam
// corner, each face of the result keeps its original triangle's UVs, and no crack opens. With
// the corners locked no edge may collapse.
TEST(Simplify, SeamCornersMoveAlongTheirSeams) {
  const Mesh charts = test::make_sphere_of_charts(3);
  const SimplifyResult r = simplify_to(charts, 0.25);
  EXPECT_LE(r.mesh.triangles.size(), charts.triangles.size() / 4 + 3);
  EXPECT_GT(r.seam_corners, 0u);
  const TopologyInfo topology = analyze_topology(r.mesh);
  EXPECT_EQ(topology.boundary_edges, 0u);
  EXPECT_EQ(topology.genus, 0L);
  ASSERT_EQ(r.position_map.size(), charts.positions.size());
  for (uint32_t q : r.position_map) EXPECT_LT(q, r.mesh.positions.size());
  ASSERT_EQ(r.triangle_origin.size(), r.mesh.triangles.size());
  for (size_t t = 0; t < r.mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(r.mesh.uvs[0][r.mesh.triangles[t][k]], charts.uvs[0][charts.triangles[r.triangle_origin[t]][k]]);
  SimplifyOptions locked;
  locked.lock_seam_corners = true;
  EXPECT_EQ(simplify_to(charts, 0.25, locked).mesh.triangles.size(), charts.triangles.size());

  // The coral's photogrammetry atlas has 4,400 chart corners: locked, they hold it at 11,338
  // triangles for a 10% target (Hausdorff 6.3% of the diagonal); moving, it reaches the target
  // (2.3%).
  MESHLOD_REQUIRE_SHARED(path, "smithsonian_usnm1145291/usnm_1145291.glb");
  LoadOptions load;
  load.check_textures = false;
  Mesh coral = load_mesh(path, load);
  repair_mesh(coral);
  const TopologyInfo before = analyze_topology(coral);
  const size_t target = coral.triangles.size() / 10;
  const SimplifyResult scan = simplify_to(coral, 0.1);
  EXPECT_LE(scan.mesh.triangles.size(), target + target / 100);
  EXPECT_EQ(scan.mesh.uvs[0].size(), scan.mesh.wedge_count());
  const TopologyInfo after = analyze_topology(scan.mesh);
  EXPECT_EQ(after.boundary_loops, before.boundary_loops);
  EXPECT_EQ(after.genus, before.genus);
  EXPECT_EQ(after.non_manifold_vertices, 0u);
  const SurfaceDistance d = measure_distance(coral, scan.mesh);
  EXPECT_LT(d.percent(d.symmetric.max), 3.5);
  EXPECT_GT(simplify_to(coral, 0.1, locked).mesh.triangles.size(), target + target / 10);
}

// UVs are carried: at points of the simplified sphere, the interpolated UV matches the UV of
// the original surface at the closest point (texture distortion stays bounded).
// The mean and the largest distance, over three points of each face of `lod`, between its
// interpolated UV and the UV of the sphere at the closest point.
std::pair<double, double> texture_error(const Mesh& sphere, const Mesh& lod) {
  const SurfaceQuery query(sphere);
  double sum = 0, worst = 0;
  size_t count = 0;
  for (size_t t = 0; t < lod.triangles.size(); ++t) {
    const auto& tri = lod.triangles[t];
    for (const Vec3f& bc : {Vec3f(1 / 3.f, 1 / 3.f, 1 / 3.f), Vec3f(0.6f, 0.2f, 0.2f), Vec3f(0.2f, 0.2f, 0.6f)}) {
      const Vec3f p =
          bc[0] * lod.corner_position(t, 0) + bc[1] * lod.corner_position(t, 1) + bc[2] * lod.corner_position(t, 2);
      const Vec2f uv = bc[0] * lod.uvs[0][tri[0]] + bc[1] * lod.uvs[0][tri[1]] + bc[2] * lod.uvs[0][tri[2]];
      const SurfacePoint hit = query.closest_point(p);
      const auto& o = sphere.triangles[hit.triangle];
      const float u = hit.barycentric[0], v = hit.barycentric[1];
      const Vec2f expected = (1 - u - v) * sphere.uvs[0][o[0]] + u * sphere.uvs[0][o[1]] + v * sphere.uvs[0][o[2]];
      const double error = (uv - expected).norm();
      sum += error;
      worst = std::max(worst, error);
      ++count;
    }
  }
  return {sum / count, worst};
}

TEST(Simplify, UvSphereKeepsTextureCoordinates) {
  const Mesh sphere = test::make_uv_sphere(64, 128);
  const auto [mean, worst] = texture_error(sphere, simplify_to(sphere, 0.1).mesh);
  EXPECT_LT(mean, 0.01);  // 1% of the texture on average
  EXPECT_LT(worst, 0.06);
}

// Hoppe's attribute quadrics reproduce a linear attribute field exactly: on a curved sheet
// whose color is a linear ramp in x, every surviving wedge's color equals the ramp at its new
// position (an endpoint's color, or a lerp along the edge, would not).
TEST(Simplify, AttributesTakeTheQuadricOptimum) {
  Mesh sheet = test::make_grid(40);
  for (Vec3f& p : sheet.positions) p.z() = 0.2f * std::sin(3.0f * p.x()) * std::cos(2.0f * p.y());
  for (uint32_t w = 0; w < sheet.wedge_count(); ++w) {
    const float x = sheet.positions[sheet.wedge_position[w]].x();
    sheet.colors.emplace_back(x, 1.0f - x, 0.5f, 1.0f);
  }
  const SimplifyResult r = simplify_to(sheet, 0.1);
  ASSERT_TRUE(r.mesh.has_colors());
  double worst = 0;
  for (uint32_t w = 0; w < r.mesh.wedge_count(); ++w) {
    const float x = r.mesh.positions[r.mesh.wedge_position[w]].x();
    worst =
        std::max({worst, double(std::abs(r.mesh.colors[w][0] - x)), double(std::abs(r.mesh.colors[w][1] - (1 - x)))});
  }
  EXPECT_LT(worst, 1e-3);

  // The same for a UV that tiles a texture 40 times across the sheet, starting at u = 10000:
  // the quadrics are kept in single precision, relative to each wedge's reference, where
  // relative to the origin and to 0 the offsets of such a field (10000 + 40 x) would cancel.
  Mesh tiled = sheet;
  tiled.colors.clear();
  auto tile = [](const Vec3f& p) { return Vec2f(10000 + 40 * p.x(), 40 * p.y()); };
  for (uint32_t w = 0; w < tiled.wedge_count(); ++w)
    tiled.uvs[0].push_back(tile(tiled.positions[tiled.wedge_position[w]]));
  const SimplifyResult t = simplify_to(tiled, 0.1);
  ASSERT_TRUE(t.mesh.has_uvs(0));
  double worst_uv = 0;
  for (uint32_t w = 0; w < t.mesh.wedge_count(); ++w)
    worst_uv = std::max(worst_uv, double((t.mesh.uvs[0][w] - tile(t.mesh.positions[t.mesh.wedge_position[w]])).norm()));
  // 0.008 here; 0.009 with the double-precision quadrics this replaced, 0.029 with
  // single-precision ones relative to the origin and to 0. (The faces' in-plane gradients of
  // a curved sheet leave 40 times the ramp's error above: geometry, not precision.)
  EXPECT_LT(worst_uv, 0.016);
  SimplifyOptions bad;
  bad.uv_weight = -1;
  EXPECT_THROW(simplify(sheet, bad), UsageError);
}

TEST(Simplify, OpenBordersStayOnTheirLines) {
  const Mesh grid = test::make_grid(40);
  const SimplifyResult r = simplify_to(grid, 0.05);
  const TopologyInfo info = analyze_topology(r.mesh);
  EXPECT_EQ(info.boundary_loops, 1u);
  // Border positions of the output lie on the square's sides; corners survive.
  for (const Vec3f& p : r.mesh.positions) EXPECT_NEAR(p.z(), 0.0f, 1e-6f);
  int corners = 0;
  auto near = [](float x, float target) { return std::abs(x - target) < 1e-6f; };
  for (const Vec3f& p : r.mesh.positions)
    corners += (near(p.x(), 0) || near(p.x(), 1)) && (near(p.y(), 0) || near(p.y(), 1));
  EXPECT_EQ(corners, 4);
  const SurfaceDistance d = measure_distance(grid, r.mesh);
  EXPECT_LT(d.symmetric.max, 1e-5);  // a plane simplifies exactly

  SimplifyOptions locked;
  locked.lock_border = true;
  const SimplifyResult l = simplify_to(grid, 0.05, locked);
  const TopologyInfo li = analyze_topology(l.mesh);
  EXPECT_EQ(li.boundary_edges, 160u);  // every border edge kept
  EXPECT_EQ(li.boundary_loops, 1u);
  EXPECT_EQ(li.non_manifold_vertices, 0u);
}

TEST(Simplify, ThinBladesKeepTheirEdge) {
  // A sphere flattened two hundredfold: a blade whose two sides meet at a knife edge, where
  // the faces' planes alone would let the edge retreat across the blade for nothing.
  const Mesh sphere = test::make_uv_sphere(48, 96);
  Mesh blade;  // one wedge per position: no seam to hold the edge in place
  blade.positions = sphere.positions;
  for (Vec3f& p : blade.positions) p.z() *= 0.005f;
  blade.wedge_position.resize(blade.positions.size());
  std::iota(blade.wedge_position.begin(), blade.wedge_position.end(), 0u);
  for (size_t t = 0; t < sphere.triangles.size(); ++t) blade.triangles.push_back(sphere.position_triangle(t));
  const SimplifyResult twentieth = simplify_to(blade, 0.05);
  ASSERT_LE(twentieth.mesh.triangles.size(), blade.triangles.size() / 20);
  // Measured: 0.10% of the diagonal; 0.25% without the constraint planes along the edge.
  const SurfaceDistance distance = measure_distance(blade, twentieth.mesh);
  EXPECT_LT(distance.percent(distance.symmetric.max), 0.15);
}

TEST(Simplify, StopsAtTheErrorBoundAndReportsHonestErrors) {
  MESHLOD_REQUIRE_SHARED(path, "stanford_bunny/bun_zipper.ply");
  const Mesh bunny = load_mesh(path);
  const double diagonal = bounding_box(bunny).diagonal();
  SimplifyOptions o;
  o.max_error = 0.001 * diagonal;
  const SimplifyResult r = simplify(bunny, o);
  EXPECT_LE(r.error, o.max_error);
  EXPECT_LT(r.mesh.triangles.size(), bunny.triangles.size() / 4);
  // The reported error and the measured one agree in order of magnitude.
  const SurfaceDistance d = measure_distance(bunny, r.mesh);
  EXPECT_GT(r.error, d.symmetric.rms / 10);
  EXPECT_LT(r.error, d.symmetric.max * 10);
}

TEST(Simplify, ScansKeepTopologyAndReachTargets) {
  for (const char* name :
       {"stanford_bunny/bun_zipper.ply", "cyberware_horse/horse.ply", "stanford_armadillo_libigl/armadillo.obj"}) {
    MESHLOD_REQUIRE_SHARED(path, name);
    const Mesh mesh = load_mesh(path);
    const TopologyInfo before = analyze_topology(mesh);
    for (double ratio : {0.1, 0.01}) {
      const SimplifyResult r = simplify_to(mesh, ratio);
      const TopologyInfo after = analyze_topology(r.mesh);
      const size_t target = size_t(ratio * mesh.triangles.size());
      EXPECT_LE(r.mesh.triangles.size(), target) << name;
      EXPECT_GE(r.mesh.triangles.size(), target * 0.99) << name;
      EXPECT_EQ(after.genus, before.genus) << name;
      EXPECT_EQ(after.boundary_loops, before.boundary_loops) << name;
      EXPECT_EQ(after.non_manifold_edges, 0u) << name;
      // Thin parts (ears, claws) can put a face's closest original point on the other side of
      // the sheet, so the proxy tolerates a handful of faces; a fold would show as many.
      EXPECT_LT(flipped_fraction(mesh, r.mesh), 0.005) << name;
    }
  }
}

TEST(Simplify, DirtyScansSimplifyWithoutNewNonManifoldElements) {
  for (const char* name : {"ggg_angel/Angel.ply", "stanford_dragon/dragon_vrip_res2.ply"}) {
    MESHLOD_REQUIRE_SHARED(path, name);
    const Mesh mesh = load_mesh(path);
    const TopologyInfo before = analyze_topology(mesh);
    const SimplifyResult r = simplify_to(mesh, 0.1);
    const TopologyInfo after = analyze_topology(r.mesh);
    EXPECT_LE(after.non_manifold_edges, before.non_manifold_edges) << name;
    EXPECT_LE(after.non_manifold_vertices, before.non_manifold_vertices) << name;
    EXPECT_LT(r.mesh.triangles.size(), mesh.triangles.size() / 5) << name;
  }
}

// The dragon at its second resolution has 1,489 duplicate faces and 2,534 non-manifold edges:
// unrepaired, the simplifier must leave those spots and stops at 6% of the faces; repaired, it
// goes further, down to the 1,300 pieces (1,224 of them lone triangles) the split leaves;
// with topology change, the pieces go too and it reaches 1%.
TEST(Simplify, RepairedDirtyScanSimplifiesFurther) {
  MESHLOD_REQUIRE_SHARED(path, "stanford_dragon/dragon_vrip_res2.ply");
  Mesh mesh = load_mesh(path);
  const SimplifyResult raw = simplify_to(mesh, 0.04);
  EXPECT_GT(raw.mesh.triangles.size(), mesh.triangles.size() * 0.05);
  const RepairReport repair = repair_mesh(mesh);
  EXPECT_EQ(repair.dropped_duplicates, 1489u);
  const SimplifyResult repaired = simplify_to(mesh, 0.04);
  EXPECT_LT(repaired.mesh.triangles.size(), 0.8 * raw.mesh.triangles.size());
  SimplifyOptions options;
  options.allow_topology_change = true;
  const SimplifyResult changed = simplify_to(mesh, 0.01, options);
  EXPECT_LE(changed.mesh.triangles.size(), std::llround(mesh.triangles.size() * 0.01 * 1.01));
  EXPECT_GE(changed.mesh.triangles.size(), std::llround(mesh.triangles.size() * 0.01 * 0.99));
}

// A lone triangle's edge collapse passes the link condition and, for a small one, costs next
// to nothing (the new point lies in the face's plane), yet the triangle vanishes. Repair
// leaves such pieces where it splits non-manifold spots; they must stay, like every other
// component.
TEST(Simplify, LoneTrianglesStay) {
  Mesh scene = test::make_icosphere(4);
  for (int i = 0; i < 10; ++i) {
    Mesh lone;
    const float x = 1.5f + 0.2f * i;
    lone.positions = {{x, 0, 0}, {x + 0.002f, 0, 0}, {x, 0.002f, 0}};
    lone.wedge_position = {0, 1, 2};
    lone.triangles = {{0, 1, 2}};
    test::append(scene, lone);
  }
  const SimplifyResult r = simplify_to(scene, 0.1);
  EXPECT_EQ(analyze_topology(r.mesh).connected_components, 11u);
}

// `mesh` simplified to `target` triangles with its topology kept, which must stop above twice
// the target, and with topology change, which must reach it within 1% and add no
// non-manifold element.
std::pair<SimplifyResult, SimplifyResult> kept_and_changed(const Mesh& mesh, size_t target) {
  SimplifyOptions options;
  options.target_triangles = target;
  SimplifyResult kept = simplify(mesh, options);
  EXPECT_GT(kept.mesh.triangles.size(), 2 * target);
  options.allow_topology_change = true;
  SimplifyResult changed = simplify(mesh, options);
  EXPECT_LE(changed.mesh.triangles.size(), target);
  EXPECT_GE(changed.mesh.triangles.size(), 0.99 * target);
  const TopologyInfo after = analyze_topology(changed.mesh);
  EXPECT_EQ(after.non_manifold_edges, 0u);
  EXPECT_EQ(after.non_manifold_vertices, 0u);
  return {std::move(kept), std::move(changed)};
}

// A sphere with about 200 holes of one face each, no two touching: such borders are already
// three edges, which the link condition never lets shrink, so 1% of the faces is out of reach
// unless the holes close.
TEST(Simplify, TopologyChangeClosesHolesToReachTheTarget) {
  Mesh holed = test::make_icosphere(5);
  std::vector<Triangle> kept;
  std::vector<char> near_a_hole(holed.positions.size(), 0);
  for (size_t f = 0; f < holed.triangles.size(); ++f) {
    const Triangle& t = holed.triangles[f];
    if (f % 100 == 0 && !near_a_hole[t[0]] && !near_a_hole[t[1]] && !near_a_hole[t[2]]) {
      for (uint32_t p : t) near_a_hole[p] = 1;
      continue;
    }
    kept.push_back(t);
  }
  holed.triangles = kept;
  const TopologyInfo before = analyze_topology(holed);
  ASSERT_GT(before.boundary_loops, 150u);
  ASSERT_EQ(before.non_manifold_vertices, 0u);
  const SimplifyResult r = kept_and_changed(holed, holed.triangles.size() / 100).second;
  const TopologyInfo after = analyze_topology(r.mesh);
  EXPECT_EQ(after.inconsistently_oriented_edges, 0u);
  EXPECT_LT(after.boundary_loops, before.boundary_loops / 10);
  const SurfaceDistance d = measure_distance(holed, r.mesh);
  EXPECT_LT(d.percent(d.symmetric.max), 5.0);
}

// A unit sphere with 40 specks (icospheres of radius 0.005) just above it, and one more far
// away: each speck keeps at least a tetrahedron, 164 faces in all, so 2% of the faces (166)
// leaves the sphere almost nothing unless the near specks go; the far one is no debris.
TEST(Simplify, TopologyChangeRemovesTheSmallestComponents) {
  Mesh scene = test::make_icosphere(4);
  const Mesh speck = test::make_icosphere(1);
  for (int i = 0; i <= 40; ++i) {
    Mesh s = speck;
    const Vec3f centre = i < 40 ? Vec3f(1.01f * scene.positions[37 * i]) : Vec3f(0, 0, 3);
    for (Vec3f& p : s.positions) p = centre + 0.005f * p;
    test::append(scene, s);
  }
  const size_t target = scene.triangles.size() / 50;
  SimplifyOptions options;
  options.target_triangles = target;
  EXPECT_EQ(analyze_topology(simplify(scene, options).mesh).connected_components, 42u);
  options.allow_topology_change = true;
  const SimplifyResult r = simplify(scene, options);
  EXPECT_LE(r.mesh.triangles.size(), target);
  EXPECT_GE(r.mesh.triangles.size(), 0.99 * target);
  const TopologyInfo after = analyze_topology(r.mesh);
  EXPECT_EQ(after.connected_components, 2u);
  EXPECT_TRUE(after.is_closed_manifold());
  size_t sphere_faces = 0;
  for (size_t t = 0; t < r.mesh.triangles.size(); ++t) sphere_faces += r.mesh.corner_position(t, 0).norm() < 2;
  EXPECT_GE(sphere_faces, target - 8);
  // Specks four times as large, 0.05 above the sphere, are no debris at 1%: the collapses
  // go as far as they can, then the specks go, cheapest first, until the target is met, and
  // the removed faces stay out of the output.
  Mesh crowded = test::make_icosphere(4);
  for (int i = 0; i < 40; ++i) {
    Mesh s = speck;
    const Vec3f centre(1.07f * std::cos(0.157f * i), 1.07f * std::sin(0.157f * i), 0);
    for (Vec3f& p : s.positions) p = centre + 0.02f * p;
    test::append(crowded, s);
  }
  options.target_triangles = crowded.triangles.size() / 100;
  const SimplifyResult lower = simplify(crowded, options);
  EXPECT_LE(lower.mesh.triangles.size(), options.target_triangles);
  EXPECT_LT(analyze_topology(lower.mesh).connected_components, 41u);
  options.target_triangles = target;
  // Bounded by an error smaller than a speck, nothing is removed.
  options.max_error = 0.01;
  const SimplifyResult bounded = simplify(scene, options);
  EXPECT_EQ(analyze_topology(bounded.mesh).connected_components, 42u);
}

// The angel has 199 holes and 109 non-manifold positions: with topology kept, repair and the
// collapses stop at three times the 1% target; with topology change it reaches the target,
// closer to the scan than the level that kept every hole.
TEST(Simplify, TopologyChangeTakesADirtyScanToItsTarget) {
  MESHLOD_REQUIRE_SHARED(path, "ggg_angel/Angel.ply");
  Mesh angel = load_mesh(path);
  repair_mesh(angel);
  const auto [kept, changed] = kept_and_changed(angel, angel.triangles.size() / 100);
  EXPECT_LT(measure_distance(angel, changed.mesh).symmetric.rms, measure_distance(angel, kept.mesh).symmetric.rms);
}

// A plate of 9 x 9 x 2 voxels with 16 square holes through it, as its voxels' outer faces:
// a closed 2-manifold of genus 16, each hole's wall a tube of four edges round.
Mesh drilled_plate() {
  auto solid = [](int x, int y, int z) {
    return x >= 0 && x < 9 && y >= 0 && y < 9 && z >= 0 && z < 2 && !(x % 2 == 1 && y % 2 == 1 && x < 8 && y < 8);
  };
  Mesh plate;
  std::map<std::array<int, 3>, uint32_t> corner_index;
  auto corner = [&](std::array<int, 3> c) {
    const auto [it, fresh] = corner_index.emplace(c, uint32_t(plate.positions.size()));
    if (fresh) plate.positions.push_back(Vec3f(float(c[0]), float(c[1]), float(c[2])));
    return it->second;
  };
  for (int x = 0; x < 9; ++x)
    for (int y = 0; y < 9; ++y)
      for (int z = 0; z < 2; ++z) {
        if (!solid(x, y, z)) continue;
        for (int axis = 0; axis < 3; ++axis)
          for (int side : {-1, 1}) {
            std::array<int, 3> next{x, y, z};
            next[axis] += side;
            if (solid(next[0], next[1], next[2])) continue;
            // The face's corners in (u, w), u and w the axes after `axis`: counter-clockwise
            // seen from +axis, so reversed on the minus side.
            const int u = (axis + 1) % 3, w = (axis + 2) % 3;
            std::array<uint32_t, 4> quad;
            const int square[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
            for (int k = 0; k < 4; ++k) {
              std::array<int, 3> c{x, y, z};
              c[axis] += side > 0;
              c[u] += square[side > 0 ? k : 3 - k][0], c[w] += square[side > 0 ? k : 3 - k][1];
              quad[k] = corner(c);
            }
            plate.triangles.push_back({quad[0], quad[1], quad[2]});
            plate.triangles.push_back({quad[0], quad[2], quad[3]});
          }
      }
  plate.wedge_position.resize(plate.positions.size());
  std::iota(plate.wedge_position.begin(), plate.wedge_position.end(), 0u);
  // Smooth normals and a planar UV map, one wedge per position: the cuts copy both.
  plate.normals.assign(plate.positions.size(), Vec3f::Zero());
  for (size_t t = 0; t < plate.triangles.size(); ++t) {
    const Vec3f n = (plate.corner_position(t, 1) - plate.corner_position(t, 0))
                        .cross(plate.corner_position(t, 2) - plate.corner_position(t, 0));
    for (uint32_t w : plate.triangles[t]) plate.normals[w] += n;
  }
  for (Vec3f& n : plate.normals) n.normalize();
  for (const Vec3f& p : plate.positions) plate.uvs[0].push_back(Vec2f(p.x() / 9, p.y() / 9));
  return plate;
}

// With topology change, a loop of three edges round a handle is cut and each side closed:
// the drilled plate goes below what genus 16 allows, and the coral (genus 387) reaches 1% and
// is closer to itself at 10%, where its handles had taken the triangles the surface needed.
TEST(Simplify, TopologyChangeCutsHandles) {
  const Mesh plate = drilled_plate();
  const TopologyInfo before = analyze_topology(plate);
  ASSERT_TRUE(before.is_closed_manifold());
  ASSERT_EQ(before.genus, 16);
  const SimplifyResult changed = kept_and_changed(plate, 60).second;
  const TopologyInfo after = analyze_topology(changed.mesh);
  EXPECT_TRUE(after.is_closed_manifold());
  EXPECT_EQ(after.inconsistently_oriented_edges, 0u);
  EXPECT_LT(after.genus.value_or(16), 16);
  EXPECT_GT(changed.handles_cut, 0u);
  ASSERT_EQ(changed.mesh.normals.size(), changed.mesh.wedge_count());
  ASSERT_EQ(changed.mesh.uvs[0].size(), changed.mesh.wedge_count());
  for (size_t w = 0; w < changed.mesh.wedge_count(); ++w) {
    EXPECT_NEAR(changed.mesh.normals[w].norm(), 1.0f, 1e-4f);
    EXPECT_TRUE((changed.mesh.uvs[0][w].array() >= 0).all() && (changed.mesh.uvs[0][w].array() <= 1).all());
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    SimplifyOptions options;
    options.target_triangles = 60;
    options.allow_topology_change = true;
    const SimplifyResult one = simplify(plate, options);
    EXPECT_EQ(one.mesh.positions, changed.mesh.positions);
    EXPECT_EQ(one.mesh.triangles, changed.mesh.triangles);
    EXPECT_EQ(one.mesh.normals, changed.mesh.normals);
  }

  MESHLOD_REQUIRE_SHARED(path, "smithsonian_usnm1145291/usnm_1145291_vcolor_DERIVED.ply");
  Mesh coral = load_mesh(path);
  repair_mesh(coral);
  const long genus = analyze_topology(coral).genus.value_or(0);
  const SimplifyResult tiny = kept_and_changed(coral, coral.triangles.size() / 100).second;
  const TopologyInfo coarse = analyze_topology(tiny.mesh);
  EXPECT_LT(coarse.genus.value_or(genus), genus / 4);
  EXPECT_GT(tiny.handles_cut, size_t(genus / 2));
  EXPECT_EQ(coarse.inconsistently_oriented_edges, 0u);
  EXPECT_EQ(tiny.mesh.colors.size(), tiny.mesh.wedge_count());
  const SurfaceDistance tiny_distance = measure_distance(coral, tiny.mesh);
  EXPECT_LT(tiny_distance.percent(tiny_distance.symmetric.max), 10.0);
  SimplifyOptions options;
  options.target_triangles = coral.triangles.size() / 10;
  const double kept_rms = measure_distance(coral, simplify(coral, options).mesh).symmetric.rms;
  options.allow_topology_change = true;
  EXPECT_LT(measure_distance(coral, simplify(coral, options).mesh).symmetric.rms, 0.7 * kept_rms);
}

TEST(Simplify, SameOutputForAnyThreadCount) {
  MESHLOD_REQUIRE_SHARED(path, "lee_perry_smith/LeePerrySmith.obj");
  const Mesh head = load_mesh(path);
  const auto [one, two] = on_one_and_two_threads(head, 0.1);
  EXPECT_EQ(one.mesh.positions, two.mesh.positions);
  EXPECT_EQ(one.mesh.triangles, two.mesh.triangles);
  EXPECT_EQ(one.mesh.uvs[0], two.mesh.uvs[0]);
  EXPECT_EQ(one.mesh.normals, two.mesh.normals);
  EXPECT_EQ(one.error, two.error);
}

// A mesh of 65,536 positions or more collapses block by block, the blocks in parallel
// (simplify.cpp, collapse_in_blocks). Three of about 100k positions (three blocks each): a
// torus (positions only), a UV sphere (normals and UVs, whose seam corners at the poles wait
// for the collapses in order) and a bumpy open sheet (a border, which slides). The same output
// on one thread and on two, the same topology, seams closed, at the target.
TEST(Simplify, LargeMeshesCollapseInBlocksTheSameOnAnyThreadCount) {
  const Mesh sheet = [] {
    Mesh grid = test::make_grid(320);
    for (Vec3f& p : grid.positions) p.z() = 0.05f * std::sin(7 * p.x()) * std::cos(5 * p.y());
    return grid;
  }();
  const Mesh torus = test::make_torus(448, 224), sphere = test::make_uv_sphere(256, 400);
  for (const Mesh* mesh : {&torus, &sphere, &sheet}) {
    ASSERT_GE(mesh->positions.size(), 3u * 32768);
    const TopologyInfo before = analyze_topology(*mesh);
    const auto [one, two] = on_one_and_two_threads(*mesh, 0.05);
    EXPECT_EQ(one.mesh.positions, two.mesh.positions);
    EXPECT_EQ(one.mesh.triangles, two.mesh.triangles);
    EXPECT_EQ(one.mesh.uvs[0], two.mesh.uvs[0]);
    EXPECT_EQ(one.mesh.normals, two.mesh.normals);
    EXPECT_EQ(one.error, two.error);
    const TopologyInfo after = analyze_topology(two.mesh);
    EXPECT_EQ(after.boundary_loops, before.boundary_loops);
    EXPECT_EQ(after.non_manifold_edges, 0u);
    EXPECT_EQ(after.genus, before.genus);
    EXPECT_EQ(after.inconsistently_oriented_edges, 0u);
    const size_t target = size_t(0.05 * mesh->triangles.size());
    EXPECT_LE(two.mesh.triangles.size(), target);
    EXPECT_GE(two.mesh.triangles.size(), target * 0.99);
  }
  // With an error bound and no target, every batch collapses in blocks, to the last one.
  SimplifyOptions bounded;
  bounded.max_error = 1e-3;
  SimplifyResult results[2];
  for (int threads : {1, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    results[threads - 1] = simplify(torus, bounded);
  }
  EXPECT_EQ(results[0].mesh.positions, results[1].mesh.positions);
  EXPECT_EQ(results[0].mesh.triangles, results[1].mesh.triangles);
  EXPECT_LT(results[1].mesh.triangles.size(), torus.triangles.size() / 10);
  EXPECT_LE(results[1].error, 1e-3);
}

// The same mesh with its positions, wedges and triangles listed in a random order (wedges one
// per position, in the positions' numbering, stay so). Normals, UVs of set 0 and colours only.
Mesh shuffled(const Mesh& mesh, uint32_t seed) {
  EXPECT_TRUE(mesh.uvs[1].empty() && mesh.triangle_material.empty());
  std::mt19937 random(seed);
  auto permutation = [&](size_t n) {  // per new index, the old one
    std::vector<uint32_t> order(n);
    std::iota(order.begin(), order.end(), 0u);
    std::shuffle(order.begin(), order.end(), random);
    return order;
  };
  std::vector<uint32_t> identity(mesh.positions.size());
  std::iota(identity.begin(), identity.end(), 0u);
  const std::vector<uint32_t> position = permutation(mesh.positions.size()),
                              triangle = permutation(mesh.triangles.size());
  const std::vector<uint32_t> wedge = mesh.wedge_position == identity ? position : permutation(mesh.wedge_count());
  std::vector<uint32_t> new_position(position.size()), new_wedge(wedge.size());
  for (uint32_t i = 0; i < position.size(); ++i) new_position[position[i]] = i;
  for (uint32_t i = 0; i < wedge.size(); ++i) new_wedge[wedge[i]] = i;
  Mesh out = mesh;
  for (uint32_t i = 0; i < position.size(); ++i) out.positions[i] = mesh.positions[position[i]];
  for (uint32_t i = 0; i < wedge.size(); ++i) {
    out.wedge_position[i] = new_position[mesh.wedge_position[wedge[i]]];
    if (mesh.has_normals()) out.normals[i] = mesh.normals[wedge[i]];
    if (mesh.has_uvs()) out.uvs[0][i] = mesh.uvs[0][wedge[i]];
    if (mesh.has_colors()) out.colors[i] = mesh.colors[wedge[i]];
  }
  for (uint32_t i = 0; i < triangle.size(); ++i)
    for (int k = 0; k < 3; ++k) out.triangles[i][k] = new_wedge[mesh.triangles[triangle[i]][k]];
  return out;
}

// The largest distance from an input position to the output position it maps to.
double largest_move(const Mesh& input, const SimplifyResult& r) {
  double largest = 0;
  for (uint32_t p = 0; p < input.positions.size(); ++p)
    largest = std::max<double>(largest, (input.positions[p] - r.mesh.positions[r.position_map[p]]).norm());
  return largest;
}

// A mesh listed in no spatial order is numbered anew before it is simplified (simplify.cpp,
// prepare): a shuffled torus (positions only), the same torus with a colour per position
// (wedges that follow the positions, with attributes) and a shuffled UV sphere (normals, UVs
// and seams) reach the target with errors close to those of their ordered selves, keep their
// topology and attributes, and give the same output on one thread and on two. Each output
// face's corners are what its origin's corners map to. An ordered mesh keeps its numbering:
// its faces come out in their input order.
TEST(Simplify, MeshesInNoSpatialOrderSimplifyAsWell) {
  const Mesh torus = test::make_torus(224, 112), sphere = test::make_uv_sphere(128, 200);
  // A linear ramp, which the attribute quadrics keep exactly wherever the vertices go.
  auto ramp = [](const Vec3f& p) { return Vec4f(0.5f + 0.3f * p.x(), 0.5f + 0.3f * p.y(), 0.5f + p.z(), 1.0f); };
  const Mesh coloured_torus = [&] {
    Mesh coloured = torus;
    for (const Vec3f& p : torus.positions) coloured.colors.push_back(ramp(p));
    return coloured;
  }();
  for (const Mesh* mesh : {&torus, &coloured_torus, &sphere}) {
    const Mesh input = shuffled(*mesh, 7);
    const SimplifyResult ordered = simplify_to(*mesh, 0.05);
    EXPECT_TRUE(std::is_sorted(ordered.triangle_origin.begin(), ordered.triangle_origin.end()));
    const auto [one, two] = on_one_and_two_threads(input, 0.05);
    EXPECT_FALSE(std::is_sorted(two.triangle_origin.begin(), two.triangle_origin.end()));
    EXPECT_EQ(one.mesh.positions, two.mesh.positions);
    EXPECT_EQ(one.mesh.triangles, two.mesh.triangles);
    EXPECT_EQ(one.mesh.uvs[0], two.mesh.uvs[0]);
    EXPECT_EQ(one.mesh.normals, two.mesh.normals);
    const SimplifyResult& r = two;
    const size_t target = size_t(0.05 * mesh->triangles.size());
    EXPECT_LE(r.mesh.triangles.size(), target);
    EXPECT_GE(r.mesh.triangles.size(), target * 0.99);
    const TopologyInfo before = analyze_topology(*mesh), after = analyze_topology(r.mesh);
    EXPECT_EQ(after.genus, before.genus);
    EXPECT_EQ(after.boundary_edges, 0u);
    EXPECT_EQ(after.non_manifold_edges, 0u);
    EXPECT_EQ(after.inconsistently_oriented_edges, 0u);
    const SurfaceDistance d = measure_distance(input, r.mesh), d_ordered = measure_distance(*mesh, ordered.mesh);
    EXPECT_LT(d.symmetric.max, 1.5 * d_ordered.symmetric.max);
    EXPECT_LT(std::max(d.a_to_b.stats.rms, d.b_to_a.stats.rms),
              1.2 * std::max(d_ordered.a_to_b.stats.rms, d_ordered.b_to_a.stats.rms));
    ASSERT_EQ(r.position_map.size(), input.positions.size());
    for (uint32_t p : r.position_map) ASSERT_LT(p, r.mesh.positions.size());
    EXPECT_LT(largest_move(input, r), 2 * largest_move(*mesh, ordered));
    ASSERT_EQ(r.triangle_origin.size(), r.mesh.triangles.size());
    for (size_t t = 0; t < r.mesh.triangles.size(); ++t) {
      ASSERT_LT(r.triangle_origin[t], input.triangles.size());
      const Triangle origin = input.position_triangle(r.triangle_origin[t]);
      EXPECT_EQ(r.mesh.position_triangle(t),
                (Triangle{r.position_map[origin[0]], r.position_map[origin[1]], r.position_map[origin[2]]}));
    }
    if (mesh == &sphere) {
      const auto [mean, worst] = texture_error(sphere, r.mesh);
      EXPECT_LT(mean, 0.01);
      EXPECT_LT(worst, 0.06);
      for (uint32_t w = 0; w < r.mesh.wedge_count(); ++w)
        EXPECT_GT(r.mesh.normals[w].dot(r.mesh.positions[r.mesh.wedge_position[w]].normalized()), 0.99f);
    }
    if (mesh == &coloured_torus) {
      ASSERT_EQ(r.mesh.colors.size(), r.mesh.wedge_count());
      for (uint32_t w = 0; w < r.mesh.wedge_count(); ++w)
        EXPECT_LT((r.mesh.colors[w] - ramp(r.mesh.positions[r.mesh.wedge_position[w]])).norm(), 0.01f);
    }
  }
}

// With topology change, the loops that block collapses are noted per block and taken in
// block order: the repaired half-resolution dragon (about 100k positions) flattens the tips
// that loops of three edges pinch off and reaches 1% the same way on one thread and on two.
// So does the same dragon shuffled, numbered anew (see MeshesInNoSpatialOrderSimplifyAsWell),
// with no non-manifold edge, and most output faces' corners what their origins' map to (the
// faces that close loops stand for one of the loop's faces).
TEST(Simplify, TopologyChangeInBlocksTheSameOnAnyThreadCount) {
  MESHLOD_REQUIRE_SHARED(path, "stanford_dragon/dragon_vrip_res2.ply");
  const Mesh dragon = [&] {
    Mesh scan = load_mesh(path);
    repair_mesh(scan);
    return scan;
  }();
  ASSERT_GE(dragon.positions.size(), 3u * 32768);
  SimplifyOptions options;
  options.allow_topology_change = true;
  const Mesh shuffled_dragon = shuffled(dragon, 11);
  for (const Mesh* input : {&dragon, &shuffled_dragon}) {
    const auto [one, two] = on_one_and_two_threads(*input, 0.01, options);
    EXPECT_EQ(one.mesh.positions, two.mesh.positions);
    EXPECT_EQ(one.mesh.triangles, two.mesh.triangles);
    EXPECT_EQ(one.triangle_origin, two.triangle_origin);
    EXPECT_EQ(one.handles_cut, two.handles_cut);
    EXPECT_EQ(one.error, two.error);
    EXPECT_GT(two.tips_flattened, 0u);
    EXPECT_LE(two.mesh.triangles.size(), size_t(0.01 * input->triangles.size()));
    EXPECT_EQ(analyze_topology(two.mesh).non_manifold_edges, 0u);
    ASSERT_EQ(two.triangle_origin.size(), two.mesh.triangles.size());
    size_t mapped = 0;
    for (size_t t = 0; t < two.mesh.triangles.size(); ++t) {
      const Triangle origin = input->position_triangle(two.triangle_origin[t]);
      mapped += two.mesh.position_triangle(t) ==
                Triangle{two.position_map[origin[0]], two.position_map[origin[1]], two.position_map[origin[2]]};
    }
    EXPECT_GT(mapped, two.mesh.triangles.size() * 9 / 10);
  }
}

TEST(Simplify, ChainLevelsDecreaseAndAccumulate) {
  const Mesh sphere = test::make_icosphere(5);
  const std::vector<ChainLevel> chain = simplify_chain(sphere, halving_levels(0.05), {});
  ASSERT_EQ(chain.size(), 4u);  // 0.5, 0.25, 0.125, 0.0625
  for (size_t i = 1; i < chain.size(); ++i) {
    EXPECT_LT(chain[i].result.mesh.triangles.size(), chain[i - 1].result.mesh.triangles.size());
    EXPECT_GE(chain[i].accumulated_error, chain[i - 1].accumulated_error);
  }
  EXPECT_THROW(check_levels({{0.5, 0}, {0.6, 0}}), UsageError);
  EXPECT_THROW(check_levels({{0, 0}}), UsageError);
  EXPECT_THROW(check_levels({{1.5, 0}}), UsageError);
}

TEST(Simplify, ProvenanceMapsEveryInputPosition) {
  const Mesh torus = test::make_torus(48, 24);
  const SimplifyResult r = simplify_to(torus, 0.1);
  ASSERT_EQ(r.position_map.size(), torus.positions.size());
  for (uint32_t p : r.position_map) EXPECT_LT(p, r.mesh.positions.size());
  ASSERT_EQ(r.triangle_origin.size(), r.mesh.triangles.size());
  for (uint32_t t : r.triangle_origin) EXPECT_LT(t, torus.triangles.size());
}

// Faces that repeat a position are dropped before anything else; the origins of the others
// still count them, wherever they were: first, in the middle or last.
TEST(Simplify, TriangleOriginsCountTheDroppedFaces) {
  const Mesh torus = test::make_torus(48, 24);
  Mesh input = torus;
  input.triangles.clear();
  std::vector<uint32_t> kept;  // each torus face's index in the input
  const Triangle repeats{0, 0, 1};
  input.triangles = {repeats, repeats};
  for (size_t t = 0; t < torus.triangles.size(); ++t) {
    if (t == torus.triangles.size() / 2) input.triangles.push_back(repeats);
    kept.push_back(static_cast<uint32_t>(input.triangles.size()));
    input.triangles.push_back(torus.triangles[t]);
  }
  input.triangles.push_back(repeats);
  SimplifyOptions every_face;
  every_face.target_triangles = torus.triangles.size();
  const SimplifyResult whole = simplify(input, every_face);
  EXPECT_EQ(whole.mesh.triangles.size(), torus.triangles.size());
  EXPECT_EQ(whole.triangle_origin, kept);
  SimplifyOptions a_tenth;
  a_tenth.target_triangles = torus.triangles.size() / 10;
  const SimplifyResult tenth = simplify(torus, a_tenth), tenth_of_input = simplify(input, a_tenth);
  // The same collapses: each origin is the torus face's, moved by the faces before it.
  ASSERT_EQ(tenth_of_input.triangle_origin.size(), tenth.triangle_origin.size());
  for (size_t t = 0; t < tenth.triangle_origin.size(); ++t)
    EXPECT_EQ(tenth_of_input.triangle_origin[t], kept[tenth.triangle_origin[t]]);
}

// A bumpy sphere: detail at several scales, which a coarse level can only approximate.
Mesh bumpy_sphere() {
  Mesh m = test::make_icosphere(5);
  for (Vec3f& p : m.positions)
    p *= 1 + 0.08f * std::sin(5 * p.x()) * std::sin(5 * p.y()) * std::sin(5 * p.z()) + 0.03f * std::sin(13 * p.x());
  return m;
}

TEST(Simplify, FitLowersTheDistanceAndKeepsTheSurface) {
  const Mesh sphere = bumpy_sphere();
  SimplifyOptions fit;
  fit.fit_iterations = 3;
  const SimplifyResult plain = simplify_to(sphere, 0.03), fitted = simplify_to(sphere, 0.03, fit);
  // Only positions move: the same triangles, a closed manifold facing the same way.
  EXPECT_EQ(fitted.mesh.triangles, plain.mesh.triangles);
  EXPECT_NE(fitted.mesh.positions, plain.mesh.positions);
  const TopologyInfo info = analyze_topology(fitted.mesh);
  EXPECT_TRUE(info.is_closed_manifold());
  EXPECT_EQ(info.genus, 0);
  EXPECT_EQ(flipped_fraction(sphere, fitted.mesh), 0.0);
  for (size_t t = 0; t < plain.mesh.triangles.size(); ++t)  // never folded over: at most 90 degrees
    EXPECT_GE(triangle_area_vector(fitted.mesh, t).normalized().dot(triangle_area_vector(plain.mesh, t).normalized()),
              -1e-4f);
  const SurfaceDistance before = measure_distance(sphere, plain.mesh), after = measure_distance(sphere, fitted.mesh);
  // Measured: RMS 2% lower (the smooth bumps leave the collapses little to correct), the
  // maximum 32% lower.
  EXPECT_LT(after.symmetric.rms, 0.99 * before.symmetric.rms);
  EXPECT_LT(after.symmetric.max, 0.8 * before.symmetric.max);
  // A round never takes a vertex farther from the original than the two surfaces were apart
  // (5% for the correspondences that the measure's samples may miss).
  Mesh one_round = plain.mesh;
  SurfaceFitter(sphere).fit(one_round, false, 1);
  const SurfaceQuery query(sphere);
  for (const Vec3f& p : one_round.positions) EXPECT_LE(query.closest_point(p).distance, 1.05 * before.symmetric.max);
}

// An original of 40k triangles is searched in 10 runs of nearby triangles, one run's tree at
// a time (the fit's memory): the fit still lowers both distances, gives the same result for
// any thread count, and takes no vertex farther off than the surfaces were apart.
TEST(Simplify, FitSearchesALargeOriginalInRuns) {
  Mesh torus = test::make_torus(200, 100);
  for (Vec3f& p : torus.positions) p *= 1 + 0.03f * std::sin(13 * p.x()) * std::sin(11 * p.y());
  const SimplifyResult plain = simplify_to(torus, 0.05);
  SimplifyOptions fitted;
  fitted.fit_iterations = 3;
  const auto [one, two] = on_one_and_two_threads(torus, 0.05, fitted);
  EXPECT_EQ(one.mesh.positions, two.mesh.positions);
  const SurfaceDistance before = measure_distance(torus, plain.mesh), after = measure_distance(torus, one.mesh);
  // Measured: RMS 3% lower (smooth bumps, as on the sphere above), the maximum 19% lower.
  EXPECT_LT(after.symmetric.rms, 0.99 * before.symmetric.rms);
  EXPECT_LT(after.symmetric.max, 0.9 * before.symmetric.max);
  // As on the sphere: 5% for the correspondences that the measure's samples may miss.
  const SurfaceQuery query(torus);
  for (const Vec3f& p : one.mesh.positions) EXPECT_LE(query.closest_point(p).distance, 1.05 * before.symmetric.max);
}

// The fit's search of the original a run of nearby triangles at a time finds what one tree of
// the whole mesh finds, for points on vertices, near the surface and far off, with and without
// a limit: the same distances, a triangle at that distance, nothing where nothing is closer
// than the limit, and no change where the limit is negative.
TEST(SurfaceRuns, FindWhatOneTreeOfTheWholeMeshFinds) {
  Mesh torus = test::make_torus(200, 100);  // 40k triangles: 10 runs
  const Vec3f offset(1000, -500, 250);      // off the origin, as scans often are
  for (Vec3f& p : torus.positions) p += offset;
  const SurfaceRuns runs(torus);
  const SurfaceQuery whole(torus);
  std::mt19937 random(5);
  std::uniform_real_distribution<float> unit(-1, 1);
  auto vertex = [&] { return torus.positions[random() % torus.positions.size()]; };
  std::vector<Vec3f> points;
  std::vector<float> limits;
  for (int i = 0; i < 3000; ++i) {
    const Vec3f direction(unit(random), unit(random), unit(random));
    switch (i % 4) {
      case 0:
        points.push_back(vertex());
        break;
      case 1:
        points.push_back(vertex() + 0.05f * direction);
        break;
      case 2:
        points.push_back(offset + Vec3f(1.5f * unit(random), 1.5f * unit(random), 0.5f * unit(random)));
        break;
      default:
        points.push_back(offset + 10.0f * direction);
        break;
    }
    limits.push_back(i % 3 == 0 ? INFINITY : i % 3 == 1 ? 0.05f * (1 + unit(random)) : -1.0f);
  }
  std::vector<Correspondence> found(points.size(), Correspondence{7, 1.0f});
  runs.closest([&](size_t i) { return points[i]; }, limits, found);
  auto distance_to = [&](uint32_t t, const Vec3f& p) { return test::distance_to_triangle(torus, t, p); };
  size_t searched = 0, none = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    if (limits[i] < 0) {
      EXPECT_EQ(found[i].triangle, 7u) << i;
      continue;
    }
    ++searched;
    const SurfacePoint expected = whole.closest_point(points[i], limits[i]);
    const float exact = whole.closest_point(points[i]).distance;
    if (std::abs(exact - limits[i]) < 1e-5f) continue;  // a tie with the limit: either answer
    if (!expected.valid()) {
      EXPECT_EQ(found[i].triangle, UINT32_MAX) << i;
      none += found[i].triangle == UINT32_MAX;
      continue;
    }
    ASSERT_NE(found[i].triangle, UINT32_MAX) << i;
    EXPECT_NEAR(found[i].distance, expected.distance, 1e-5) << i;
    EXPECT_NEAR(distance_to(found[i].triangle, points[i]), found[i].distance, 1e-4) << i;
  }
  EXPECT_EQ(searched, 2000u);
  EXPECT_GT(none, 100u);  // the limits left some points with nothing closer
}

// One triangle, and one whose corners coincide (a box of no size), in one run each.
TEST(SurfaceRuns, FindTheOneTriangleAndTheOnePoint) {
  for (const float size : {1.0f, 0.0f}) {
    Mesh mesh;
    mesh.positions = {{2, 3, 4}, {2 + size, 3, 4}, {2, 3 + size, 4}};
    mesh.wedge_position = {0, 1, 2};
    mesh.triangles = {{0, 1, 2}};
    const SurfaceRuns runs(mesh);
    const SurfaceQuery whole(mesh);
    const std::vector<Vec3f> points = {{2.2f, 3.2f, 5}, {7, 8, 9}, {2, 3, 4}};
    std::vector<Correspondence> found(points.size());
    runs.closest([&](size_t i) { return points[i]; }, std::vector<float>(points.size(), INFINITY), found);
    for (size_t i = 0; i < points.size(); ++i) {
      EXPECT_EQ(found[i].triangle, 0u) << size << " " << i;
      EXPECT_NEAR(found[i].distance, whole.closest_point(points[i]).distance, 1e-6) << size << " " << i;
    }
  }
}

// The same shape in millimetres or in kilometres fits to the same shape: the solve stops at a
// residual relative to the round's step, not to the positions (where a locked border's rows
// of weight 1 would dwarf the others, weighted by area, in small units).
TEST(Simplify, FitDoesNotDependOnUnits) {
  Mesh grid = test::make_grid(40);
  for (Vec3f& p : grid.positions) p.z() = 0.05f * std::sin(9 * p.x()) * std::sin(7 * p.y());
  SimplifyOptions locked;
  locked.lock_border = true;
  const Mesh lod = simplify_to(grid, 0.1, locked).mesh;
  auto fitted_at = [&](float scale) {
    Mesh original = grid, level = lod;
    for (Vec3f& p : original.positions) p *= scale;
    for (Vec3f& p : level.positions) p *= scale;
    SurfaceFitter(original).fit(level, /*lock_border=*/true, 3);
    for (Vec3f& p : level.positions) p /= scale;
    return level;
  };
  const Mesh metres = fitted_at(1.0f), millimetres = fitted_at(1e-3f), kilometres = fitted_at(1e3f);
  float moved = 0;
  for (size_t p = 0; p < lod.positions.size(); ++p) {
    moved = std::max(moved, (metres.positions[p] - lod.positions[p]).norm());
    EXPECT_LT((millimetres.positions[p] - metres.positions[p]).norm(), 1e-5f) << p;
    EXPECT_LT((kilometres.positions[p] - metres.positions[p]).norm(), 1e-5f) << p;
  }
  EXPECT_GT(moved, 1e-3f);  // the fit did move vertices
}

TEST(Simplify, FitKeepsLockedBordersAndIsDeterministic) {
  Mesh grid = test::make_grid(40);
  for (Vec3f& p : grid.positions) p.z() = 0.05f * std::sin(9 * p.x()) * std::sin(7 * p.y());
  SimplifyOptions locked;
  locked.lock_border = true;
  const SimplifyResult plain = simplify_to(grid, 0.1, locked);
  locked.fit_iterations = 3;
  const auto [one, two] = on_one_and_two_threads(grid, 0.1, locked);
  EXPECT_EQ(one.mesh.positions, two.mesh.positions);
  // Border positions (on edges with one face) stay exactly where the collapses left them.
  std::map<std::pair<uint32_t, uint32_t>, int> edge_faces;
  for (size_t t = 0; t < plain.mesh.triangles.size(); ++t) {
    const Triangle c = plain.mesh.position_triangle(t);
    for (int k = 0; k < 3; ++k) ++edge_faces[std::minmax(c[k], c[(k + 1) % 3])];
  }
  std::set<uint32_t> border;
  for (const auto& [edge, faces] : edge_faces)
    if (faces == 1) border.insert({edge.first, edge.second});
  EXPECT_EQ(border.size(), 160u);
  size_t moved = 0;
  for (size_t p = 0; p < plain.mesh.positions.size(); ++p) {
    if (border.count(uint32_t(p))) {
      EXPECT_EQ(one.mesh.positions[p], plain.mesh.positions[p]);
    }
    moved += one.mesh.positions[p] != plain.mesh.positions[p];
  }
  EXPECT_GT(moved, 0u);
  // On this smooth grid the collapses leave the RMS little to correct (measured: within 0.4%
  // either way). The maximum of one small output moves by a fifth from one target to the
  // next, fitted or not (measured at 9%, 10% and 11%: 0.87x, 0.93x and 0.81x): each lower,
  // the three together by more than a tenth (0.87x).
  double max_ratios = 1;
  for (double ratio : {0.09, 0.1, 0.11}) {
    SimplifyOptions options = locked;
    options.fit_iterations = 0;
    const Mesh unfitted = simplify_to(grid, ratio, options).mesh;
    options.fit_iterations = 3;
    const Mesh fitted = simplify_to(grid, ratio, options).mesh;
    const SurfaceDistance before = measure_distance(grid, unfitted), after = measure_distance(grid, fitted);
    EXPECT_LT(after.symmetric.rms, 1.01 * before.symmetric.rms) << ratio;
    EXPECT_LT(after.symmetric.max, 0.97 * before.symmetric.max) << ratio;
    max_ratios *= after.symmetric.max / before.symmetric.max;
  }
  EXPECT_LT(std::cbrt(max_ratios), 0.9);
  SimplifyOptions absurd;
  absurd.fit_iterations = -1;
  EXPECT_THROW(simplify(grid, absurd), UsageError);
  EXPECT_THROW(simplify_chain(grid, halving_levels(0.1), absurd), UsageError);
}

TEST(Simplify, ChainLevelsFitToTheOriginal) {
  const Mesh sphere = bumpy_sphere();
  SimplifyOptions fit;
  fit.fit_iterations = 2;
  const std::vector<ChainLevel> plain = simplify_chain(sphere, {{0.1, 0}, {0.02, 0}}, {}),
                                fitted = simplify_chain(sphere, {{0.1, 0}, {0.02, 0}}, fit);
  ASSERT_EQ(fitted.size(), 2u);
  for (size_t i = 0; i < fitted.size(); ++i)
    EXPECT_LT(measure_distance(sphere, fitted[i].result.mesh).symmetric.rms,
              0.99 * measure_distance(sphere, plain[i].result.mesh).symmetric.rms)
        << "level " << i;
}

// On a real scan at 1%: the error the issue compares (symmetric Hausdorff maximum and RMS),
// lowered by much more than sampling noise (measured: max 1.21% -> 0.97%, RMS 0.170% -> 0.159%).
TEST(Simplify, FitLowersScanErrors) {
  MESHLOD_REQUIRE_SHARED(path, "stanford_armadillo_libigl/armadillo.obj");
  const Mesh armadillo = load_mesh(path);
  SimplifyOptions fit;
  fit.fit_iterations = 3;
  const SurfaceDistance plain = measure_distance(armadillo, simplify_to(armadillo, 0.01).mesh),
                        fitted = measure_distance(armadillo, simplify_to(armadillo, 0.01, fit).mesh);
  EXPECT_LT(fitted.symmetric.max, 0.85 * plain.symmetric.max);
  EXPECT_LT(fitted.symmetric.rms, 0.97 * plain.symmetric.rms);
}

}  // namespace
}  // namespace meshlod
