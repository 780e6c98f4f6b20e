// `meshlod build`: the GLB's MSFT_lod structure, the report, determinism, --split, batches
// with a failing asset, and the Khronos glTF-Validator as the judge of the files.
#include "fixtures.h"
#include "meshlod/io.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>

namespace meshlod {
namespace {

namespace fs = std::filesystem;

const std::string meshlod_binary = MESHLOD_BINARY;
const std::string head = std::string(MESHLOD_SOURCE_DIR) + "/data/lee_perry_smith/LeePerrySmith.obj";

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The JSON chunk of a GLB (the first chunk, after the 12-byte header and its 8-byte header).
nlohmann::json glb_json(const std::string& path) {
  const std::string bytes = read_bytes(path);
  EXPECT_GT(bytes.size(), 20u);
  uint32_t length = 0;
  std::memcpy(&length, bytes.data() + 12, 4);
  return nlohmann::json::parse(bytes.substr(20, length));
}

TEST(Build, WritesMsftLodGlbAndReport) {
  const test::TempDir temp("build-head");
  const std::string& dir = temp.path();
  const auto r =
      test::run_command(meshlod_binary + " build " + head + " -o " + dir + "/head.glb --levels 0.25,0.05 --no-timings");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("LOD2"), std::string::npos) << r.out;

  const nlohmann::json gltf = glb_json(dir + "/head.glb");
  EXPECT_EQ(gltf["extensionsUsed"], nlohmann::json::array({"MSFT_lod"}));
  EXPECT_EQ(gltf["scenes"][0]["nodes"], nlohmann::json::array({0}));
  EXPECT_EQ(gltf["nodes"][0]["extensions"]["MSFT_lod"]["ids"], nlohmann::json::array({1, 2}));
  EXPECT_EQ(gltf["meshes"].size(), 3u);
  EXPECT_EQ(gltf["images"].size(), 2u);     // the color and normal maps, stored once for all levels
  EXPECT_EQ(gltf["materials"].size(), 1u);  // equal materials are shared
  const auto coverage = gltf["nodes"][0]["extras"]["MSFT_screencoverage"];
  ASSERT_EQ(coverage.size(), 3u);
  EXPECT_GT(coverage[0].get<double>(), coverage[1].get<double>());
  EXPECT_GT(coverage[1].get<double>(), 0.0);
  EXPECT_EQ(coverage[2].get<double>(), 0.0);

  const nlohmann::json report = nlohmann::json::parse(read_bytes(dir + "/head.report.json"));
  ASSERT_EQ(report["levels"].size(), 3u);
  const size_t input = report["input"]["triangles"];
  for (int level : {1, 2}) {
    const auto& l = report["levels"][level];
    const double ratio = level == 1 ? 0.25 : 0.05;
    EXPECT_NEAR(l["triangles"].get<double>(), ratio * input, 0.01 * ratio * input);
    for (const char* side : {"a_to_b", "b_to_a"}) EXPECT_GT(l["hausdorff"][side]["max"].get<double>(), 0.0);
    EXPECT_EQ(l["screen_coverage"], coverage[level]);
    EXPECT_FALSE(l.contains("seconds"));  // --no-timings
  }
  EXPECT_EQ(report["levels"][0]["screen_coverage"], coverage[0]);
  // A viewer that ignores MSFT_lod sees LOD0, the original.
  EXPECT_EQ(load_mesh(dir + "/head.glb").triangles.size(), input);
}

// --fit: every level lies closer to the original. The fit lowers the squared distances both
// ways, which the symmetric RMS measures (over the samples of both surfaces), and with them
// the largest distance; neither one-sided RMS may grow.
TEST(Build, FitBringsEveryLevelCloser) {
  const test::TempDir temp("build-fit");
  const std::string& dir = temp.path();
  double rms[2][2] = {}, max[2][2] = {}, one_sided[2][2][2] = {};  // [fit][level]([side])
  for (int fit : {0, 1}) {
    const std::string out = dir + "/head" + std::to_string(fit) + ".glb";
    const auto r = test::run_command(meshlod_binary + " build " + head + " -o " + out +
                                     " --levels 0.25,0.05 --no-timings --fit " + std::to_string(3 * fit));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json report =
        nlohmann::json::parse(read_bytes(dir + "/head" + std::to_string(fit) + ".report.json"));
    for (int level : {1, 2}) {
      const auto& h = report["levels"][level]["hausdorff"]["symmetric"];
      rms[fit][level - 1] = h["rms"].get<double>();
      max[fit][level - 1] = h["max"].get<double>();
      const auto& sides = report["levels"][level]["hausdorff"];
      one_sided[fit][level - 1][0] = sides["a_to_b"]["rms"].get<double>();
      one_sided[fit][level - 1][1] = sides["b_to_a"]["rms"].get<double>();
    }
  }
  for (int level : {0, 1}) {
    EXPECT_LT(rms[1][level], 0.98 * rms[0][level]) << "LOD" << level + 1;
    EXPECT_LT(max[1][level], max[0][level]) << "LOD" << level + 1;
    for (int side : {0, 1}) EXPECT_LE(one_sided[1][level][side], one_sided[0][level][side]) << "LOD" << level + 1;
  }
}

TEST(Build, SameBytesForAnyRunAndThreadCount) {
  const test::TempDir temp("build-determinism");
  const std::string& dir = temp.path();
  // Runs into the same path, one after the other, so that the reports name the same output.
  std::vector<std::string> glbs, reports;
  for (int threads : {1, 2, 2}) {
    const auto r =
        test::run_command(meshlod_binary + " build " + head + " -o " + dir +
                          "/head.glb --levels 0.3,0.1 --no-timings --quiet --threads " + std::to_string(threads));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(r.out.empty());  // --quiet
    glbs.push_back(read_bytes(dir + "/head.glb"));
    reports.push_back(read_bytes(dir + "/head.report.json"));
  }
  for (size_t i = 1; i < glbs.size(); ++i) {
    EXPECT_TRUE(glbs[i] == glbs[0]) << "run " << i;
    EXPECT_TRUE(reports[i] == reports[0]) << "run " << i;
  }
}

TEST(Build, SplitWritesOneFilePerLevel) {
  const test::TempDir temp("build-split");
  const std::string& dir = temp.path();
  const auto r = test::run_command(meshlod_binary + " build " + head + " -o " + dir +
                                   "/head.glb --levels 0.5,0.1 --split --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/head.glb"));
  const nlohmann::json report = nlohmann::json::parse(read_bytes(dir + "/head.report.json"));
  for (int level = 0; level < 3; ++level) {
    const std::string file = dir + "/head_LOD" + std::to_string(level) + ".glb";
    ASSERT_TRUE(fs::exists(file)) << file;
    EXPECT_EQ(load_mesh(file).triangles.size(), report["levels"][level]["triangles"].get<size_t>());
  }
}

