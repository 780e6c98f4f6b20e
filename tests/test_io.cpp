// Readers and writers: round trips keep counts, attributes and materials; each reader
// handles its format's variants (polygons, negative indices, endianness, node transforms).
#include "fixtures.h"
#include "meshlod/io.h"
#include "meshlod/topology.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace meshlod {
namespace {

namespace fs = std::filesystem;

void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

struct Counts {
  size_t positions, wedges, triangles;
  bool normals, uvs, colors;
  bool operator==(const Counts& o) const {
    return positions == o.positions && wedges == o.wedges && triangles == o.triangles && normals == o.normals &&
           uvs == o.uvs && colors == o.colors;
  }
};
Counts counts(const Mesh& m) {
  return {m.positions.size(), m.wedge_count(), m.triangles.size(), m.has_normals(), m.has_uvs(), m.has_colors()};
}

class RoundTrip : public ::testing::TestWithParam<std::string> {};

TEST_P(RoundTrip, TexturedCubeKeepsSeamsAttributesAndMaterial) {
  const test::TempDir temp("roundtrip-cube-" + GetParam());
  const std::string& dir = temp.path();
  test::write_checker_png(dir + "/checker.png", 64, 64);
  const Mesh cube = test::make_cube(true, dir + "/checker.png");
  const std::string path = dir + "/cube." + GetParam();
  save_mesh(cube, path);
  const Mesh back = load_mesh(path);
  EXPECT_EQ(back.positions.size(), 8u);  // welded by position...
  EXPECT_EQ(back.wedge_count(), 24u);    // ...while every seam wedge survives
  EXPECT_EQ(back.triangles.size(), 12u);
  EXPECT_TRUE(back.has_normals());
  EXPECT_TRUE(back.has_uvs());
  for (size_t w = 0; w < back.wedge_count(); ++w) {
    // Each wedge's attributes are unchanged (files are written with round-trip precision).
    bool found = false;
    for (size_t v = 0; v < cube.wedge_count() && !found; ++v)
      found = cube.positions[cube.wedge_position[v]] == back.positions[back.wedge_position[w]] &&
              cube.normals[v] == back.normals[w] && (cube.uvs[0][v] - back.uvs[0][w]).norm() < 1e-6f;
    EXPECT_TRUE(found) << "wedge " << w;
  }
  if (GetParam() != "ply") {  // PLY has no materials
    ASSERT_EQ(back.materials.size(), 1u);
    EXPECT_FALSE(back.materials[0].base_color_texture.empty());
  }
  const TopologyInfo topology = analyze_topology(back);
  EXPECT_TRUE(topology.is_closed_manifold());  // seams do not open the surface
}

TEST_P(RoundTrip, SphereKeepsCountsAndValues) {
  const test::TempDir temp("roundtrip-sphere-" + GetParam());
  const std::string& dir = temp.path();
  const Mesh sphere = test::make_uv_sphere(12, 24);
  // Loading welds nothing here (every wedge differs by UV or normal) but drops the two pole
  // wedges no triangle uses.
  Counts expected = counts(sphere);
  expected.wedges -= 2;
  const std::string path = dir + "/sphere." + GetParam();
  save_mesh(sphere, path);
  const Mesh back = load_mesh(path);
  EXPECT_EQ(counts(back), expected);
  for (size_t t = 0; t < back.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(back.corner_position(t, k), sphere.corner_position(t, k));
}

INSTANTIATE_TEST_SUITE_P(Formats, RoundTrip, ::testing::Values("ply", "obj", "glb"));

TEST(ReadObj, PolygonsNegativeIndicesAndMaterials) {
  const test::TempDir temp("obj");
  const std::string& dir = temp.path();
  test::write_checker_png(dir + "/tex.png", 8, 8);
  write_text(dir + "/m.mtl", "newmtl red\nKd 1 0 0\nmap_Kd tex.png\n");
  write_text(dir + "/quad.obj",
             "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
             "usemtl red\nf -5/1 -4/2 -3/3 -2/4\nf 2/1 5/2 3/3\n");
  LoadReport report;
  const Mesh m = load_mesh(dir + "/quad.obj", {}, &report);
  EXPECT_EQ(m.triangles.size(), 3u);
  EXPECT_EQ(report.source_faces, 2u);
  EXPECT_EQ(report.triangulated_polygons, 1u);
  ASSERT_EQ(m.materials.size(), 1u);
  EXPECT_EQ(m.materials[0].base_color_factor, Vec4f(1, 0, 0, 1));
  EXPECT_EQ(m.materials[0].base_color_texture.path, dir + "/tex.png");
  // OBJ's v = 0 (bottom) becomes glTF's v = 1.
  EXPECT_FLOAT_EQ(m.uvs[0][m.triangles[0][0]].y(), 1.0f);
}

TEST(ReadPly, AsciiColorsAndBigEndianBinary) {
  const test::TempDir temp("ply");
  const std::string& dir = temp.path();
  write_text(dir + "/a.ply",
             "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
             "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\n"
             "property list uchar int vertex_indices\nend_header\n0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n"
             "0 1 0 255 255 255\n4 0 1 2 3\n");
  LoadReport report;
  const Mesh a = load_mesh(dir + "/a.ply", {}, &report);
  EXPECT_EQ(a.triangles.size(), 2u);
  EXPECT_EQ(report.triangulated_polygons, 1u);
  ASSERT_TRUE(a.has_colors());
  EXPECT_EQ(a.colors[a.triangles[0][0]], Vec4f(1, 0, 0, 1));

  // Big-endian binary: three vertices, one triangle.
  std::string big = "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                    "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  auto put_float = [&](float f) {
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    for (int s = 24; s >= 0; s -= 8) big += char((bits >> s) & 0xff);
  };
  auto put_int = [&](uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) big += char((v >> s) & 0xff);
  };
  for (float f : {0.f, 0.f, 0.f, 2.f, 0.f, 0.f, 0.f, 3.f, 0.f}) put_float(f);
  big += char(3);
  for (uint32_t v : {0u, 1u, 2u}) put_int(v);
  write_text(dir + "/b.ply", big);
  const Mesh b = load_mesh(dir + "/b.ply");
  ASSERT_EQ(b.triangles.size(), 1u);
  EXPECT_EQ(b.corner_position(0, 1), Vec3f(2, 0, 0));
  EXPECT_EQ(b.corner_position(0, 2), Vec3f(0, 3, 0));
}

TEST(ReadStlAndOff, WeldsTriangleSoupAndReadsOff) {
  const test::TempDir temp("stl");
  const std::string& dir = temp.path();
  // Two facets sharing an edge: six corners, four distinct positions after welding.
  write_text(dir + "/s.stl",
             "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nendloop\nendfacet\n"
             "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid s\n");
  const Mesh s = load_mesh(dir + "/s.stl");
  EXPECT_EQ(s.triangles.size(), 2u);
  EXPECT_EQ(s.positions.size(), 4u);
  EXPECT_EQ(analyze_topology(s).boundary_edges, 4u);

  // Binary STL of the same two facets.
  std::string binary(80, ' ');
  auto put = [&](const void* p, size_t n) { binary.append(static_cast<const char*>(p), n); };
  const uint32_t count = 2;
  put(&count, 4);
  const float facets[2][12] = {{0, 0, 1, 0, 0, 0, 1, 0, 0, 1, 1, 0}, {0, 0, 1, 0, 0, 0, 1, 1, 0, 0, 1, 0}};
  for (const auto& f : facets) {
    put(f, sizeof f);
    const uint16_t attribute = 0;
    put(&attribute, 2);
  }
  write_text(dir + "/b.stl", binary);
  const Mesh b = load_mesh(dir + "/b.stl");
  EXPECT_EQ(b.triangles.size(), 2u);
  EXPECT_EQ(b.positions.size(), 4u);

  write_text(dir + "/t.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n");
  const Mesh o = load_mesh(dir + "/t.off");
  EXPECT_EQ(o.triangles.size(), 2u);
  EXPECT_EQ(o.positions.size(), 4u);
}

TEST(ReadGltf, AppliesNodeTransformsToPositionsAndNormals) {
  const test::TempDir temp("gltf");
  const std::string& dir = temp.path();
  // One triangle in a data URI: positions (0,0,0) (1,0,0) (0,1,0), normals +z; the node
  // scales x by -2 (a mirror, so the winding must flip) and translates by (10, 0, 0).
  const float data[18] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 1, 0, 0, 1};
  std::string bytes(reinterpret_cast<const char*>(data), sizeof data);
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string base64;
  for (size_t i = 0; i < bytes.size(); i += 3) {
    uint32_t v = uint8_t(bytes[i]) << 16 | (i + 1 < bytes.size() ? uint8_t(bytes[i + 1]) << 8 : 0) |
                 (i + 2 < bytes.size() ? uint8_t(bytes[i + 2]) : 0);
    base64 += table[(v >> 18) & 63];
    base64 += table[(v >> 12) & 63];
    base64 += i + 1 < bytes.size() ? table[(v >> 6) & 63] : '=';
    base64 += i + 2 < bytes.size() ? table[v & 63] : '=';
  }
  write_text(dir + "/t.gltf", R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
    "nodes":[{"mesh":0,"translation":[10,0,0],"scale":[-2,1,1]}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0,"NORMAL":1}}]}],
    "buffers":[{"byteLength":72,"uri":"data:application/octet-stream;base64,)" + base64 + R"("}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":36}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5126,"count":3,"type":"VEC3"}]})");
  const Mesh m = load_mesh(dir + "/t.gltf");
  ASSERT_EQ(m.triangles.size(), 1u);
  EXPECT_EQ(m.corner_position(0, 0), Vec3f(10, 0, 0));
  // Corners 1 and 2 swapped by the mirror: the face still points along the normal.
  EXPECT_EQ(m.corner_position(0, 1), Vec3f(10, 1, 0));
  EXPECT_EQ(m.corner_position(0, 2), Vec3f(8, 0, 0));
  EXPECT_GT(triangle_area_vector(m, 0).dot(m.normals[m.triangles[0][0]]), 0.0f);
}

