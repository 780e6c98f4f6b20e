// `meshlod build`: the GLB's MSFT_lod structure, the report, determinism, --split, batches
// with a failing asset, and the Khronos glTF-Validator as the judge of the files.
#include "fixtures.h"
#include "meshlod/io.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>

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
  const std::string dir = test::make_temp_dir("build-head");
  const auto r = test::run_command(meshlod_binary + " build " + head + " -o " + dir + "/head.glb --levels 0.25,0.05 --no-timings");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("LOD2"), std::string::npos) << r.out;

  const nlohmann::json gltf = glb_json(dir + "/head.glb");
  EXPECT_EQ(gltf["extensionsUsed"], nlohmann::json::array({"MSFT_lod"}));
  EXPECT_EQ(gltf["scenes"][0]["nodes"], nlohmann::json::array({0}));
  EXPECT_EQ(gltf["nodes"][0]["extensions"]["MSFT_lod"]["ids"], nlohmann::json::array({1, 2}));
  EXPECT_EQ(gltf["meshes"].size(), 3u);
  EXPECT_EQ(gltf["images"].size(), 2u);  // the color and normal maps, stored once for all levels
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
  fs::remove_all(dir);
}

TEST(Build, SameBytesForAnyRunAndThreadCount) {
  const std::string dir = test::make_temp_dir("build-determinism");
  // Runs into the same path, one after the other, so that the reports name the same output.
  std::vector<std::string> glbs, reports;
  for (int threads : {1, 2, 2}) {
    const auto r = test::run_command(meshlod_binary + " build " + head + " -o " + dir +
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
  fs::remove_all(dir);
}

TEST(Build, SplitWritesOneFilePerLevel) {
  const std::string dir = test::make_temp_dir("build-split");
  const auto r = test::run_command(meshlod_binary + " build " + head + " -o " + dir + "/head.glb --levels 0.5,0.1 --split --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/head.glb"));
  const nlohmann::json report = nlohmann::json::parse(read_bytes(dir + "/head.report.json"));
  for (int level = 0; level < 3; ++level) {
    const std::string file = dir + "/head_LOD" + std::to_string(level) + ".glb";
    ASSERT_TRUE(fs::exists(file)) << file;
    EXPECT_EQ(load_mesh(file).triangles.size(), report["levels"][level]["triangles"].get<size_t>());
  }
  fs::remove_all(dir);
}

// One bad asset in a batch: its one-line error, a non-zero exit, nothing written for it, and
// the good assets built all the same.
TEST(Build, BatchReportsAFailedAssetAndBuildsTheOthers) {
  const std::string dir = test::make_temp_dir("build-batch");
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
  EXPECT_EQ(test::run_command(meshlod_binary + " build " + dir + "/torus.ply -o " + dir + "/t.glb --levels 0.5,0.7").exit_code, 2);
  fs::remove_all(dir);
}

// The Khronos validator, installed by scripts/install-deps.sh: an untextured asset, and the
// textured head with normal and colour maps baked onto its levels (tangents on every level).
TEST(Build, GlbPassesTheKhronosValidator) {
  const std::string modules = std::string(MESHLOD_SOURCE_DIR) + "/.npm-tools/node_modules";
  if (!fs::exists(modules + "/gltf-validator")) GTEST_SKIP() << "gltf-validator missing: run scripts/install-deps.sh";
  const std::string dir = test::make_temp_dir("build-validator");
  save_mesh(test::make_torus(48, 24), dir + "/torus.ply");
  ASSERT_EQ(test::run_command(meshlod_binary + " build " + dir + "/torus.ply -o " + dir + "/torus.glb --quiet").exit_code, 0);
  ASSERT_EQ(test::run_command(meshlod_binary + " build " + head + " -o " + dir + "/head.glb --levels 0.1,0.02 --bake normal,color "
                              "--texture-size 256 --quiet").exit_code, 0);
  for (const char* name : {"torus.glb", "head.glb"}) {
    const auto v = test::run_command("node " + std::string(MESHLOD_SOURCE_DIR) + "/tests/tools/gltf_validate.mjs " + modules +
                                     " " + dir + "/" + name);
    ASSERT_EQ(v.exit_code, 0) << v.err;
    const nlohmann::json result = nlohmann::json::parse(v.out);
    EXPECT_EQ(result["errors"], 0) << name << ": " << v.out;
    EXPECT_EQ(result["warnings"], 0) << name << ": " << v.out;
  }
  fs::remove_all(dir);
}

// --bake: each level below LOD0 gets its own material with a normal and a colour map baked from
// the original, TANGENT, and bake statistics in the report.
TEST(Build, BakesMapsOntoEveryLevel) {
  const std::string dir = test::make_temp_dir("build-bake");
  const auto r = test::run_command(meshlod_binary + " build " + head + " -o " + dir +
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
  ASSERT_EQ(test::run_command(meshlod_binary + " build " + head + " -o " + dir +
                              "/head.glb --levels 0.1,0.02 --bake normal,color --texture-size 256 --no-timings --quiet --threads 1")
                .exit_code,
            0);
  EXPECT_TRUE(read_bytes(dir + "/head.glb") == first);
  fs::remove_all(dir);
}

// cmake/MeshLOD.cmake in a tiny Ninja project: the first build makes the LODs, the second does
// nothing, and an options change builds them again.
TEST(Build, CMakeModuleRebuildsOnlyWhenSomethingChanged) {
  const std::string dir = test::make_temp_dir("build-cmake");
  save_mesh(test::make_torus(32, 16), dir + "/torus.ply");
  const std::string source = std::string(MESHLOD_SOURCE_DIR);
  auto configure = [&](const std::string& options) {
    return test::run_command("cmake -G Ninja -S " + source + "/tests/cmake_module -B " + dir + "/build -DMESHLOD_SOURCE_DIR=" +
                             source + " -DMESHLOD_EXECUTABLE=" + meshlod_binary + " -DASSET=" + dir + "/torus.ply" +
                             " '-DLOD_OPTIONS=" + options + "'");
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
  fs::remove_all(dir);
}

// A real engine: Babylon.js's glTF loader (NullEngine, under node) loads the MSFT_lod GLB level
// by level, coarsest first, and ends with LOD0 and its two textures.
TEST(Build, BabylonLoadsEveryLevel) {
  const std::string modules = std::string(MESHLOD_SOURCE_DIR) + "/.npm-tools/node_modules";
  if (!fs::exists(modules + "/@babylonjs/loaders")) GTEST_SKIP() << "Babylon.js missing: run scripts/install-deps.sh";
  const std::string dir = test::make_temp_dir("build-babylon");
  ASSERT_EQ(test::run_command(meshlod_binary + " build " + head + " -o " + dir + "/head.glb --levels 0.25,0.05 --quiet").exit_code, 0);
  const auto r = test::run_command("node " + std::string(MESHLOD_SOURCE_DIR) + "/tests/tools/babylon_load.mjs " + modules +
                                   " " + dir + "/head.glb");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json loaded = nlohmann::json::parse(r.out.substr(r.out.find('{')));
  EXPECT_EQ(loaded["uses_msft_lod"], true);
  EXPECT_EQ(loaded["lods_loaded"], nlohmann::json::array({0, 1, 2})) << r.out;
  ASSERT_EQ(loaded["meshes"].size(), 1u) << r.out;
  const nlohmann::json report = nlohmann::json::parse(read_bytes(dir + "/head.report.json"));
  EXPECT_EQ(loaded["meshes"][0]["triangles"], report["levels"][0]["triangles"]);
  EXPECT_EQ(loaded["meshes"][0]["textures"], 2);
  fs::remove_all(dir);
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
  const std::string dir = test::make_temp_dir("build-chromium");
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
  fs::remove_all(dir);
}

}  // namespace
}  // namespace meshlod