// One bad asset in a batch: its one-line error, a non-zero exit, nothing written for it, and
// the good assets built all the same.
TEST(Build, BatchReportsAFailedAssetAndBuildsTheOthers) {
  const test::TempDir temp("build-batch");
  const std::string& dir = temp.path();
  save_mesh(test::make_torus(32, 16), dir + "/torus.ply");
  { std::ofstream(dir + "/broken.ply") << "ply\nformat ascii 1.0\nelement vertex 3\n"; }
  const auto r = test::run_command(meshlod_binary + " build " + dir + "/torus.ply " + dir + "/broken.ply " + dir +
                                   "/missing.obj --outdir " + dir + "/out --jobs 2 --levels 0.5");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(fs::exists(dir + "/out/torus.glb"));
  EXPECT_TRUE(fs::exists(dir + "/out/torus.report.json"));
  EXPECT_FALSE(fs::exists(dir + "/out/broken.glb"));
  EXPECT_FALSE(fs::exists(dir + "/out/missing.glb"));
  EXPECT_NE(r.err.find("meshlod build: " + dir + "/broken.ply: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("meshlod build: " + dir + "/missing.obj: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("2 of 3 assets failed"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("torus.glb"), std::string::npos) << r.out;
  size_t files = 0;
  for (const auto& entry : fs::directory_iterator(dir + "/out")) files += entry.is_regular_file();
  EXPECT_EQ(files, 2u);  // no temporary left behind

  const auto single = test::run_command(meshlod_binary + " build " + dir + "/broken.ply -o " + dir + "/b.glb");
  EXPECT_EQ(single.exit_code, 1);
  EXPECT_EQ(std::count(single.err.begin(), single.err.end(), '\n'), 1) << single.err;
  EXPECT_EQ(single.err.rfind("meshlod build: " + dir + "/broken.ply: ", 0), 0u) << single.err;
  EXPECT_EQ(test::run_command(meshlod_binary + " build " + dir + "/torus.ply -o " + dir + "/t.obj").exit_code, 2);
  EXPECT_EQ(test::run_command(meshlod_binary + " build " + dir + "/torus.ply -o " + dir + "/t.glb --levels 0.5,0.7")
                .exit_code,
            2);
}

// The Khronos validator, installed by scripts/install-deps.sh: an untextured asset, and the
// textured head with normal and colour maps baked onto its levels (tangents on every level).
TEST(Build, GlbPassesTheKhronosValidator) {
  const std::string modules = std::string(MESHLOD_SOURCE_DIR) + "/.npm-tools/node_modules";
  if (!fs::exists(modules + "/gltf-validator")) GTEST_SKIP() << "gltf-validator missing: run scripts/install-deps.sh";
  const test::TempDir temp("build-validator");
  const std::string& dir = temp.path();
  save_mesh(test::make_torus(48, 24), dir + "/torus.ply");
  ASSERT_EQ(
      test::run_command(meshlod_binary + " build " + dir + "/torus.ply -o " + dir + "/torus.glb --quiet").exit_code, 0);
  ASSERT_EQ(test::run_command(meshlod_binary + " build " + head + " -o " + dir +
                              "/head.glb --levels 0.1,0.02 --bake normal,color "
                              "--texture-size 256 --quiet")
                .exit_code,
            0);
  for (const char* name : {"torus.glb", "head.glb"}) {
    const auto v = test::run_command("node " + std::string(MESHLOD_SOURCE_DIR) + "/tests/tools/gltf_validate.mjs " +
                                     modules + " " + dir + "/" + name);
    ASSERT_EQ(v.exit_code, 0) << v.err;
    const nlohmann::json result = nlohmann::json::parse(v.out);
    EXPECT_EQ(result["errors"], 0) << name << ": " << v.out;
    EXPECT_EQ(result["warnings"], 0) << name << ": " << v.out;
  }
}

// --bake: each level below LOD0 gets its own material with a normal and a colour map baked from
// the original, TANGENT, and bake statistics in the report.
TEST(Build, BakesMapsOntoEveryLevel) {
  const test::TempDir temp("build-bake");
  const std::string& dir = temp.path();
  const auto r =
      test::run_command(meshlod_binary + " build " + head + " -o " + dir +
                        "/head.glb --levels 0.1,0.02 --bake normal,color --texture-size 256 --no-timings --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json gltf = glb_json(dir + "/head.glb");
  ASSERT_EQ(gltf["materials"].size(), 3u);  // the original's and one per baked level
  EXPECT_EQ(gltf["images"].size(), 6u);
  for (int level = 1; level < 3; ++level) {
    const auto& primitive = gltf["meshes"][level]["primitives"][0];
    EXPECT_TRUE(primitive["attributes"].contains("TANGENT"));
    const auto& material = gltf["materials"][primitive["material"].get<int>()];
    EXPECT_TRUE(material.contains("normalTexture"));
    EXPECT_TRUE(material["pbrMetallicRoughness"].contains("baseColorTexture"));
  }
  const nlohmann::json report = nlohmann::json::parse(read_bytes(dir + "/head.report.json"));
  for (int level = 1; level < 3; ++level) {
    const auto& bake = report["levels"][level]["bake"];
    EXPECT_EQ(bake["atlas"], "keep");  // the simplifier kept the head's UVs
    EXPECT_GT(bake["ray_hit_rate"].get<double>(), 0.9);
    EXPECT_LT(bake["miss_rate"].get<double>(), 0.01);
  }
  // Deterministic with the bake too.
  const std::string first = read_bytes(dir + "/head.glb");
  ASSERT_EQ(test::run_command(
                meshlod_binary + " build " + head + " -o " + dir +
                "/head.glb --levels 0.1,0.02 --bake normal,color --texture-size 256 --no-timings --quiet --threads 1")
                .exit_code,
            0);
  EXPECT_TRUE(read_bytes(dir + "/head.glb") == first);
}

// A level baked into a new atlas is simplified without the original's UVs, whose seams would
// hold it: always with `--atlas charts`, and with `auto` once they hold a level. Here every
// triangle of a sphere is its own UV chart, so that every position is a seam corner: kept with
// the corners locked, the UVs let no edge collapse; unlocked, the corners move along the seams
// and each face keeps its chart's UVs.
TEST(Build, NewAtlasLetsTheLevelsLeaveTheUvSeams) {
  const test::TempDir temp("build-new-atlas");
  const std::string& dir = temp.path();
  save_mesh(test::make_sphere_of_charts(3), dir + "/charts.obj");
  auto build = [&](const std::string& atlas, const std::string& flags = "") {
    const auto r = test::run_command(meshlod_binary + " build " + dir + "/charts.obj -o " + dir + "/" + atlas +
                                     ".glb --levels 0.25 --bake normal --texture-size 64 --atlas " + atlas +
                                     " --no-timings --quiet " + flags);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return std::pair(r.err, nlohmann::json::parse(read_bytes(dir + "/" + atlas + ".report.json"))["levels"][1]);
  };
  const auto [locked_warning, locked] = build("keep", "--lock-seam-corners");
  EXPECT_EQ(locked["triangles"], 1280);
  EXPECT_EQ(locked["held_by"]["seam_corners"], 642);
  EXPECT_NE(locked_warning.find("--atlas charts may let it go further"), std::string::npos) << locked_warning;
  EXPECT_NE(locked_warning.find("without --lock-seam-corners it may go further"), std::string::npos) << locked_warning;
  const auto [kept_warning, kept] = build("keep");
  EXPECT_EQ(kept["target_reached"], true);
  EXPECT_EQ(kept["bake"]["atlas"], "keep");
  EXPECT_EQ(kept_warning.find("warning"), std::string::npos) << kept_warning;

  for (const std::string atlas : {"charts", "auto"}) {
    const auto [packed_warning, packed] = build(atlas);
    EXPECT_EQ(packed["target_reached"], true) << atlas;
    EXPECT_LE(packed["triangles"].get<int>(), 320 + 3) << atlas;
    EXPECT_EQ(packed["bake"]["atlas"], "charts") << atlas;
    EXPECT_LT(packed["hausdorff"]["symmetric"]["max_pct"].get<double>(), 2.0) << atlas;
    EXPECT_EQ(packed_warning.find("warning"), std::string::npos) << packed_warning;
  }
}

// `auto` keeps the original's UVs on the levels that reach their targets with them: the YCB
// banana's atlas lets it reach 25%, and holds it at 764 triangles for 3% (472).
TEST(Build, AutoAtlasLeavesTheUvSeamsWhereTheyHoldALevel) {
  MESHLOD_REQUIRE_SHARED(banana, "ycb_011_banana/textured_simple_reoriented.obj");
  const test::TempDir temp("build-auto-atlas");
  const std::string& dir = temp.path();
  auto build = [&](const std::string& name, const std::string& flags) {
    const auto r = test::run_command(meshlod_binary + " build " + banana + " -o " + dir + "/" + name +
                                     ".glb --levels 0.25,0.03 --texture-size 128 --quiet " + flags);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return std::pair(r.err, nlohmann::json::parse(read_bytes(dir + "/" + name + ".report.json"))["levels"]);
  };
  const auto [warnings, levels] = build("banana", "--bake normal,color");
  EXPECT_EQ(warnings.find("warning"), std::string::npos) << warnings;
  EXPECT_EQ(levels[1]["bake"]["atlas"], "keep");
  EXPECT_EQ(levels[1]["target_reached"], true);
  EXPECT_EQ(levels[2]["bake"]["atlas"], "charts");
  EXPECT_EQ(levels[2]["target_reached"], true);
  EXPECT_LT(levels[2]["hausdorff"]["symmetric"]["max_pct"].get<double>(), 1.0);  // 0.40%

  // Without a colour map to replace it, the original's texture needs its UVs: they stay, and
  // the seam corners move along the seams instead.
  const auto [normal_warnings, normal_levels] = build("normal", "--bake normal");
  EXPECT_EQ(normal_warnings.find("warning"), std::string::npos) << normal_warnings;
  EXPECT_EQ(normal_levels[2]["bake"]["atlas"], "keep");
  EXPECT_EQ(normal_levels[2]["target_reached"], true);
  // With the corners locked, they hold it, and a colour map would let it go further.
  const auto [locked_warnings, locked_levels] = build("locked", "--bake normal --lock-seam-corners");
  EXPECT_EQ(locked_levels[2]["target_reached"], false);
  EXPECT_NE(locked_warnings.find("warning: LOD2 stopped at"), std::string::npos) << locked_warnings;
  EXPECT_NE(locked_warnings.find("--bake normal,color may let it go further"), std::string::npos) << locked_warnings;
  const nlohmann::json gltf = glb_json(dir + "/normal.glb");
  const auto& primitive = gltf["meshes"][2]["primitives"][0];
  EXPECT_TRUE(gltf["materials"][primitive["material"].get<int>()]["pbrMetallicRoughness"].contains("baseColorTexture"));
}

// --compress: every baked texture also references a DDS (BC5 normals, BC1 colour, mips
// included) through MSFT_texture_dds, used but not required; the PNG stays its source. The
// DDS files read back through OpenImageIO, the validator finds no error, and the report gives
// the compression errors per level.
TEST(Build, CompressEmbedsDdsThroughMsftTextureDds) {
  const test::TempDir temp("build-compress");
  const std::string& dir = temp.path();
  const std::string command =
      meshlod_binary + " build " + head + " -o " + dir +
      "/head.glb --levels 0.1,0.02 --bake normal,color --texture-size 256 --compress --no-timings --quiet";
  const auto r = test::run_command(command);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json gltf = glb_json(dir + "/head.glb");
  const auto& used = gltf["extensionsUsed"];
  EXPECT_NE(std::find(used.begin(), used.end(), "MSFT_texture_dds"), used.end()) << used;
  EXPECT_FALSE(gltf.contains("extensionsRequired"));
  const std::string glb = read_bytes(dir + "/head.glb");
  uint32_t json_length = 0;
  std::memcpy(&json_length, glb.data() + 12, 4);
  const size_t bin = 20 + json_length + 8;
  size_t dds_textures = 0;
  for (const auto& texture : gltf["textures"]) {
    if (!texture.contains("extensions")) continue;  // the original's own textures on LOD0
    ++dds_textures;
    EXPECT_EQ(gltf["images"][texture["source"].get<int>()]["mimeType"], "image/png");
    const auto& image = gltf["images"][texture["extensions"]["MSFT_texture_dds"]["source"].get<int>()];
    EXPECT_EQ(image["mimeType"], "image/vnd-ms.dds");
    const auto& view = gltf["bufferViews"][image["bufferView"].get<int>()];
    const std::string dds = glb.substr(bin + view.value("byteOffset", 0), view["byteLength"].get<size_t>());
    EXPECT_EQ(dds.substr(0, 4), "DDS ");
    const std::string path = dir + "/texture" + std::to_string(dds_textures) + ".dds";
    std::ofstream(path, std::ios::binary) << dds;
    const auto info = test::run_command("oiiotool --info -v " + path);
    EXPECT_EQ(info.exit_code, 0) << info.err;
    EXPECT_NE(info.out.find("256 x  256"), std::string::npos) << info.out;
    EXPECT_NE(info.out.find("MIP-map levels: 256x256 128x128 64x64"), std::string::npos) << info.out;
  }
  EXPECT_EQ(dds_textures, 4u) << "a normal and a colour map on each of the two levels";

  const nlohmann::json report = nlohmann::json::parse(read_bytes(dir + "/head.report.json"));
  for (int level = 1; level < 3; ++level) {
    const auto& bake = report["levels"][level]["bake"];
    EXPECT_GE(bake["mips"]["clean_share"].size(), 9u);
    const auto& normal = bake["compressed"]["normal"];
    EXPECT_EQ(normal["format"], "BC5");
    EXPECT_GT(normal["ratio"].get<double>(), 3.9);
    EXPECT_LT(normal["levels"][0]["mean_angle_degrees"].get<double>(), 2.0);
    EXPECT_LT(normal["levels"][0]["p99_angle_degrees"].get<double>(), 6.0);
    const auto& color = bake["compressed"]["color"];
    EXPECT_EQ(color["format"], "BC1");
    EXPECT_GT(color["ratio"].get<double>(), 7.9);
    EXPECT_GT(color["levels"][0]["psnr_db"].get<double>(), 25.0);
  }

  const std::string modules = std::string(MESHLOD_SOURCE_DIR) + "/.npm-tools/node_modules";
  if (fs::exists(modules + "/gltf-validator")) {
    const auto v = test::run_command("node " + std::string(MESHLOD_SOURCE_DIR) + "/tests/tools/gltf_validate.mjs " +
                                     modules + " " + dir + "/head.glb");
    ASSERT_EQ(v.exit_code, 0) << v.err;
    const nlohmann::json result = nlohmann::json::parse(v.out);
    EXPECT_EQ(result["errors"], 0) << v.out;
    // The validator knows no DDS: each DDS image gives a warning for its mimeType and one for
    // its unrecognized bytes, and nothing else may warn.
    EXPECT_EQ(result["warnings"], 2 * dds_textures) << v.out;
    for (const std::string message : result["messages"]) {
      if (message.rfind("1 ", 0) != 0) continue;  // severity 1: warnings
      EXPECT_TRUE(message.find("'image/vnd-ms.dds'") != std::string::npos ||
                  message.find("IMAGE_UNRECOGNIZED_FORMAT") != std::string::npos)
          << message;
    }
  }
  const std::string first = read_bytes(dir + "/head.glb");
  ASSERT_EQ(test::run_command(command + " --threads 1").exit_code, 0);
  EXPECT_TRUE(read_bytes(dir + "/head.glb") == first) << "byte-identical across thread counts";
  EXPECT_EQ(test::run_command(meshlod_binary + " build " + head + " -o " + dir + "/x.glb --compress").exit_code, 2)
      << "--compress needs --bake";
}

// cmake/MeshLOD.cmake in a tiny Ninja project: the first build makes the LODs, the second does
// nothing, and an options change builds them again.
TEST(Build, CMakeModuleRebuildsOnlyWhenSomethingChanged) {
  const test::TempDir temp("build-cmake");
  const std::string& dir = temp.path();
  save_mesh(test::make_torus(32, 16), dir + "/torus.ply");
  const std::string source = std::string(MESHLOD_SOURCE_DIR);
  auto configure = [&](const std::string& options) {
    return test::run_command("cmake -G Ninja -S " + source + "/tests/cmake_module -B " + dir +
                             "/build -DMESHLOD_SOURCE_DIR=" + source + " -DMESHLOD_EXECUTABLE=" + meshlod_binary +
                             " -DASSET=" + dir + "/torus.ply" + " '-DLOD_OPTIONS=" + options + "'");
  };
  const std::string build = "cmake --build " + dir + "/build";
  ASSERT_EQ(configure("--levels;0.5").exit_code, 0);
  auto r = test::run_command(build);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("meshlod: LODs of"), std::string::npos) << r.out;
  const nlohmann::json first = nlohmann::json::parse(read_bytes(dir + "/build/asset.report.json"));
  EXPECT_EQ(first["levels"].size(), 2u);
  r = test::run_command(build);
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("no work to do"), std::string::npos) << r.out;
  ASSERT_EQ(configure("--levels;0.5,0.2").exit_code, 0);
  r = test::run_command(build);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("meshlod: LODs of"), std::string::npos) << r.out;
  EXPECT_EQ(nlohmann::json::parse(read_bytes(dir + "/build/asset.report.json"))["levels"].size(), 3u);
}