TEST(Load, DropsDegenerateFacesOnlyWhenAsked) {
  const test::TempDir temp("degenerate");
  const std::string& dir = temp.path();
  write_text(dir + "/d.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n");  // second: zero area
  EXPECT_EQ(load_mesh(dir + "/d.obj").triangles.size(), 2u);
  LoadReport report;
  LoadOptions options;
  options.drop_degenerate = true;
  EXPECT_EQ(load_mesh(dir + "/d.obj", options, &report).triangles.size(), 1u);
  EXPECT_EQ(report.dropped_degenerate, 1u);
}

TEST(Save, NeverLeavesAPartialFile) {
  const test::TempDir temp("atomic");
  const std::string& dir = temp.path();
  Mesh bad = test::make_grid(2);
  bad.positions[0].x() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(save_mesh(bad, dir + "/bad.glb"), InputError);
  EXPECT_TRUE(fs::is_empty(dir));
}

// The shared scans: every one loads, and a GLB round trip keeps its counts and attributes.
class SharedScan : public ::testing::TestWithParam<std::string> {};

TEST_P(SharedScan, GlbRoundTripKeepsEverything) {
  MESHLOD_REQUIRE_SHARED(path, GetParam());
  const Mesh original = load_mesh(path);
  const test::TempDir temp("scan");
  const std::string& dir = temp.path();
  save_mesh(original, dir + "/scan.glb");
  const Mesh back = load_mesh(dir + "/scan.glb");
  EXPECT_EQ(counts(back), counts(original));
  ASSERT_EQ(back.materials.size(), original.materials.size());
  for (size_t m = 0; m < back.materials.size(); ++m)
    EXPECT_EQ(back.materials[m].base_color_texture.empty(), original.materials[m].base_color_texture.empty());
  save_mesh(original, dir + "/scan.ply");
  const Mesh ply = load_mesh(dir + "/scan.ply");
  EXPECT_EQ(ply.triangles.size(), original.triangles.size());
  EXPECT_EQ(ply.positions.size(), original.positions.size());
}

INSTANTIATE_TEST_SUITE_P(Scans, SharedScan,
                         ::testing::Values("stanford_bunny/bun_zipper.ply", "lee_perry_smith/LeePerrySmith.obj",
                                           "lee_perry_smith/LeePerrySmith.glb", "smithsonian_usnm1145291/usnm_1145291.glb",
                                           "smithsonian_usnm1145291/usnm_1145291_vcolor_DERIVED.ply",
                                           "ycb_011_banana/textured_simple_reoriented.obj", "ggg_angel/Angel.ply",
                                           "cyberware_horse/horse.ply", "stanford_armadillo_libigl/armadillo.obj"));

}  // namespace
}  // namespace meshlod
