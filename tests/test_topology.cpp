// Topology statistics on meshes whose answers are known by construction or from the data
// README's independent count.
#include "fixtures.h"
#include "meshlod/io.h"
#include "meshlod/repair.h"
#include "meshlod/topology.h"

#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Simple_cartesian.h>
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <string>

namespace meshlod {
namespace {

TEST(Topology, ClosedShapesAndTheirGenus) {
  const TopologyInfo cube = analyze_topology(test::make_cube(true));
  EXPECT_TRUE(cube.is_closed_manifold());
  EXPECT_EQ(cube.edges, 18u);
  EXPECT_EQ(cube.genus, 0);
  EXPECT_EQ(analyze_topology(test::make_uv_sphere(8, 16)).genus, 0);
  const TopologyInfo torus = analyze_topology(test::make_torus(24, 12));
  EXPECT_TRUE(torus.is_closed_manifold());
  EXPECT_EQ(torus.genus, 1);
  EXPECT_EQ(torus.connected_components, 1u);
}

TEST(Topology, OpenGridHasOneBoundaryLoop) {
  const TopologyInfo grid = analyze_topology(test::make_grid(4));
  EXPECT_EQ(grid.boundary_edges, 16u);
  EXPECT_EQ(grid.boundary_loops, 1u);
  EXPECT_EQ(grid.genus, 0);
  EXPECT_FALSE(grid.is_closed_manifold());
}

TEST(Topology, CountsComponents) {
  Mesh two = test::make_cube();
  Mesh other = test::make_torus(8, 6);
  test::append(two, other);
  const TopologyInfo info = analyze_topology(two);
  EXPECT_EQ(info.connected_components, 2u);
  EXPECT_EQ(info.genus, 1);  // 0 + 1
}

//   Three triangles on the edge 0-1 (a "book" with three pages): one non-manifold edge.
TEST(Topology, DetectsNonManifoldEdgesAndVertices) {
  Mesh book;
  book.positions = {{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}};
  for (uint32_t p = 0; p < 5; ++p) book.wedge_position.push_back(p);
  book.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  EXPECT_EQ(analyze_topology(book).non_manifold_edges, 1u);
  EXPECT_FALSE(analyze_topology(book).genus.has_value());

  //   Bow tie: two triangles meeting only at vertex 0.
  Mesh bowtie;
  bowtie.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}};
  for (uint32_t p = 0; p < 5; ++p) bowtie.wedge_position.push_back(p);
  bowtie.triangles = {{0, 1, 2}, {0, 3, 4}};
  const TopologyInfo info = analyze_topology(bowtie);
  EXPECT_EQ(info.non_manifold_vertices, 1u);
  EXPECT_EQ(info.non_manifold_edges, 0u);
}