// A real engine: Babylon.js's glTF loader (NullEngine, under node) loads the MSFT_lod GLB level
// by level, coarsest first, and ends with LOD0 and its two textures.
TEST(Build, BabylonLoadsEveryLevel) {
  const std::string modules = std::string(MESHLOD_SOURCE_DIR) + "/.npm-tools/node_modules";
  if (!fs::exists(modules + "/@babylonjs/loaders")) GTEST_SKIP() << "Babylon.js missing: run scripts/install-deps.sh";
  const test::TempDir temp("build-babylon");
  const std::string& dir = temp.path();
  ASSERT_EQ(test::run_command(meshlod_binary + " build " + head + " -o " + dir + "/head.glb --levels 0.25,0.05 --quiet")
                .exit_code,
            0);
  const auto r = test::run_command("node " + std::string(MESHLOD_SOURCE_DIR) + "/tests/tools/babylon_load.mjs " +
                                   modules + " " + dir + "/head.glb");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json loaded = nlohmann::json::parse(r.out.substr(r.out.find('{')));
  EXPECT_EQ(loaded["uses_msft_lod"], true);
  EXPECT_EQ(loaded["lods_loaded"], nlohmann::json::array({0, 1, 2})) << r.out;
  ASSERT_EQ(loaded["meshes"].size(), 1u) << r.out;
  const nlohmann::json report = nlohmann::json::parse(read_bytes(dir + "/head.report.json"));
  EXPECT_EQ(loaded["meshes"][0]["triangles"], report["levels"][0]["triangles"]);
  EXPECT_EQ(loaded["meshes"][0]["textures"], 2);
}

