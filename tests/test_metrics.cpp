// The Metro-style distance against cases with known answers, against CGAL's own Hausdorff
// approximation on a real scan, and for determinism across thread counts; the closest-point
// queries under it, in both tree layouts.
#include "fixtures.h"
#include "meshlod/closest_point.h"
#include "meshlod/io.h"
#include "meshlod/metrics.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/distance.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Count_ratio_stop_predicate.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <random>
#include <tuple>

namespace meshlod {
namespace {

// Both tree layouts and both builds give the exact closest point: at the distance the torus's
// own formula gives, within the sag of its facets, and at the same distance as each other.
TEST(ClosestPoint, BothLayoutsFindTheExactDistance) {
  const float R = 1.0f, r = 0.3f;
  const Mesh torus = test::make_torus(96, 48, R, r);
  const SurfaceQuery fast(torus), compact(torus, SurfaceQuery::Layout::compact),
      quick(torus, SurfaceQuery::Layout::compact, SurfaceQuery::Build::quick);
  // Chords inside the surface: (R + r)(1 - cos(pi / 96)) around, r (1 - cos(pi / 48)) across.
  const double sag = (R + r) * (1 - std::cos(M_PI / 96)) + r * (1 - std::cos(M_PI / 48));
  std::mt19937 random(7);
  std::uniform_real_distribution<float> across(-1.6f, 1.6f), up(-0.6f, 0.6f);
  for (int i = 0; i < 500; ++i) {
    const Vec3f p(across(random), across(random), up(random));
    const SurfacePoint a = fast.closest_point(p), b = compact.closest_point(p), c = quick.closest_point(p);
    ASSERT_TRUE(a.valid() && b.valid() && c.valid());
    const double exact = std::abs(std::hypot(std::hypot(p.x(), p.y()) - R, p.z()) - r);
    EXPECT_NEAR(a.distance, exact, sag + 1e-6) << p.transpose();
    EXPECT_NEAR(b.distance, a.distance, 1e-6) << p.transpose();
    EXPECT_EQ(c.distance, b.distance) << p.transpose();
    EXPECT_NEAR((a.point - p).norm(), a.distance, 1e-5);
    EXPECT_NEAR((b.point - p).norm(), b.distance, 1e-5);
  }
}

// A compact tree of more than 2^17 triangles is built in runs, one instanced scene each: its
// answers are one scene's, and name triangles by their index in the whole mesh (a ray
// through an edge may name either face).
TEST(ClosestPoint, CompactTreeInRunsNamesTheMeshsTriangles) {
  const Mesh torus = test::make_torus(512, 160, 1.0f, 0.3f);
  ASSERT_GT(torus.triangles.size(), size_t(1) << 17);
  const SurfaceQuery fast(torus), compact(torus, SurfaceQuery::Layout::compact);
  auto distance_to = [&](uint32_t t, const Vec3f& p) { return test::distance_to_triangle(torus, t, p); };
  std::mt19937 random(11);
  std::uniform_real_distribution<float> across(-1.6f, 1.6f), up(-0.6f, 0.6f);
  std::vector<Ray> rays;
  for (int i = 0; i < 300; ++i) {
    const Vec3f p(across(random), across(random), up(random));
    const SurfacePoint a = fast.closest_point(p), b = compact.closest_point(p);
    ASSERT_TRUE(a.valid() && b.valid());
    EXPECT_NEAR(b.distance, a.distance, 1e-6) << p.transpose();
    EXPECT_NEAR(distance_to(b.triangle, p), b.distance, 1e-5) << p.transpose();
    // A point just off the surface, its ray through the surface there.
    rays.push_back({p, (a.point - p).normalized(), 0.0f, 10.0f});
  }
  std::vector<SurfacePoint> fast_hits(rays.size()), compact_hits(rays.size());
  fast.raycast(rays.data(), rays.size(), fast_hits.data());
  compact.raycast(rays.data(), rays.size(), compact_hits.data());
  for (size_t i = 0; i < rays.size(); ++i) {
    ASSERT_TRUE(fast_hits[i].valid() && compact_hits[i].valid());
    EXPECT_NEAR(compact_hits[i].distance, fast_hits[i].distance, 1e-5);
    EXPECT_NEAR(distance_to(compact_hits[i].triangle, compact_hits[i].point), 0.0, 1e-5);
    const SurfacePoint one = compact.raycast(rays[i].origin, rays[i].direction, rays[i].t_min, rays[i].t_max);
    ASSERT_TRUE(one.valid());
    EXPECT_NEAR(one.distance, compact_hits[i].distance, 1e-5);
    EXPECT_NEAR(distance_to(one.triangle, one.point), 0.0, 1e-5);
  }
}

TEST(Measure, IdenticalMeshesAreZeroApart) {
  const Mesh sphere = test::make_icosphere(3);
  const SurfaceDistance d = measure_distance(sphere, sphere);
  EXPECT_LT(d.symmetric.max, 1e-6 * d.diagonal);
  EXPECT_GT(d.a_to_b.sample_count, 10u * sphere.triangles.size());
}

TEST(Measure, ParallelPlanesAreExactlyTheOffsetApart) {
  const Mesh a = test::make_grid(10);
  Mesh b = a;
  const float offset = 0.125f;
  for (Vec3f& p : b.positions) p.z() += offset;
  const SurfaceDistance d = measure_distance(a, b);
  for (const DistanceStats& s : {d.a_to_b.stats, d.b_to_a.stats, d.symmetric}) {
    EXPECT_NEAR(s.max, offset, 1e-6);
    EXPECT_NEAR(s.mean, offset, 1e-6);
    EXPECT_NEAR(s.rms, offset, 1e-6);
  }
  EXPECT_NEAR(d.percent(d.symmetric.max), 100.0 * offset / std::sqrt(2.0), 1e-4);
}

// A fine sphere against the inscribed icosahedron: the largest gap is above the face
// centres, 1 - inradius = 1 - sqrt((5 + 2 sqrt 5) / 15) for circumradius 1. The icosahedron
// lies inside, so its own farthest points (face centres) are as far from the sphere.
TEST(Measure, SphereAgainstInscribedIcosahedron) {
  const Mesh sphere = test::make_icosphere(5);
  const Mesh icosahedron = test::make_icosphere(0);
  const double gap = 1.0 - std::sqrt((5.0 + 2.0 * std::sqrt(5.0)) / 15.0);
  const SurfaceDistance d = measure_distance(sphere, icosahedron);
  // The fine sphere itself sits inside the true sphere by at most its own chord sag.
  EXPECT_NEAR(d.a_to_b.stats.max, gap, 0.01 * gap);
  EXPECT_NEAR(d.b_to_a.stats.max, gap, 0.01 * gap);
  EXPECT_LT(d.a_to_b.stats.mean, d.a_to_b.stats.max);
}

TEST(Measure, KeepsPerVertexAndPerSampleDistances) {
  const Mesh a = test::make_grid(4);
  Mesh b = a;
  b.positions[12].z() = 0.5f;  // lift the centre vertex
  MeasureOptions options;
  options.keep_samples = true;
  const SurfaceDistance d = measure_distance(a, b, options);
  ASSERT_EQ(d.b_to_a.vertex_distance.size(), b.positions.size());
  EXPECT_FLOAT_EQ(d.b_to_a.vertex_distance[12], 0.5f);
  EXPECT_EQ(d.b_to_a.vertex_distance[0], 0.0f);
  ASSERT_EQ(d.a_to_b.samples.size(), d.a_to_b.sample_distance.size());
  EXPECT_FALSE(d.a_to_b.samples.empty());
}

// Each search is bounded by the last point's distance plus the step from it, and searches
// again unbounded where that finds nothing (see metrics.cpp): every vertex's and sample's
// distance must be the one an unbounded search gives, and the distance to the nearest
// triangle, found here by trying them all. The coarse torus is shifted off the fine one, and
// its triangles are listed in a random order, so that consecutive samples jump across it;
// the samples fill more than one block. (A bound below the distance with no second search
// fails it.)
TEST(Measure, EveryDistanceIsTheNearestTrianglesExactly) {
  const Mesh fine = test::make_torus(48, 24, 1.0f, 0.3f);
  const Mesh coarse = [] {
    Mesh torus = test::make_torus(12, 6, 1.0f, 0.25f);
    for (Vec3f& p : torus.positions) p += Vec3f(0.05f, 0.0f, 0.02f);
    std::mt19937 random(5);
    std::shuffle(torus.triangles.begin(), torus.triangles.end(), random);
    return torus;
  }();
  MeasureOptions options;
  options.keep_samples = true;
  options.samples_per_face = 120;  // 276,480 samples a side: two blocks
  const SurfaceDistance d = measure_distance(fine, coarse, options);
  auto nearest = [](const Mesh& to, const Vec3f& p) {
    double best = INFINITY;
    for (uint32_t t = 0; t < to.triangles.size(); ++t) best = std::min(best, test::distance_to_triangle(to, t, p));
    return best;
  };
  using Side = std::tuple<const Mesh*, const Mesh*, const OneSidedDistance*>;
  for (const auto& [from, to, one_sided] : {Side(&fine, &coarse, &d.a_to_b), Side(&coarse, &fine, &d.b_to_a)}) {
    const SurfaceQuery unbounded(*to);
    for (size_t v = 0; v < from->positions.size(); ++v) {
      ASSERT_EQ(one_sided->vertex_distance[v], unbounded.closest_point(from->positions[v]).distance) << v;
      ASSERT_NEAR(one_sided->vertex_distance[v], nearest(*to, from->positions[v]), 1e-6) << v;
    }
    ASSERT_GT(one_sided->samples.size(), size_t(1) << 18);
    for (size_t i = 0; i < one_sided->samples.size(); ++i) {
      ASSERT_EQ(one_sided->sample_distance[i], unbounded.closest_point(one_sided->samples[i]).distance) << i;
      if (i % 53 == 0) {
        ASSERT_NEAR(one_sided->sample_distance[i], nearest(*to, one_sided->samples[i]), 1e-6) << i;
      }
    }
  }
}

TEST(Measure, SameNumbersForAnyThreadCount) {
  const Mesh a = test::make_icosphere(4);
  const Mesh b = test::make_icosphere(1);
  MeasureOptions options;
  options.keep_samples = true;
  options.samples_per_face = 60;  // 307,200 samples a side: more than one block
  SurfaceDistance one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = measure_distance(a, b, options);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = measure_distance(a, b, options);
  }
  EXPECT_EQ(one.symmetric.max, two.symmetric.max);
  EXPECT_EQ(one.symmetric.mean, two.symmetric.mean);
  EXPECT_EQ(one.symmetric.rms, two.symmetric.rms);
  for (const auto& [x, y] : {std::pair(&one.a_to_b, &two.a_to_b), std::pair(&one.b_to_a, &two.b_to_a)}) {
    EXPECT_EQ(x->vertex_distance, y->vertex_distance);
    EXPECT_EQ(x->sample_distance, y->sample_distance);
  }
}

// CGAL's approximate_Hausdorff_distance (one-sided, A to B) on the bunny against a
// CGAL-simplified bunny must agree with meshlod's one-sided maximum within 2%. CGAL samples
// randomly without refinement, so it needs a dense sampling (about 8M points) to find the peak,
// and even then one run falls up to 2% short of it (0.00115-0.00118 over six seeds, meshlod
// 0.00117): the test takes the largest of two runs. Its random_seed picks only the triangles;
// the point inside each comes from CGAL's default generator, seeded from the clock unless seeded
// here.
TEST(Measure, AgreesWithCgalOnARealScan) {
  MESHLOD_REQUIRE_SHARED(path, "stanford_bunny/bun_zipper.ply");
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
  const Mesh bunny = load_mesh(path);
  auto to_cgal = [](const Mesh& m) {
    SurfaceMesh sm;
    std::vector<SurfaceMesh::Vertex_index> v;
    for (const Vec3f& p : m.positions) v.push_back(sm.add_vertex(Kernel::Point_3(p.x(), p.y(), p.z())));
    for (size_t t = 0; t < m.triangles.size(); ++t) {
      const Triangle p = m.position_triangle(t);
      sm.add_face(v[p[0]], v[p[1]], v[p[2]]);
    }
    return sm;
  };
  SurfaceMesh original = to_cgal(bunny);
  SurfaceMesh simplified = original;
  CGAL::Surface_mesh_simplification::Count_ratio_stop_predicate<SurfaceMesh> stop(0.02);
  CGAL::Surface_mesh_simplification::edge_collapse(simplified, stop);
  simplified.collect_garbage();

  Mesh lod;
  std::vector<uint32_t> index(simplified.number_of_vertices());
  for (auto v : simplified.vertices()) {
    const auto& p = simplified.point(v);
    index[v.idx()] = uint32_t(lod.positions.size());
    lod.positions.emplace_back(float(p.x()), float(p.y()), float(p.z()));
    lod.wedge_position.push_back(index[v.idx()]);
  }
  for (auto f : simplified.faces()) {
    Triangle t;
    int k = 0;
    for (auto v : CGAL::vertices_around_face(simplified.halfedge(f), simplified)) t[k++] = index[v.idx()];
    lod.triangles.push_back(t);
  }

  namespace PMP = CGAL::Polygon_mesh_processing;
  double cgal = 0;
  for (unsigned seed : {7u, 8u}) {
    CGAL::get_default_random() = CGAL::Random(seed);
    cgal = std::max(
        cgal, PMP::approximate_Hausdorff_distance<CGAL::Sequential_tag>(
                  original, simplified, CGAL::parameters::number_of_points_per_area_unit(1.5e8).random_seed(seed)));
  }
  const SurfaceDistance ours = measure_distance(bunny, lod);  // default density
  EXPECT_NEAR(ours.a_to_b.stats.max, cgal, 0.02 * cgal) << "CGAL " << cgal << " meshlod " << ours.a_to_b.stats.max;
}

}  // namespace
}  // namespace meshlod