// What repair_mesh asks before it orients: clean surfaces, open or closed, need nothing; a
// non-manifold edge or vertex, or a face turned the other way, does. The same answer as the
// counts of analyze_topology.
TEST(Topology, OrientedManifoldIsWhatRepairAsks) {
  Mesh book;
  book.positions = {{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}};
  for (uint32_t p = 0; p < 5; ++p) book.wedge_position.push_back(p);
  book.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  Mesh bowtie;
  bowtie.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}};
  for (uint32_t p = 0; p < 5; ++p) bowtie.wedge_position.push_back(p);
  bowtie.triangles = {{0, 1, 2}, {0, 3, 4}};
  Mesh flipped = test::make_grid(3);
  std::swap(flipped.triangles[4][1], flipped.triangles[4][2]);
  // Two closed cones sharing their apex: every edge is clean, the apex has two fans, each a
  // cycle.
  Mesh cones;
  cones.positions = {{0, 0, 0}, {1, 0, 1}, {-1, 1, 1}, {-1, -1, 1}, {1, 0, -1}, {-1, 1, -1}, {-1, -1, -1}};
  for (uint32_t p = 0; p < 7; ++p) cones.wedge_position.push_back(p);
  cones.triangles = {{0, 1, 2}, {0, 2, 3}, {0, 3, 1}, {1, 3, 2}, {0, 5, 4}, {0, 6, 5}, {0, 4, 6}, {4, 5, 6}};
  // A cone and a triangle on one apex: a cycle and a path.
  Mesh cone_and_triangle = cones;
  cone_and_triangle.triangles.resize(4);
  cone_and_triangle.triangles.push_back({0, 4, 5});
  // Many faces at one position (looked up through sorted copies): a disk, the same with a
  // second fan at its centre, and with a face that runs an edge of the disk the same way.
  Mesh disk;
  disk.positions.push_back({0, 0, 0});
  for (int i = 0; i <= 40; ++i)
    disk.positions.push_back({std::cos(0.15f * float(i)), std::sin(0.15f * float(i)), 0.0f});
  for (uint32_t i = 1; i <= 40; ++i) disk.triangles.push_back({0, i, i + 1});
  for (int i = 0; i < 8; ++i) disk.positions.push_back({0.0f, std::cos(0.3f * float(i)), 1.0f + std::sin(0.3f * float(i))});
  for (uint32_t p = 0; p < disk.positions.size(); ++p) disk.wedge_position.push_back(p);
  Mesh two_disks = disk, same_way = disk;
  for (uint32_t i = 42; i < 49; ++i) two_disks.triangles.push_back({0, i, i + 1});
  same_way.triangles.push_back({0, 20, 45});
  const std::vector<std::pair<Mesh, bool>> cases = {{test::make_cube(), true},
                                                    {test::make_torus(24, 12), true},
                                                    {test::make_grid(4), true},
                                                    {book, false},
                                                    {bowtie, false},
                                                    {flipped, false},
                                                    {cones, false},
                                                    {cone_and_triangle, false},
                                                    {disk, true},
                                                    {two_disks, false},
                                                    {same_way, false}};
  for (size_t i = 0; i < cases.size(); ++i) {
    const TopologyInfo info = analyze_topology(cases[i].first);
    const bool clean =
        info.non_manifold_edges == 0 && info.non_manifold_vertices == 0 && info.inconsistently_oriented_edges == 0;
    EXPECT_EQ(is_oriented_manifold(cases[i].first), cases[i].second) << "case " << i;
    EXPECT_EQ(clean, cases[i].second) << "case " << i;
  }
}

// The output-integrity check every command runs before writing a level: more non-manifold
// elements than the input had is an error naming the file; as many (a dirty LOD0) is not.
TEST(Topology, IntegrityCheckRejectsNewNonManifoldElements) {
  const Mesh clean = test::make_cube();
  Mesh book;
  book.positions = {{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}};
  for (uint32_t p = 0; p < 5; ++p) book.wedge_position.push_back(p);
  book.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  EXPECT_NO_THROW(check_no_new_non_manifold(analyze_topology(clean), clean, "lod1.glb"));
  EXPECT_NO_THROW(check_no_new_non_manifold(analyze_topology(book), book, "lod1.glb"));
  try {
    check_no_new_non_manifold(analyze_topology(clean), book, "out/lod1.glb");
    ADD_FAILURE() << "a level with a new non-manifold edge passed";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("out/lod1.glb has 1 non-manifold edges"), std::string::npos) << e.what();
  }
}

TEST(Topology, DetectsDegenerateDuplicateAndFlippedFaces) {
  Mesh grid = test::make_grid(2);
  grid.triangles.push_back(grid.triangles[3]);                                                   // duplicate
  grid.triangles.push_back({grid.triangles[0][0], grid.triangles[0][0], grid.triangles[0][1]});  // degenerate
  std::swap(grid.triangles[1][1], grid.triangles[1][2]);                                         // flipped
  const TopologyInfo info = analyze_topology(grid);
  EXPECT_EQ(info.duplicate_faces, 1u);
  EXPECT_EQ(info.degenerate_faces, 1u);
  EXPECT_GE(info.inconsistently_oriented_edges, 1u);
}