// A glTF scene written by hand (its JSON and a .bin beside it), not by meshlod:
//
//   root (translation +1 x) ── pair_node (rotated 90° about y, scale 2) : mesh "pair"
//     │                                     a torus (material "red") + a UV sphere ("blue")
//     └─ ring_node (translation +3 y) : mesh "ring", one torus (material "red")
//   instance (translation -3 x) : mesh "pair" again
const std::vector<int> scene_primitive_triangles = {48 * 24 * 2, 16 * 32 * 2 - 2 * 32, 32 * 16 * 2};
void write_scene_gltf(const std::string& path) {
  const std::vector<std::vector<Mesh>> meshes = {{test::make_torus(48, 24), test::make_uv_sphere(16, 32, 0.5f)},
                                                 {test::make_torus(32, 16, 0.6f, 0.2f)}};
  std::string bin;
  nlohmann::json views = nlohmann::json::array(), accessors = nlohmann::json::array(),
                 gltf_meshes = nlohmann::json::array();
  auto add_view = [&](const void* data, size_t bytes, int target) {
    views.push_back({{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes}, {"target", target}});
    bin.append(static_cast<const char*>(data), bytes);
    return views.size() - 1;
  };
  for (size_t m = 0; m < meshes.size(); ++m) {
    nlohmann::json primitives = nlohmann::json::array();
    for (size_t p = 0; p < meshes[m].size(); ++p) {
      const Mesh& mesh = meshes[m][p];
      std::vector<float> positions;  // one glTF vertex per wedge
      Vec3f low = mesh.positions[0], high = mesh.positions[0];
      for (uint32_t position : mesh.wedge_position) {
        const Vec3f& v = mesh.positions[position];
        positions.insert(positions.end(), {v.x(), v.y(), v.z()});
        low = low.cwiseMin(v), high = high.cwiseMax(v);
      }
      std::vector<uint32_t> indices;
      for (const Triangle& t : mesh.triangles) indices.insert(indices.end(), t.begin(), t.end());
      const size_t position_view = add_view(positions.data(), positions.size() * 4, 34962);
      const size_t index_view = add_view(indices.data(), indices.size() * 4, 34963);
      accessors.push_back({{"bufferView", position_view},
                           {"componentType", 5126},
                           {"count", mesh.wedge_count()},
                           {"type", "VEC3"},
                           {"min", {low.x(), low.y(), low.z()}},
                           {"max", {high.x(), high.y(), high.z()}}});
      accessors.push_back(
          {{"bufferView", index_view}, {"componentType", 5125}, {"count", indices.size()}, {"type", "SCALAR"}});
      primitives.push_back({{"attributes", {{"POSITION", accessors.size() - 2}}},
                            {"indices", accessors.size() - 1},
                            {"material", m == 0 && p == 1 ? 1 : 0}});
    }
    gltf_meshes.push_back({{"name", m == 0 ? "pair" : "ring"}, {"primitives", primitives}});
  }
  const double half = 0.70710678118654752;  // cos 45°, sin 45°: a 90° turn about y
  const nlohmann::json gltf = {
      {"asset", {{"version", "2.0"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0, 3}}}}},
      {"nodes",
       {{{"name", "root"}, {"translation", {1, 0, 0}}, {"children", {1, 2}}},
        {{"name", "pair_node"}, {"mesh", 0}, {"rotation", {0, half, 0, half}}, {"scale", {2, 2, 2}}},
        {{"name", "ring_node"}, {"mesh", 1}, {"translation", {0, 3, 0}}},
        {{"name", "instance"}, {"mesh", 0}, {"translation", {-3, 0, 0}}}}},
      {"meshes", gltf_meshes},
      {"materials",
       {{{"name", "red"}, {"pbrMetallicRoughness", {{"baseColorFactor", {1, 0, 0, 1}}}}},
        {{"name", "blue"}, {"pbrMetallicRoughness", {{"baseColorFactor", {0, 0, 1, 1}}}}}}},
      {"buffers", {{{"uri", "scene.bin"}, {"byteLength", bin.size()}}}},
      {"bufferViews", views},
      {"accessors", accessors}};
  std::ofstream(fs::path(path).parent_path() / "scene.bin", std::ios::binary) << bin;
  std::ofstream(path) << gltf.dump(1);
}

