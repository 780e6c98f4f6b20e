// transfer/: tangents against the reference MikkTSpace (npm `mikktspace`, a WebAssembly build
// of the reference code, run through node), and bakes whose right answer is known: a bumpy
// height field over a flat LOD, a fine sphere over a coarse one, vertex colours, a repeating
// texture; gutters, determinism across thread counts, the command line.
#include "fixtures.h"
#include "meshlod/bake_files.h"
#include "meshlod/closest_point.h"
#include "meshlod/io.h"
#include "meshlod/simplify.h"
#include "meshlod/transfer.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>

namespace meshlod {
namespace {

namespace fs = std::filesystem;
const std::string meshlod_binary = MESHLOD_BINARY;

float angle_degrees(const Vec3f& a, const Vec3f& b) {
  return static_cast<float>(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0f, 1.0f)) * 180.0 / M_PI);
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// n x n grid over [0,1]^2 with z = height(x, y), analytic normals, UVs (x, 1 - y): image up is +y.
template <typename Height, typename Gradient>
Mesh make_height_field(int n, Height height, Gradient gradient) {
  Mesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const float x = float(i) / n, y = float(j) / n;
      m.positions.emplace_back(x, y, height(x, y));
      m.wedge_position.push_back(uint32_t(m.positions.size() - 1));
      const Vec2f g = gradient(x, y);
      m.normals.push_back(Vec3f(-g.x(), -g.y(), 1).normalized());
      m.uvs[0].emplace_back(x, 1 - y);
    }
  auto id = [&](int i, int j) { return uint32_t(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

Mesh make_flat_plane(int n) {
  return make_height_field(
      n, [](float, float) { return 0.0f; }, [](float, float) { return Vec2f(0, 0); });
}

// Icosphere with exact radial normals.
Mesh make_sphere(int subdivisions) {
  Mesh m = test::make_icosphere(subdivisions);
  m.normals.clear();
  for (uint32_t p : m.wedge_position) m.normals.push_back(m.positions[p].normalized());
  return m;
}

// An LOD ready for tangent-space baking into a size x size per-triangle atlas.
Mesh packed_with_tangents(Mesh lod, int size) {
  pack_triangles(lod, size);
  compute_tangents(lod);
  return lod;
}

BakeOptions normal_map_only(int size) {
  BakeOptions options;
  options.size = size;
  options.bake_color = false;
  return options;
}

// The barycentric UV of a surface point of a flat LOD triangle (for reading maps back).
Vec2f uv_at(const Mesh& lod, size_t t, const Vec3f& w) {
  return w[0] * lod.uvs[0][lod.triangles[t][0]] + w[1] * lod.uvs[0][lod.triangles[t][1]] +
         w[2] * lod.uvs[0][lod.triangles[t][2]];
}

// ---- Tangents ---------------------------------------------------------------------------------

TEST(Tangents, FlatPlaneFollowsUAndImageUp) {
  Mesh plane = make_flat_plane(2);
  compute_tangents(plane);
  ASSERT_EQ(plane.tangents.size(), plane.wedge_count());
  for (const Vec4f& t : plane.tangents) {
    EXPECT_NEAR(t.x(), 1, 1e-6);
    EXPECT_NEAR(t.y(), 0, 1e-6);
    EXPECT_NEAR(t.z(), 0, 1e-6);
    EXPECT_EQ(t.w(), 1) << "bitangent = w cross(n, t) must point up the image (+y here)";
  }
}

TEST(Tangents, MirroredUVsSplitTheSharedWedges) {
  Mesh plane = make_flat_plane(4);
  for (size_t w = 0; w < plane.wedge_count(); ++w) {
    const float x = plane.positions[plane.wedge_position[w]].x();
    plane.uvs[0][w].x() = 1 - std::fabs(2 * x - 1);  // the right half mirrors the left one
  }
  const size_t before = plane.wedge_count();
  compute_tangents(plane);
  EXPECT_EQ(plane.wedge_count(), before + 5) << "the 5 wedges on the mirror line need one copy per side";
  for (size_t t = 0; t < plane.triangles.size(); ++t) {
    const bool right =
        (plane.corner_position(t, 0) + plane.corner_position(t, 1) + plane.corner_position(t, 2)).x() > 1.5f;
    for (uint32_t w : plane.triangles[t]) {
      EXPECT_NEAR(plane.tangents[w].x(), right ? -1 : 1, 1e-5);
      EXPECT_EQ(plane.tangents[w].w(), right ? -1 : 1);
    }
  }
}

// Runs the npm package `mikktspace` on the triangle soup of `mesh`; returns 4 floats per corner,
// or an empty vector (with `why`) when node or the package is unavailable.
std::vector<float> reference_tangents(const Mesh& mesh, std::string& why) {
  if (test::run_command("node --version").exit_code != 0) {
    why = "node is not installed";
    return {};
  }
  const std::string prefix = MESHLOD_NODE_PREFIX;
  // CTest runs test cases in parallel: one installation at a time, under a lock.
  fs::create_directories(prefix);
  const auto install = test::run_command("flock " + prefix + "/.lock sh -c 'test -d " + prefix +
                                         "/node_modules/mikktspace || npm install --prefix " + prefix +
                                         " --no-audit --no-fund mikktspace@1.1.1'");
  if (install.exit_code != 0) {
    why = "npm could not install mikktspace: " + install.err.substr(0, 200);
    return {};
  }
  nlohmann::json soup = {
      {"position", nlohmann::json::array()}, {"normal", nlohmann::json::array()}, {"uv", nlohmann::json::array()}};
  for (const Triangle& t : mesh.triangles)
    for (uint32_t w : t) {
      for (int k = 0; k < 3; ++k) soup["position"].push_back(mesh.positions[mesh.wedge_position[w]][k]);
      for (int k = 0; k < 3; ++k) soup["normal"].push_back(mesh.normals[w][k]);
      for (int k = 0; k < 2; ++k) soup["uv"].push_back(mesh.uvs[0][w][k]);
    }
  const test::TempDir temp("mikktspace");
  const std::string& dir = temp.path();
  std::ofstream(dir + "/in.json") << soup.dump();
  std::ofstream(dir + "/run.js")
      << "const { generateTangents } = require('" << prefix << "/node_modules/mikktspace');\n"
      << "const fs = require('fs');\n"
      << "const s = JSON.parse(fs.readFileSync(process.argv[2]));\n"
      << "const t = generateTangents(new Float32Array(s.position), new Float32Array(s.normal),"
      << " new Float32Array(s.uv));\n"
      << "fs.writeFileSync(process.argv[3], JSON.stringify(Array.from(t)));\n";
  const auto r = test::run_command("node " + dir + "/run.js " + dir + "/in.json " + dir + "/out.json");
  if (r.exit_code != 0) {
    why = "node failed: " + r.err.substr(0, 300);
    return {};
  }
  std::vector<float> result = nlohmann::json::parse(slurp(dir + "/out.json")).get<std::vector<float>>();
  return result;
}

void expect_matches_reference(Mesh mesh, const char* label) {
  std::string why;
  const std::vector<float> reference = reference_tangents(mesh, why);
  if (reference.empty()) GTEST_SKIP() << "MikkTSpace oracle unavailable: " << why;
  ASSERT_EQ(reference.size(), 12 * mesh.triangles.size());
  compute_tangents(mesh);
  size_t compared = 0;
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const float* r = &reference[4 * (3 * t + k)];
      const Vec3f expected(r[0], r[1], r[2]);
      const Vec4f& ours = mesh.tangents[mesh.triangles[t][k]];
      // The package follows MikkTSpace's v-up convention on the UVs it is given (glTF's, v
      // down): its sign is the opposite of glTF's (the package's README says to flip it).
      EXPECT_EQ(ours.w(), -r[3]) << label << " triangle " << t << " corner " << k;
      if (expected.norm() < 0.5f) {
        EXPECT_LT(ours.head<3>().norm(), 1e-3f) << label << ": the reference has no tangent here";
        continue;
      }
      EXPECT_LT((ours.head<3>() - expected).norm(), 1e-3f) << label << " triangle " << t << " corner " << k << ": ours "
                                                           << ours.transpose() << " reference " << expected.transpose();
      ++compared;
    }
  EXPECT_GT(compared, 0u);
}

TEST(TangentOracle, UvSphereWithSeamAndPoles) {
  expect_matches_reference(test::make_uv_sphere(12, 24), "uv sphere");
}

TEST(TangentOracle, TexturedCube) {
  expect_matches_reference(test::make_textured_cube(3), "textured cube");
}

TEST(TangentOracle, MirroredUVs) {
  Mesh m = make_height_field(
      8, [](float x, float y) { return 0.1f * std::sin(3 * x) * std::cos(2 * y); },
      [](float x, float y) {
        return Vec2f(0.3f * std::cos(3 * x) * std::cos(2 * y), -0.2f * std::sin(3 * x) * std::sin(2 * y));
      });
  for (size_t w = 0; w < m.wedge_count(); ++w) m.uvs[0][w].x() = 1 - std::fabs(2 * m.uvs[0][w].x() - 1);
  expect_matches_reference(m, "mirrored height field");
}

TEST(TangentOracle, DegenerateUVs) {
  Mesh m = make_height_field(
      6, [](float x, float y) { return 0.05f * x * y; }, [](float x, float y) { return Vec2f(0.05f * y, 0.05f * x); });
  // Collapse the UVs of a row of vertices onto their left neighbours: zero-area UV triangles.
  for (size_t w = 0; w < m.wedge_count(); ++w)
    if (m.positions[m.wedge_position[w]].y() > 0.49f && m.positions[m.wedge_position[w]].y() < 0.51f)
      m.uvs[0][w].x() = std::floor(m.uvs[0][w].x() * 3) / 3;
  expect_matches_reference(m, "degenerate UVs");
}

// ---- Baking -----------------------------------------------------------------------------------

// A flat LOD under a bumpy original: the tangent-space map decodes to the analytic normals.
TEST(Bake, BumpyPlaneDecodesToAnalyticNormals) {
  const float amplitude = 0.02f, k = 4 * float(M_PI);
  auto height = [&](float x, float y) { return amplitude * std::sin(k * x) * std::sin(k * y); };
  auto gradient = [&](float x, float y) {
    return Vec2f(amplitude * k * std::cos(k * x) * std::sin(k * y), amplitude * k * std::sin(k * x) * std::cos(k * y));
  };
  const Mesh original = make_height_field(160, height, gradient);
  Mesh lod = make_flat_plane(1);
  compute_tangents(lod);
  const BakeResult result = bake(original, lod, normal_map_only(256));
  ASSERT_EQ(result.maps.size(), 1u);
  EXPECT_GT(result.stats.ray_hits, result.stats.samples * 99 / 100);
  const BakedMap& map = result.maps[0];
  std::mt19937 random(7);
  std::uniform_real_distribution<float> inside(0.05f, 0.95f);
  double sum = 0, worst = 0;
  for (int i = 0; i < 2000; ++i) {
    const float x = inside(random), y = inside(random);
    const Vec4f texel = sample_map(map, Vec2f(x, 1 - y));
    const Vec3f tangent_space = 2 * texel.head<3>().array() - 1;
    // Tangent +x, bitangent +y, normal +z (checked by FlatPlaneFollowsUAndImageUp).
    const Vec2f g = gradient(x, y);
    const float error = angle_degrees(tangent_space, Vec3f(-g.x(), -g.y(), 1));
    sum += error;
    worst = std::max<double>(worst, error);
  }
  EXPECT_LT(sum / 2000, 1.0) << "mean angle to the analytic normal, degrees";
  EXPECT_LT(worst, 4.0) << "largest angle to the analytic normal, degrees";
}

// A colour step along x = 1/2 on a fine plane, baked at 16 x 16 onto a flat LOD with 4 x 4
// samples: the step lies on the line between texel columns 7 and 8. The box filter's samples
// stay inside their texel: column 7 is black, 8 white. The tent filter's reach half a texel
// beyond it, a quarter of each axis' weight on the far side: columns 7 and 8 take 1/8 of the
// other colour, columns two texels away none.
TEST(Bake, TentFilterReachesHalfATexelBeyondTheTexel) {
  Mesh original = make_flat_plane(160);
  for (uint32_t p : original.wedge_position) {
    const float white = original.positions[p].x() >= 0.5f ? 1.0f : 0.0f;
    original.colors.emplace_back(white, white, white, 1);
  }
  Mesh lod = make_flat_plane(1);
  compute_tangents(lod);
  BakeOptions options;
  options.size = 16;
  options.supersample = 4;
  options.bake_normal = false;
  auto column = [&](const BakedMap& map, int x) {
    double sum = 0;
    for (int y = 0; y < 16; ++y) sum += map.texels[(size_t(y) * 16 + x) * 4];
    return sum / 16;
  };
  const BakeResult box = bake(original, lod, options);
  options.filter = SampleFilter::tent;
  const BakeResult tent = bake(original, lod, options);
  ASSERT_EQ(box.stats.samples, tent.stats.samples) << "as many samples either way";
  const BakedMap &b = box.maps[0], &t = tent.maps[0];
  EXPECT_LT(column(b, 7), 1e-3);
  EXPECT_GT(column(b, 8), 1 - 1e-3);
  EXPECT_NEAR(column(t, 7), 0.125, 0.01);
  EXPECT_NEAR(column(t, 8), 0.875, 0.01);
  EXPECT_LT(column(t, 6), 1e-3);
  EXPECT_GT(column(t, 9), 1 - 1e-3);
}

// A coarse sphere under a fine one: the map is flat, and gutters are filled with it too.
TEST(Bake, SphereLodMapIsFlatAndGuttersFilled) {
  const Mesh original = make_sphere(5);
  const Mesh lod = packed_with_tangents(make_sphere(2), 256);
  const BakeResult result = bake(original, lod, normal_map_only(256));
  const BakedMap& map = result.maps[0];
  double sum = 0, worst = 0;
  for (size_t i = 0; i < map.texels.size() / 3; ++i) {
    const Vec3f n = 2 * Vec3f(map.texels[3 * i], map.texels[3 * i + 1], map.texels[3 * i + 2]).array() - 1;
    const double error = angle_degrees(n, Vec3f(0, 0, 1));
    sum += error;
    worst = std::max(worst, error);
  }
  EXPECT_LT(sum / (map.texels.size() / 3), 0.5) << "mean degrees from (0.5, 0.5, 1) over every texel, gutters included";
  EXPECT_LT(worst, 3.0) << "no texel, covered or filled, may be far from flat";
  EXPECT_LT(result.stats.covered_texels, size_t(256 * 256)) << "the per-triangle atlas leaves gutters to fill";
}

// The baker traces its rays in packets of 16; each must answer as the single-ray query does.
TEST(Bake, PacketRaysMatchSingleRays) {
  const Mesh sphere = make_sphere(4);
  const SurfaceQuery query(sphere);
  std::vector<Ray> rays;
  for (int i = 0; i < 37; ++i) {  // not a multiple of 16: the last packet is partial
    const float a = 0.3f * i, b = 0.17f * i;
    const Vec3f origin = 0.8f * Vec3f(std::cos(a) * std::cos(b), std::sin(a) * std::cos(b), std::sin(b));
    // Every third one crosses the sphere (and is not unit length), every fifth is too short to reach it.
    const Vec3f direction = i % 3 == 0 ? Vec3f(-origin) : Vec3f(origin.normalized());
    rays.push_back({origin, direction, 0, i % 5 == 0 ? 0.05f : 3.0f});
  }
  std::vector<SurfacePoint> hits(rays.size());
  query.raycast(rays.data(), rays.size(), hits.data());
  size_t hit_count = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    const SurfacePoint single = query.raycast(rays[i].origin, rays[i].direction, rays[i].t_min, rays[i].t_max);
    ASSERT_EQ(hits[i].valid(), single.valid()) << "ray " << i;
    if (!single.valid()) continue;
    ++hit_count;
    EXPECT_EQ(hits[i].triangle, single.triangle) << "ray " << i;
    EXPECT_NEAR(hits[i].distance, single.distance, 1e-5f) << "ray " << i;
    EXPECT_LT((hits[i].point - single.point).norm(), 1e-5f) << "ray " << i;
  }
  EXPECT_EQ(hit_count, rays.size() - 8) << "the 8 short rays miss, all others hit the sphere";
}

// Vertex colours of a fine sphere, baked onto a coarse one, read back at the LOD's vertices.
TEST(Bake, VertexColorsReadBackAtLodVertices) {
  auto color_of = [](const Vec3f& p) {
    return Vec4f(0.5f + 0.45f * p.x(), 0.5f + 0.45f * p.y(), 0.5f + 0.45f * p.z(), 1);
  };
  Mesh original = make_sphere(5);
  for (uint32_t p : original.wedge_position) original.colors.push_back(color_of(original.positions[p]));
  Mesh lod = make_sphere(2);
  pack_triangles(lod, 512);
  BakeOptions options;
  options.size = 512;
  options.bake_normal = false;
  const test::TempDir temp("bake-colors");
  const std::string& dir = temp.path();
  const BakeResult result = bake(original, lod, options);
  write_map(result.maps[0], dir + "/color.png", ImageBits::uint8);
  const BakedMap decoded = read_map(dir + "/color.png");
  double worst = 0;
  for (size_t t = 0; t < lod.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      Vec3f w = Vec3f::Constant(0.02f);
      w[k] = 0.96f;  // just inside the corner: the map of this triangle, at its vertex
      const Vec4f baked = sample_map(decoded, uv_at(lod, t, w));
      const Vec4f expected = color_of(lod.corner_position(t, k));
      worst = std::max<double>(worst, (baked - expected).cwiseAbs().maxCoeff());
    }
  EXPECT_LT(worst, 0.02) << "largest channel difference at the LOD's vertices";
  for (size_t i = 3; i < decoded.texels.size(); i += 4)
    ASSERT_GT(decoded.texels[i], 0.99f) << "unfilled texel " << i / 4;
}

// The same on a real scan with vertex colours (the Smithsonian coral, colours derived from its
// texture) and a 2% LOD from the simplifier: colours vary at the scale of the scan's triangles, so
// the check is statistical: read back inside each LOD corner, compared with the original's colour
// at the closest point.
TEST(Bake, VertexColoredScanReadsBack) {
  MESHLOD_REQUIRE_SHARED(path, "smithsonian_usnm1145291/usnm_1145291_vcolor_DERIVED.ply");
  const Mesh original = load_mesh(path);
  SimplifyOptions simplify_options;
  simplify_options.target_triangles = original.triangles.size() / 50;
  Mesh lod = simplify(original, simplify_options).mesh;
  lod.colors.clear();
  pack_triangles(lod, 1024);
  BakeOptions options;
  options.size = 1024;
  options.bake_normal = false;
  const BakeResult result = bake(original, lod, options);
  const SurfaceQuery query(original);
  std::vector<float> differences;
  for (size_t t = 0; t < lod.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      Vec3f w = Vec3f::Constant(0.1f);
      w[k] = 0.8f;
      const Vec3f p =
          w[0] * lod.corner_position(t, 0) + w[1] * lod.corner_position(t, 1) + w[2] * lod.corner_position(t, 2);
      const SurfacePoint s = query.closest_point(p);
      const Triangle& o = original.triangles[s.triangle];
      const Vec4f expected = (1 - s.barycentric.x() - s.barycentric.y()) * original.colors[o[0]] +
                             s.barycentric.x() * original.colors[o[1]] + s.barycentric.y() * original.colors[o[2]];
      differences.push_back((sample_map(result.maps[0], uv_at(lod, t, w)) - expected).head<3>().cwiseAbs().maxCoeff());
    }
  std::sort(differences.begin(), differences.end());
  EXPECT_LT(differences[differences.size() / 2], 0.01) << "median channel difference";
  EXPECT_LT(differences[differences.size() * 9 / 10], 0.05) << "90th percentile channel difference";
}

// A plane textured with a smooth periodic image whose UVs run over [0,2] (wrap mode repeat),
// baked onto a per-triangle atlas: the baked colours are the texture at the original's UVs.
TEST(Bake, TextureResampledThroughOriginalUVsWithWrap) {
  const test::TempDir temp("bake-texture");
  const std::string& dir = temp.path();
  const int texture_size = 64;
  auto pattern = [](float u, float v) {
    return Vec4f(0.5f + 0.4f * std::sin(2 * float(M_PI) * u), 0.5f + 0.4f * std::cos(2 * float(M_PI) * v), 0.5f, 1);
  };
  BakedMap texture{"texture", texture_size, texture_size, 4, {}};
  for (int y = 0; y < texture_size; ++y)
    for (int x = 0; x < texture_size; ++x) {
      const Vec4f c = pattern((x + 0.5f) / texture_size, (y + 0.5f) / texture_size);
      texture.texels.insert(texture.texels.end(), c.data(), c.data() + 4);
    }
  write_map(texture, dir + "/texture.png", ImageBits::uint16);
  Mesh original = make_flat_plane(32);
  for (Vec2f& uv : original.uvs[0]) uv *= 2.0f;
  Material material;
  material.base_color_texture.path = dir + "/texture.png";
  original.materials = {material};
  Mesh lod = make_flat_plane(2);
  pack_triangles(lod, 256);
  BakeOptions options;
  options.size = 256;
  options.bake_normal = false;
  const BakeResult from_path = bake(original, lod, options);

  // The same texture as embedded bytes (as a GLB carries it) gives the same map.
  Mesh embedded = original;
  const std::string bytes = slurp(dir + "/texture.png");
  embedded.materials[0].base_color_texture =
      Texture{"", std::vector<uint8_t>(bytes.begin(), bytes.end()), "image/png", {}};
  EXPECT_EQ(bake(embedded, lod, options).maps[0].texels, from_path.maps[0].texels);

  std::mt19937 random(3);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  double worst = 0;
  for (int i = 0; i < 1000; ++i) {
    const size_t t = random() % lod.triangles.size();
    Vec3f w(unit(random), unit(random), unit(random));
    w /= w.sum();
    const Vec3f p =
        w[0] * lod.corner_position(t, 0) + w[1] * lod.corner_position(t, 1) + w[2] * lod.corner_position(t, 2);
    const Vec4f baked = sample_map(from_path.maps[0], uv_at(lod, t, w));
    worst = std::max<double>(worst, (baked - pattern(2 * p.x(), 2 * (1 - p.y()))).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 0.02) << "largest channel difference from the texture at the original's UV";
}

// Charts packed by their shapes fill the square, and none folds over itself: on the shipped
// head scan at 2,000 triangles they cover more than a fifth of it (boxes on a skyline, the
// packer before, covered 15%), and no texel lies inside two triangles (LSCM folds the charts
// that wrap round the saddles of a scan unless the growing stops there). The head goes in as
// positions only, so that the LOD the charts are packed for does not depend on how the
// simplifier treats the scan's UV seams: 21.9% now; with the seams, 24.4% before 60eb518 let
// collapses reach the seam corners (165 charts) and 19.8% after (192 charts, on a LOD of
// better triangles: mean quality 0.767 against 0.756).
TEST(Atlas, ChartsFillTheSquareWithoutFolds) {
  const Mesh scan = load_mesh(std::string(MESHLOD_SOURCE_DIR) + "/data/lee_perry_smith/LeePerrySmith.obj");
  Mesh head;
  head.positions = scan.positions;
  for (size_t t = 0; t < scan.triangles.size(); ++t) head.triangles.push_back(scan.position_triangle(t));
  head.wedge_position.resize(head.positions.size());
  std::iota(head.wedge_position.begin(), head.wedge_position.end(), 0u);
  SimplifyOptions options;
  options.target_triangles = 2000;
  options.normal_weight = options.uv_weight = options.color_weight = 0;
  Mesh lod = simplify(head, options).mesh;
  lod.uvs = {};
  constexpr int size = 512;
  const size_t charts = pack_charts(lod, size);
  EXPECT_LT(charts, lod.triangles.size() / 10);
  double area = 0;
  std::vector<uint8_t> claimed(size * size, 0);
  size_t claimed_twice = 0;
  for (const Triangle& t : lod.triangles) {
    const Vec2f a = size * lod.uvs[0][t[0]], b = size * lod.uvs[0][t[1]], c = size * lod.uvs[0][t[2]];
    auto edge = [](const Vec2f& p, const Vec2f& q, const Vec2f& r) {
      return (q.x() - p.x()) * (r.y() - p.y()) - (q.y() - p.y()) * (r.x() - p.x());
    };
    const float twice_area = edge(a, b, c);
    area += 0.5 * std::fabs(twice_area) / (size * size);
    if (twice_area == 0) continue;
    const Vec2f low = a.cwiseMin(b).cwiseMin(c), high = a.cwiseMax(b).cwiseMax(c);
    for (int y = std::max(0, int(low.y())); y <= std::min(size - 1, int(high.y())); ++y)
      for (int x = std::max(0, int(low.x())); x <= std::min(size - 1, int(high.x())); ++x) {
        const Vec2f p(x + 0.5f, y + 0.5f);
        if (edge(b, c, p) / twice_area > 1e-4f && edge(c, a, p) / twice_area > 1e-4f &&
            edge(a, b, p) / twice_area > 1e-4f)
          claimed_twice += claimed[y * size + x]++ > 0;
      }
  }
  EXPECT_GT(area, 0.2) << "share of the square the charts cover";
  EXPECT_EQ(claimed_twice, 0u) << "texels inside two triangles";
}

// Charts: a real atlas (far fewer charts than triangles), inside the square, no two triangles
// on the same texel, and a sphere baked through it is as flat as through the per-triangle one.
TEST(Atlas, ChartsDoNotOverlapAndBakeFlat) {
  Mesh lod = make_sphere(3);
  const size_t charts = pack_charts(lod, 512);
  EXPECT_LT(charts, lod.triangles.size() / 8) << "region growing should make multi-triangle charts";
  std::vector<int> claims(512 * 512, 0);
  for (size_t t = 0; t < lod.triangles.size(); ++t) {
    std::array<Vec2f, 3> c;
    for (int k = 0; k < 3; ++k) {
      c[k] = lod.uvs[0][lod.triangles[t][k]];
      ASSERT_TRUE(c[k].minCoeff() >= 0 && c[k].maxCoeff() <= 1) << "triangle " << t;
      c[k] *= 512.0f;
    }
    auto edge = [](const Vec2f& a, const Vec2f& b, const Vec2f& p) {
      return (b.x() - a.x()) * (p.y() - a.y()) - (b.y() - a.y()) * (p.x() - a.x());
    };
    const float area = edge(c[0], c[1], c[2]);
    for (int y = 0; y < 512; ++y)
      for (int x = 0; x < 512; ++x) {
        const Vec2f p(x + 0.5f, y + 0.5f);
        const float w0 = edge(c[1], c[2], p) / area, w1 = edge(c[2], c[0], p) / area, w2 = edge(c[0], c[1], p) / area;
        if (w0 > 1e-4f && w1 > 1e-4f && w2 > 1e-4f) ++claims[y * 512 + x];
      }
  }
  EXPECT_EQ(*std::max_element(claims.begin(), claims.end()), 1) << "a texel lies inside two triangles";
  const size_t used = std::count(claims.begin(), claims.end(), 1);
  EXPECT_GT(used, size_t(512 * 512 / 4)) << "the packing should use a fair share of the square";

  compute_tangents(lod);
  const BakeResult result = bake(make_sphere(5), lod, normal_map_only(512));
  double sum = 0;
  for (size_t i = 0; i < result.maps[0].texels.size() / 3; ++i)
    sum += angle_degrees(2 * Vec3f(&result.maps[0].texels[3 * i]).array() - 1, Vec3f(0, 0, 1));
  EXPECT_LT(sum / (result.maps[0].texels.size() / 3), 0.5) << "mean degrees from flat";
}

TEST(Bake, SameBytesForAnyThreadCount) {
  const Mesh original = make_height_field(
      64, [](float x, float y) { return 0.03f * std::sin(9 * x + 4 * y); },
      [](float x, float y) { return Vec2f(0.27f * std::cos(9 * x + 4 * y), 0.12f * std::cos(9 * x + 4 * y)); });
  const Mesh lod = packed_with_tangents(make_flat_plane(3), 128);
  BakeOptions options = normal_map_only(128);
  options.bake_displacement = true;
  const test::TempDir temp("bake-determinism");
  const std::string& dir = temp.path();
  std::vector<std::string> files;
  for (int threads : {1, 2, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    const BakeResult result = bake(original, lod, options);
    for (const BakedMap& map : result.maps) {
      const std::string path = dir + "/" + map.name + std::to_string(files.size()) + ".png";
      write_map(map, path, ImageBits::uint8);
      files.push_back(slurp(path));
    }
  }
  ASSERT_EQ(files.size(), 6u);
  for (size_t i = 2; i < files.size(); ++i) EXPECT_EQ(files[i], files[i % 2]) << "run " << i / 2 << " map " << i % 2;
}

// UV transfer onto an LOD without UVs: every LOD corner gets the original's UV at its place,
// and no LOD triangle straddles the original's seam at u = 0 / 1.
TEST(UvTransfer, FollowsTheOriginalAndRespectsItsSeam) {
  const Mesh original = test::make_uv_sphere(24, 48);
  Mesh lod = make_sphere(2);
  const double distortion = transfer_uvs(original, lod);
  EXPECT_LT(distortion, 0.05) << "mean |log| area ratio against the original's own mapping";
  ASSERT_EQ(lod.uvs[0].size(), lod.wedge_count());
  size_t checked = 0;
  for (size_t t = 0; t < lod.triangles.size(); ++t) {
    bool near_pole = false;
    for (int k = 0; k < 3; ++k) near_pole |= std::fabs(lod.corner_position(t, k).z()) > 0.8f;
    if (near_pole) continue;  // the uv sphere's u is singular there
    float u_min = 2, u_max = -1;
    for (int k = 0; k < 3; ++k) {
      const Vec3f p = lod.corner_position(t, k).normalized();
      const Vec2f uv = lod.uvs[0][lod.triangles[t][k]];
      u_min = std::min(u_min, uv.x());
      u_max = std::max(u_max, uv.x());
      float u = std::atan2(p.y(), p.x()) / (2 * float(M_PI));
      u -= std::round(u - uv.x());  // the same turn as the transferred u
      EXPECT_NEAR(uv.x(), u, 0.01f) << "triangle " << t;
      EXPECT_NEAR(uv.y(), std::acos(p.z()) / float(M_PI), 0.01f) << "triangle " << t;
      ++checked;
    }
    EXPECT_LT(u_max - u_min, 0.5f) << "triangle " << t << " straddles the seam";
  }
  EXPECT_GT(checked, 500u);
}

// ---- Command line -----------------------------------------------------------------------------

TEST(BakeCli, WritesMapsLodAndSummary) {
  const test::TempDir temp("bake-cli");
  const std::string& dir = temp.path();
  save_mesh(make_sphere(4), dir + "/original.ply");
  save_mesh(test::make_icosphere(1), dir + "/lod.ply");
  const auto r = test::run_command(
      meshlod_binary + " bake " + dir + "/original.ply " + dir + "/lod.ply -o " + dir +
      "/out --size 128 --maps normal,displacement --bits 16 --threads 2 --atlas triangles --filter tent");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto summary = nlohmann::json::parse(slurp(dir + "/out/summary.json"));
  EXPECT_EQ(summary["atlas"], "triangles");
  EXPECT_EQ(summary["filter"], "tent");
  EXPECT_EQ(summary["size"], 128);
  EXPECT_GT(summary["stats"]["ray_hit_rate"].get<double>(), 0.95);
  EXPECT_TRUE(fs::exists(dir + "/out/normal.png"));
  EXPECT_TRUE(fs::exists(dir + "/out/displacement.png"));
  const Mesh baked_lod = load_mesh(dir + "/out/lod.glb");
  EXPECT_EQ(baked_lod.triangles.size(), 80u);
  ASSERT_EQ(baked_lod.materials.size(), 1u);
  EXPECT_FALSE(baked_lod.materials[0].normal_texture.empty());
  EXPECT_EQ(read_map(dir + "/out/normal.png").width, 128);
  EXPECT_NE(slurp(dir + "/out/lod.glb").find("\"TANGENT\""), std::string::npos) << "the GLB carries the tangents";

  // Defaults: an LOD without UVs gets the chart atlas.
  const auto defaults = test::run_command(meshlod_binary + " bake " + dir + "/original.ply " + dir + "/lod.ply -o " +
                                          dir + "/out2 --size 256");
  ASSERT_EQ(defaults.exit_code, 0) << defaults.err;
  const auto default_summary = nlohmann::json::parse(slurp(dir + "/out2/summary.json"));
  EXPECT_EQ(default_summary["atlas"], "charts");
  EXPECT_EQ(default_summary["filter"], "box");
  EXPECT_FALSE(fs::exists(dir + "/out2/color.png")) << "no colour source, so no colour map by default";
}

// --compress: normal.dds (BC5) and color.dds (BC1) beside the PNGs, with their whole mip chains,
// readable by OpenImageIO, referenced from lod.glb through MSFT_texture_dds, and the summary's
// per-level errors within the bounds; the same bytes on every run.
TEST(BakeCli, CompressWritesDdsChainsAndReportsTheirError) {
  const test::TempDir temp("bake-cli-compress");
  const std::string& dir = temp.path();
  Mesh original = make_sphere(5);
  for (uint32_t p : original.wedge_position) {
    const Vec3f& x = original.positions[p];
    original.colors.push_back(Vec4f(0.5f + 0.45f * x.x(), 0.5f + 0.45f * x.y(), 0.5f + 0.45f * x.z(), 1));
  }
  save_mesh(original, dir + "/original.ply");
  save_mesh(test::make_icosphere(1), dir + "/lod.ply");
  const std::string command =
      meshlod_binary + " bake " + dir + "/original.ply " + dir + "/lod.ply -o " + dir + "/out --size 256 --compress";
  const auto r = test::run_command(command);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"normal", "color"}) {
    const std::string path = dir + "/out/" + name + ".dds";
    ASSERT_TRUE(fs::exists(path)) << path;
    const auto info = test::run_command("oiiotool --info -v " + path);
    EXPECT_EQ(info.exit_code, 0) << info.err;
    EXPECT_NE(info.out.find("MIP-map levels: 256x256 128x128 64x64 32x32 16x16 8x8 4x4 2x2 1x1"), std::string::npos)
        << info.out;
  }
  const auto summary = nlohmann::json::parse(slurp(dir + "/out/summary.json"));
  const auto& normal = summary["compressed"]["normal"];
  EXPECT_EQ(normal["format"], "BC5");
  EXPECT_EQ(normal["levels"].size(), 9u);
  EXPECT_LT(normal["levels"][0]["mean_angle_degrees"].get<double>(), 2.0);
  EXPECT_LT(normal["levels"][0]["p99_angle_degrees"].get<double>(), 6.0);
  EXPECT_EQ(summary["compressed"]["color"]["format"], "BC1");
  EXPECT_GT(summary["compressed"]["color"]["levels"][0]["psnr_db"].get<double>(), 30.0);
  EXPECT_GE(summary["mips"]["clean_down_to_level"].get<int>(), 1);
  const std::string glb = slurp(dir + "/out/lod.glb");
  EXPECT_NE(glb.find("MSFT_texture_dds"), std::string::npos);
  EXPECT_NE(glb.find("image/vnd-ms.dds"), std::string::npos);
  const std::string first_normal = slurp(dir + "/out/normal.dds"), first_color = slurp(dir + "/out/color.dds");
  ASSERT_EQ(test::run_command(command + " --threads 1").exit_code, 0);
  EXPECT_TRUE(slurp(dir + "/out/normal.dds") == first_normal) << "byte-identical across runs and thread counts";
  EXPECT_TRUE(slurp(dir + "/out/color.dds") == first_color) << "byte-identical across runs and thread counts";
  const auto exr = test::run_command(command + " --format exr");
  EXPECT_EQ(exr.exit_code, 2) << "block compression takes 8-bit levels";
  EXPECT_NE(exr.err.find("--compress needs PNG maps"), std::string::npos) << exr.err;
  const auto object = test::run_command(command + " --space object");
  EXPECT_EQ(object.exit_code, 2) << "BC5 cannot hold object-space normals";
  EXPECT_NE(object.err.find("--compress needs --space tangent"), std::string::npos) << object.err;
}

TEST(BakeCli, BadInputNamesTheFileAndWritesNothing) {
  const test::TempDir temp("bake-cli-bad");
  const std::string& dir = temp.path();
  save_mesh(make_sphere(2), dir + "/lod.ply");
  std::ofstream(dir + "/broken.ply") << "ply\nformat ascii 1.0\nelement vertex 3\n";
  const auto r =
      test::run_command(meshlod_binary + " bake " + dir + "/broken.ply " + dir + "/lod.ply -o " + dir + "/out");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("meshlod bake: " + dir + "/broken.ply: "), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/out"));
  const auto usage = test::run_command(meshlod_binary + " bake " + dir + "/lod.ply " + dir + "/lod.ply -o " + dir +
                                       "/out --supersample 9");
  EXPECT_EQ(usage.exit_code, 2);
}

}  // namespace
}  // namespace meshlod