// Figures from ../shared/data/README.md, counted there by an independent script.
TEST(Topology, SharedScansMatchTheDataReadme) {
  MESHLOD_REQUIRE_SHARED(bunny, "stanford_bunny/bun_zipper.ply");
  const Mesh b = load_mesh(bunny);
  const TopologyInfo bi = analyze_topology(b);
  EXPECT_EQ(b.triangles.size(), 69451u);
  EXPECT_EQ(bi.referenced_positions, 35947u - 1113u);
  EXPECT_EQ(bi.boundary_edges, 223u);
  EXPECT_EQ(bi.non_manifold_edges, 0u);

  MESHLOD_REQUIRE_SHARED(angel, "ggg_angel/Angel.ply");
  const TopologyInfo ai = analyze_topology(load_mesh(angel));
  EXPECT_EQ(ai.boundary_edges, 1413u);
  EXPECT_EQ(ai.non_manifold_edges, 41u);

  MESHLOD_REQUIRE_SHARED(head, "lee_perry_smith/LeePerrySmith.glb");
  const Mesh h = load_mesh(head);
  const TopologyInfo hi = analyze_topology(h);
  EXPECT_EQ(h.positions.size(), 8844u);  // welded: unique positions
  EXPECT_TRUE(hi.is_closed_manifold());  // the 858 seam borders close once welded
  EXPECT_EQ(hi.genus, 0);

  MESHLOD_REQUIRE_SHARED(coral, "smithsonian_usnm1145291/usnm_1145291.glb");
  const TopologyInfo ci = analyze_topology(load_mesh(coral));
  EXPECT_EQ(ci.boundary_edges, 0u);
  EXPECT_EQ(ci.non_manifold_edges, 31u);
}

// Repair: what it drops and splits, on small cases whose answer is known.
TEST(Repair, DropsDuplicateAndDegenerateFacesAndSplitsNonManifoldSpots) {
  Mesh grid = test::make_grid(2);
  const size_t faces = grid.triangles.size();
  grid.triangles.push_back(grid.triangles[3]);
  grid.triangles.push_back({grid.triangles[0][0], grid.triangles[0][0], grid.triangles[0][1]});
  RepairReport report = repair_mesh(grid);
  EXPECT_EQ(report.dropped_duplicates, 1u);
  EXPECT_EQ(report.dropped_degenerate, 1u);
  EXPECT_EQ(report.split_positions, 0u);
  EXPECT_EQ(grid.triangles.size(), faces);
  EXPECT_EQ(report.lines().size(), 2u);

  // Three pages on one edge: after the split no edge has three faces, and no face is lost.
  Mesh book;
  book.positions = {{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}};
  for (uint32_t p = 0; p < 5; ++p) book.wedge_position.push_back(p);
  book.uvs[0] = {{0, 0}, {0, 1}, {1, 0}, {0.5f, 0.5f}, {1, 1}};
  book.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  report = repair_mesh(book);
  validate(book, "book");
  EXPECT_GT(report.split_positions, 0u);
  EXPECT_EQ(book.triangles.size(), 3u);
  EXPECT_EQ(analyze_topology(book).non_manifold_edges, 0u);
  EXPECT_EQ(analyze_topology(book).non_manifold_vertices, 0u);
  // Every corner keeps its point and its UV.
  EXPECT_EQ(book.positions[book.wedge_position[book.triangles[2][2]]], Vec3f(-1, 0, 0));
  EXPECT_EQ(book.uvs[0][book.triangles[2][2]], Vec2f(1, 1));

  // A bow tie becomes two separate triangles.
  Mesh bowtie;
  bowtie.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}};
  for (uint32_t p = 0; p < 5; ++p) bowtie.wedge_position.push_back(p);
  bowtie.triangles = {{0, 1, 2}, {0, 3, 4}};
  report = repair_mesh(bowtie);
  EXPECT_EQ(report.split_positions, 1u);
  EXPECT_EQ(analyze_topology(bowtie).non_manifold_vertices, 0u);
  EXPECT_EQ(analyze_topology(bowtie).connected_components, 2u);
  // The copies get room for exactly themselves: a doubled array would stay resident under the
  // simplifier's peak (the half-resolution dragon: 12 bytes per vertex).
  EXPECT_EQ(bowtie.positions.capacity(), bowtie.positions.size());
}