// Triangles of each primitive of a GLB mesh, from its index accessors.
std::vector<size_t> primitive_triangles(const nlohmann::json& gltf, int mesh) {
  std::vector<size_t> triangles;
  for (const auto& primitive : gltf["meshes"][mesh]["primitives"])
    triangles.push_back(gltf["accessors"][primitive["indices"].get<int>()]["count"].get<size_t>() / 3);
  return triangles;
}

// Every primitive of a glTF gets its own chain, and the output keeps the nodes (names,
// transforms, hierarchy, a mesh shared by two nodes) with MSFT_lod on each node with a mesh.
TEST(Build, GltfSceneGetsOneChainPerPrimitive) {
  const test::TempDir temp("build-scene");
  const std::string& dir = temp.path();
  write_scene_gltf(dir + "/scene.gltf");
  const auto r = test::run_command(meshlod_binary + " build " + dir + "/scene.gltf -o " + dir +
                                   "/scene.glb --levels 0.5,0.2 --no-timings");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json gltf = glb_json(dir + "/scene.glb");
  const nlohmann::json report = nlohmann::json::parse(read_bytes(dir + "/scene.report.json"));

  EXPECT_EQ(gltf["scenes"][0]["nodes"], nlohmann::json::array({0, 3}));
  const auto& nodes = gltf["nodes"];
  ASSERT_GE(nodes.size(), 4u + 3 * 2);  // the 4 nodes, then 2 coarser levels for each node with a mesh
  EXPECT_EQ(nodes[0]["name"], "root");
  EXPECT_EQ(nodes[0]["children"], nlohmann::json::array({1, 2}));
  EXPECT_FALSE(nodes[0].contains("mesh"));
  EXPECT_FALSE(nodes[0].contains("extensions"));
  EXPECT_EQ(nodes[1]["scale"], nlohmann::json::array({2, 2, 2}));
  EXPECT_EQ(nodes[2]["translation"], nlohmann::json::array({0, 3, 0}));
  EXPECT_EQ(nodes[1]["mesh"], nodes[3]["mesh"]);  // the instance shares the mesh

  // Per mesh in the report: one chain per primitive, each at its own ratio of its own input.
  ASSERT_EQ(report["input"]["primitives"], 3);
  ASSERT_EQ(report["meshes"].size(), 2u);
  std::vector<std::vector<std::vector<size_t>>> reported;  // [mesh][level][primitive]
  size_t i = 0;
  for (const auto& mesh : report["meshes"]) {
    auto& levels = reported.emplace_back(3);
    for (const auto& primitive : mesh["primitives"]) {
      const double input = scene_primitive_triangles[i++];
      EXPECT_EQ(primitive["input"]["triangles"], input);
      ASSERT_EQ(primitive["levels"].size(), 3u);
      for (int k = 0; k < 3; ++k) levels[k].push_back(primitive["levels"][k]["triangles"]);
      EXPECT_NEAR(primitive["levels"][1]["triangles"].get<double>(), 0.5 * input, 0.01 * input);
      EXPECT_NEAR(primitive["levels"][2]["triangles"].get<double>(), 0.2 * input, 0.01 * input);
    }
    ASSERT_EQ(mesh["screen_coverage"].size(), 3u);
    EXPECT_EQ(mesh["screen_coverage"][2], 0.0);
  }
  EXPECT_EQ(report["meshes"][0]["name"], "pair");
  EXPECT_EQ(report["meshes"][0]["primitives"].size(), 2u);

  // Each node with a mesh: MSFT_lod naming two nodes placed as it is, without children, whose
  // meshes hold that level of every primitive, with the report's triangle counts.
  for (int n : {1, 2, 3}) {
    const int mesh = n == 2 ? 1 : 0;
    SCOPED_TRACE(nodes[n]["name"].get<std::string>());
    const auto ids = nodes[n]["extensions"]["MSFT_lod"]["ids"];
    ASSERT_EQ(ids.size(), 2u);
    EXPECT_EQ(nodes[n]["extras"]["MSFT_screencoverage"], report["meshes"][mesh]["screen_coverage"]);
    EXPECT_EQ(primitive_triangles(gltf, nodes[n]["mesh"]), reported[mesh][0]);
    for (int k = 1; k <= 2; ++k) {
      const auto& lod = nodes[ids[k - 1].get<int>()];
      EXPECT_EQ(lod["name"], nodes[n]["name"].get<std::string>() + "_LOD" + std::to_string(k));
      for (const char* field : {"translation", "rotation", "scale"})
        EXPECT_EQ(lod.value(field, nlohmann::json()), nodes[n].value(field, nlohmann::json())) << field;
      EXPECT_FALSE(lod.contains("children"));
      EXPECT_EQ(primitive_triangles(gltf, lod["mesh"]), reported[mesh][k]);
    }
  }
  // The red and blue materials stay with their primitives.
  const auto& pair = gltf["meshes"][nodes[1]["mesh"].get<int>()]["primitives"];
  EXPECT_EQ(gltf["materials"][pair[0]["material"].get<int>()]["name"], "red");
  EXPECT_EQ(gltf["materials"][pair[1]["material"].get<int>()]["name"], "blue");

  // A viewer that ignores MSFT_lod sees the input as it was: every instance in its place.
  const Mesh input = load_mesh(dir + "/scene.gltf"), output = load_mesh(dir + "/scene.glb");
  EXPECT_EQ(output.triangles.size(), input.triangles.size());
  const BoundingBox a = bounding_box(input), b = bounding_box(output);
  EXPECT_LT((a.min - b.min).norm() + (a.max - b.max).norm(), 1e-4f);

  // The same bytes with one thread.
  const std::string glb = read_bytes(dir + "/scene.glb"), report_bytes = read_bytes(dir + "/scene.report.json");
  ASSERT_EQ(test::run_command(meshlod_binary + " build " + dir + "/scene.gltf -o " + dir +
                              "/scene.glb --levels 0.5,0.2 --no-timings --quiet --threads 1")
                .exit_code,
            0);
  EXPECT_TRUE(read_bytes(dir + "/scene.glb") == glb);
  EXPECT_TRUE(read_bytes(dir + "/scene.report.json") == report_bytes);

  // --split: one file per level, each with the whole scene.
  ASSERT_EQ(test::run_command(meshlod_binary + " build " + dir + "/scene.gltf -o " + dir +
                              "/split.glb --levels 0.5,0.2 --split --quiet")
                .exit_code,
            0);
  const nlohmann::json lod2 = glb_json(dir + "/split_LOD2.glb");
  EXPECT_EQ(lod2["nodes"].size(), 4u);
  EXPECT_FALSE(lod2.contains("extensionsUsed"));
  EXPECT_EQ(primitive_triangles(lod2, lod2["nodes"][2]["mesh"]), reported[1][2]);

  const std::string modules = std::string(MESHLOD_SOURCE_DIR) + "/.npm-tools/node_modules";
  if (fs::exists(modules + "/gltf-validator"))
    for (const char* name : {"scene.glb", "split_LOD1.glb"}) {
      const auto v = test::run_command("node " + std::string(MESHLOD_SOURCE_DIR) + "/tests/tools/gltf_validate.mjs " +
                                       modules + " " + dir + "/" + name);
      ASSERT_EQ(v.exit_code, 0) << v.err;
      const nlohmann::json result = nlohmann::json::parse(v.out);
      EXPECT_EQ(result["errors"], 0) << name << ": " << v.out;
      EXPECT_EQ(result["warnings"], 0) << name << ": " << v.out;
    }
}