TEST(Repair, OrientsAFlippedFaceAndLeavesCleanMeshesAlone) {
  Mesh grid = test::make_grid(3);
  std::swap(grid.triangles[4][1], grid.triangles[4][2]);
  const RepairReport report = repair_mesh(grid);
  EXPECT_EQ(report.flipped_faces, 1u);
  EXPECT_EQ(analyze_topology(grid).inconsistently_oriented_edges, 0u);

  Mesh torus = test::make_torus(24, 12);
  const Mesh before = torus;
  EXPECT_FALSE(repair_mesh(torus).changed());
  EXPECT_EQ(torus.triangles, before.triangles);
}

// Every face of `repaired` keeps the points and normals of the same face of `before` (the
// corners of a reversed face in another order).
void expect_corners_kept(const Mesh& before, const Mesh& repaired) {
  ASSERT_EQ(repaired.triangles.size(), before.triangles.size());
  size_t lost = 0;
  for (size_t f = 0; f < before.triangles.size(); ++f)
    for (uint32_t w : repaired.triangles[f]) {
      bool found = false;
      for (uint32_t v : before.triangles[f])
        found |= repaired.positions[repaired.wedge_position[w]] == before.positions[before.wedge_position[v]] &&
                 (!before.has_normals() || repaired.normals[w] == before.normals[v]);
      lost += !found;
    }
  EXPECT_EQ(lost, 0u);
}

// Two thirds of a grid's faces reversed: the repair reverses the other third, the fewest.
TEST(Repair, KeepsTheOrientationMostFacesHave) {
  Mesh grid = test::make_grid(3);
  for (size_t f = 0; f < grid.triangles.size(); ++f)
    if (f % 3 != 0) std::swap(grid.triangles[f][1], grid.triangles[f][2]);
  const Mesh before = grid;
  const RepairReport report = repair_mesh(grid);
  EXPECT_EQ(report.flipped_faces, grid.triangles.size() / 3);
  EXPECT_TRUE(is_oriented_manifold(grid));
  for (size_t f = 1; f < grid.triangles.size(); f += 3) EXPECT_EQ(grid.triangles[f], before.triangles[f]);
  expect_corners_kept(before, grid);
}

// A Moebius strip has no orientation: the fan split gives up and CGAL cuts the strip open.
TEST(Repair, CutsAMoebiusStripOpen) {
  Mesh strip;
  const int n = 12;
  for (int i = 0; i < n; ++i) {
    const double angle = 2 * M_PI * i / n, twist = angle / 2;
    const Vec3f centre(float(std::cos(angle)), float(std::sin(angle)), 0);
    const Vec3f across(float(0.2 * std::cos(twist) * std::cos(angle)), float(0.2 * std::cos(twist) * std::sin(angle)),
                       float(0.2 * std::sin(twist)));
    strip.positions.push_back(centre + across);
    strip.positions.push_back(centre - across);
  }
  for (uint32_t p = 0; p < strip.positions.size(); ++p) strip.wedge_position.push_back(p);
  for (uint32_t i = 0; i < n; ++i) {
    const uint32_t a = 2 * i, b = 2 * i + 1;
    // The last quad joins the first pair the other way round: the half twist.
    const uint32_t c = i + 1 < n ? 2 * i + 2 : 1, d = i + 1 < n ? 2 * i + 3 : 0;
    strip.triangles.push_back({a, b, d});
    strip.triangles.push_back({a, d, c});
  }
  EXPECT_FALSE(split_into_fans(strip).has_value());
  strip.wedge_position.shrink_to_fit();
  const Mesh before = strip;
  repair_mesh(strip);
  EXPECT_TRUE(is_oriented_manifold(strip));
  expect_corners_kept(before, strip);
  // The copies' wedges get room in one step (at most one per corner moved), not a doubled array.
  EXPECT_LT(strip.wedge_position.capacity(), 2 * before.wedge_position.size());
}