// Runs babylon_chromium.mjs on `glb`: headless Chromium, Babylon.js on WebGL, the GLB served on
// localhost. Returns what the page saw; the screenshot goes to `screenshot`.
nlohmann::json load_in_chromium(const std::string& glb, const std::string& screenshot) {
  const std::string modules = std::string(MESHLOD_SOURCE_DIR) + "/.npm-tools/node_modules";
  const auto r = test::run_command("node " + std::string(MESHLOD_SOURCE_DIR) + "/tests/tools/babylon_chromium.mjs " +
                                   modules + " /usr/bin/chromium " + glb + " " + screenshot);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const size_t start = r.out.find('{');
  if (r.exit_code != 0 || start == std::string::npos) return {};
  return nlohmann::json::parse(r.out.substr(start));
}

bool chromium_available(std::string& why) {
  const std::string modules = std::string(MESHLOD_SOURCE_DIR) + "/.npm-tools/node_modules";
  if (!fs::exists("/usr/bin/chromium"))
    why = "chromium missing (/usr/bin/chromium): run scripts/install-deps.sh";
  else if (!fs::exists(modules + "/puppeteer-core") || !fs::exists(modules + "/@babylonjs/loaders"))
    why = "puppeteer-core or Babylon.js missing in .npm-tools: run scripts/install-deps.sh";
  return why.empty();
}