// On the dirty scans the fan split makes the same changes as CGAL's orient_polygon_soup on the
// same faces: as many new positions, and the same faces reversed.
TEST(Repair, SplitsTheDirtyScansAsCgalDoes) {
  int scans = 0;
  for (const char* relative :
       {"ggg_angel/Angel.ply", "smithsonian_usnm1145291/usnm_1145291.glb", "stanford_dragon/dragon_vrip_res2.ply"}) {
    const std::string path = test::shared_data(relative);
    if (path.empty()) continue;
    ++scans;
    SCOPED_TRACE(relative);
    Mesh mesh = load_mesh(path);
    // The faces as repair_mesh has them once the duplicates are gone.
    const std::vector<uint32_t> duplicates = find_duplicate_faces(mesh);
    Mesh unique = mesh;
    unique.triangles.clear();
    for (size_t f = 0, d = 0; f < mesh.triangles.size(); ++f)
      if (d < duplicates.size() && duplicates[d] == f)
        ++d;
      else
        unique.triangles.push_back(mesh.triangles[f]);
    unique.triangle_material.clear();
    const std::optional<FanSplit> split = split_into_fans(unique);
    ASSERT_TRUE(split.has_value());

    using Point = CGAL::Simple_cartesian<double>::Point_3;
    std::vector<Point> points;
    for (const Vec3f& p : unique.positions) points.emplace_back(p.x(), p.y(), p.z());
    std::vector<std::array<size_t, 3>> polygons;
    for (size_t f = 0; f < unique.triangles.size(); ++f) {
      const Triangle p = unique.position_triangle(f);
      polygons.push_back({p[0], p[1], p[2]});
    }
    CGAL::Polygon_mesh_processing::orient_polygon_soup(points, polygons);
    ASSERT_EQ(polygons.size(), unique.triangles.size());
    auto point = [&](size_t index) {
      return Vec3f(float(points[index].x()), float(points[index].y()), float(points[index].z()));
    };
    std::vector<uint32_t> cgal_flipped;  // reversed: the point after CGAL's first corner is not the old next one
    for (uint32_t f = 0; f < polygons.size(); ++f) {
      const Triangle p = unique.position_triangle(f);
      int k = 0;
      while (k < 3 && unique.positions[p[k]] != point(polygons[f][0])) ++k;
      ASSERT_LT(k, 3);
      if (point(polygons[f][1]) != unique.positions[p[(k + 1) % 3]]) cgal_flipped.push_back(f);
    }
    EXPECT_EQ(split->flipped_faces, cgal_flipped);
    EXPECT_EQ(split->positions, points.size());

    const RepairReport report = repair_mesh(mesh);
    ASSERT_EQ(report.dropped_degenerate, 0u);
    EXPECT_EQ(report.dropped_duplicates, duplicates.size());
    EXPECT_EQ(report.split_positions, points.size() - unique.positions.size());
    EXPECT_EQ(report.flipped_faces, cgal_flipped.size());
    EXPECT_TRUE(is_oriented_manifold(mesh));
    expect_corners_kept(unique, mesh);
  }
  if (scans == 0) GTEST_SKIP() << "none of the three dirty scans in ../shared/data: skipped";
}

}  // namespace
}  // namespace meshlod