// A real engine in a real browser: Babylon.js streams the baked head's GLB from localhost with
// range requests, one level at a time, coarsest first (each finer level is fetched once the
// previous one is shown, so the levels cannot race). Every level must arrive with the report's
// triangle count and its normal texture bound, and the final frame must show the head.
TEST(Build, ChromiumBabylonStreamsEveryLevel) {
  std::string why;
  if (!chromium_available(why)) GTEST_SKIP() << why;
  const test::TempDir temp("build-chromium");
  const std::string& dir = temp.path();
  ASSERT_EQ(test::run_command(meshlod_binary + " build " + head + " -o " + dir +
                              "/head.glb --levels 0.25,0.05 --bake normal,color --texture-size 256 --quiet")
                .exit_code,
            0);
  const std::string screenshot = (fs::current_path() / "chromium_babylon_head.png").string();
  fs::remove(screenshot);
  const nlohmann::json seen = load_in_chromium(dir + "/head.glb", screenshot);
  ASSERT_FALSE(seen.is_null());
  ASSERT_FALSE(seen.contains("error")) << seen.dump();
  std::cout << "WebGL: " << seen["renderer"].get<std::string>() << "\nscreenshot: " << screenshot << "\n";
  EXPECT_EQ(seen["uses_msft_lod"], true);
  EXPECT_EQ(seen["page_errors"], nlohmann::json::array()) << seen.dump();
  const nlohmann::json report = nlohmann::json::parse(read_bytes(dir + "/head.report.json"));
  const size_t levels = report["levels"].size();
  ASSERT_EQ(seen["loads"].size(), levels) << seen.dump();
  for (size_t i = 0; i < levels; ++i) {
    const auto& load = seen["loads"][i];
    const size_t level = levels - 1 - i;  // Babylon loads the coarsest first
    EXPECT_EQ(load["index"], i);
    ASSERT_EQ(load["meshes"].size(), 1u) << load.dump();
    EXPECT_EQ(load["meshes"][0]["name"], "LOD" + std::to_string(level));
    EXPECT_EQ(load["meshes"][0]["triangles"], report["levels"][level]["triangles"]) << "LOD" << level;
    EXPECT_EQ(load["meshes"][0]["normal_texture"], true) << "LOD" << level;
    EXPECT_EQ(load["meshes"][0]["base_color_texture"], true) << "LOD" << level;
  }
  ASSERT_EQ(seen["final"].size(), 1u);
  EXPECT_EQ(seen["final"][0]["triangles"], report["levels"][0]["triangles"]);
  // The GLB's 12-byte header, its JSON chunk, then one range per level.
  EXPECT_EQ(seen["glb_requests"].size(), 2 + levels) << seen.dump();
  EXPECT_GT(seen["covered_fraction"].get<double>(), 0.02);  // the head is on screen, lit
  const std::string png = read_bytes(screenshot);
  EXPECT_EQ(png.substr(0, 8), "\x89PNG\r\n\x1a\n");
}

// The hand-written scene in the browser: at every level Babylon shows each node's own level,
// every primitive with the report's triangle count (Babylon names a node's meshes NODE, or
// NODE_primitiveI when its mesh has several primitives).
TEST(Build, ChromiumBabylonStreamsEveryNodeOfAScene) {
  std::string why;
  if (!chromium_available(why)) GTEST_SKIP() << why;
  const test::TempDir temp("build-chromium-scene");
  const std::string& dir = temp.path();
  write_scene_gltf(dir + "/scene.gltf");
  ASSERT_EQ(test::run_command(meshlod_binary + " build " + dir + "/scene.gltf -o " + dir +
                              "/scene.glb --levels 0.5,0.2 --quiet")
                .exit_code,
            0);
  const nlohmann::json report = nlohmann::json::parse(read_bytes(dir + "/scene.report.json"));
  const nlohmann::json seen =
      load_in_chromium(dir + "/scene.glb", (fs::current_path() / "chromium_babylon_scene.png").string());
  ASSERT_FALSE(seen.is_null());
  ASSERT_FALSE(seen.contains("error")) << seen.dump();
  EXPECT_EQ(seen["page_errors"], nlohmann::json::array()) << seen.dump();
  ASSERT_EQ(seen["loads"].size(), 3u) << seen.dump();
  for (size_t i = 0; i < 3; ++i) {
    const size_t level = 2 - i;  // coarsest first
    const std::string suffix = level == 0 ? "" : "_LOD" + std::to_string(level);
    std::map<std::string, size_t> expected, shown;
    for (const char* node : {"pair_node", "instance"})
      for (int p = 0; p < 2; ++p)
        expected[node + suffix + "_primitive" + std::to_string(p)] =
            report["meshes"][0]["primitives"][p]["levels"][level]["triangles"];
    expected["ring_node" + suffix] = report["meshes"][1]["primitives"][0]["levels"][level]["triangles"];
    for (const auto& mesh : seen["loads"][i]["meshes"]) shown[mesh["name"]] = mesh["triangles"];
    EXPECT_EQ(shown, expected) << "LOD" << level << ": " << seen["loads"][i].dump();
  }
  EXPECT_GT(seen["covered_fraction"].get<double>(), 0.01);
}

}  // namespace
}  // namespace meshlod
