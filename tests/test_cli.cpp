// The command line: JSON keys build scripts rely on, and exit codes (0 ok, 1 bad input,
// 2 bad usage) with one-line messages naming the file.
#include "fixtures.h"
#include "meshlod/io.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace meshlod {
namespace {

const std::string meshlod_binary = MESHLOD_BINARY;

TEST(Cli, InfoJsonOnATorus) {
  const test::TempDir temp("cli-info");
  const std::string& dir = temp.path();
  save_mesh(test::make_torus(16, 8), dir + "/torus.obj");
  const auto r = test::run_command(meshlod_binary + " info --json " + dir + "/torus.obj");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto info = nlohmann::json::parse(r.out);
  EXPECT_EQ(info["triangles"], 256);
  EXPECT_EQ(info["vertices"], 128);
  EXPECT_EQ(info["wedges"], 128);
  EXPECT_EQ(info["topology"]["genus"], 1);
  EXPECT_EQ(info["topology"]["boundary_loops"], 0);
  EXPECT_EQ(info["topology"]["closed_manifold"], true);
  EXPECT_GT(info["bounding_box"]["diagonal"].get<double>(), 2.0);
}

TEST(Cli, MeasureJsonHasTopLevelHausdorff) {
  const test::TempDir temp("cli-measure");
  const std::string& dir = temp.path();
  Mesh a = test::make_grid(4), b = a;
  for (Vec3f& p : b.positions) p.z() += 0.25f;
  save_mesh(a, dir + "/a.ply");
  save_mesh(b, dir + "/b.ply");
  const auto r = test::run_command(meshlod_binary + " measure --json --threads 1 " + dir + "/a.ply " + dir + "/b.ply");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto m = nlohmann::json::parse(r.out);
  EXPECT_NEAR(m["hausdorff"].get<double>(), 0.25, 1e-6);
  EXPECT_NEAR(m["hausdorff_pct"].get<double>(), 25.0 / std::sqrt(2.0), 1e-3);
  for (const char* side : {"a_to_b", "b_to_a"})
    for (const char* key : {"max", "mean", "rms", "max_pct", "mean_pct", "rms_pct"})
      EXPECT_TRUE(m[side].contains(key)) << side << "." << key;
}

TEST(Cli, ExitCodesAndOneLineErrors) {
  auto r = test::run_command(meshlod_binary + " info /nonexistent/mesh.obj");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "meshlod info: /nonexistent/mesh.obj: cannot open the file\n");
  r = test::run_command(meshlod_binary + " frobnicate");
  EXPECT_EQ(r.exit_code, 2);
  r = test::run_command(meshlod_binary + " measure a.ply b.ply --samples-per-face -3");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("samples-per-face"), std::string::npos) << r.err;
  r = test::run_command(meshlod_binary + " info");
  EXPECT_EQ(r.exit_code, 2);
}

// --fit N: the report's measured distance falls, the file keeps its triangles; a negative
// count is a usage error.
TEST(Cli, SimplifyFitLowersTheMeasuredError) {
  const test::TempDir temp("cli-fit");
  const std::string& dir = temp.path();
  Mesh sphere = test::make_icosphere(4);
  for (Vec3f& p : sphere.positions) p *= 1 + 0.1f * std::sin(7 * p.x()) * std::sin(5 * p.y());
  save_mesh(sphere, dir + "/in.ply");
  double hausdorff[2] = {0, 0};
  for (int fit : {0, 3}) {
    const std::string report = dir + "/report" + std::to_string(fit) + ".json";
    const auto r = test::run_command(meshlod_binary + " simplify " + dir + "/in.ply " + dir +
                                     "/out.ply --ratio 0.05 --fit " + std::to_string(fit) + " --report " + report);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::ifstream in(report);
    const auto json = nlohmann::json::parse(in);
    EXPECT_EQ(json["level"]["triangles"], 256);
    hausdorff[fit > 0] = json["level"]["hausdorff"]["hausdorff"].get<double>();
  }
  EXPECT_LT(hausdorff[1], 0.9 * hausdorff[0]);
  const auto r =
      test::run_command(meshlod_binary + " simplify " + dir + "/in.ply " + dir + "/bad.ply --ratio 0.05 --fit -1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad.ply"));
}

// A level that stops above its target says so, on stderr and in the report, with what holds
// it: a textured cube's eight corners (three UV charts meet at each) when they are locked, and
// a torus's handle. Unlocked, the corners move along the cube's edges down to a tetrahedron.
TEST(Cli, SimplifyReportsWhatHoldsAShortfall) {
  const test::TempDir temp("cli-shortfall");
  const std::string& dir = temp.path();
  save_mesh(test::make_textured_cube(4), dir + "/cube.obj");
  save_mesh(test::make_torus(16, 8), dir + "/torus.obj");
  int run = 0;  // each run its own files: none reads an earlier run's report
  auto simplify = [&](const std::string& in, const std::string& stop) {
    const std::string out = dir + "/out" + std::to_string(++run), report_path = out + ".json";
    const auto r = test::run_command(meshlod_binary + " simplify " + dir + "/" + in + " " + out + ".obj " + stop +
                                     " --report " + report_path);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    std::ifstream report(report_path);
    return std::pair(r, nlohmann::json::parse(report)["level"]);
  };
  auto [cube, cube_level] = simplify("cube.obj", "--triangles 2 --lock-seam-corners");
  EXPECT_EQ(cube_level["triangles"], 12);
  EXPECT_EQ(cube_level["target_triangles"], 2);
  EXPECT_EQ(cube_level["target_reached"], false);
  EXPECT_EQ(cube_level["held_by"]["seam_corners"], 8);
  EXPECT_EQ(cube_level["held_by"]["genus"], 0);
  EXPECT_NE(cube.err.find("out1.obj: warning: stopped at 12 triangles, above the target of 2"), std::string::npos)
      << cube.err;
  EXPECT_NE(cube.err.find("what may hold it: 8 seam corners"), std::string::npos) << cube.err;
  EXPECT_NE(cube.err.find("; without --lock-seam-corners it may go further"), std::string::npos) << cube.err;
  EXPECT_EQ(cube.err.find("--allow-topology-change"), std::string::npos) << cube.err;
  auto [unlocked, unlocked_level] = simplify("cube.obj", "--triangles 2");
  EXPECT_EQ(unlocked_level["triangles"], 4);
  EXPECT_EQ(unlocked_level["wedges"], 12);  // each face of the tetrahedron on a chart of its own
  EXPECT_EQ(unlocked.err.find("--lock-seam-corners"), std::string::npos) << unlocked.err;

  auto [torus, torus_level] = simplify("torus.obj", "--triangles 4");
  EXPECT_EQ(torus_level["target_reached"], false);
  EXPECT_EQ(torus_level["held_by"]["seam_corners"], 0);
  EXPECT_EQ(torus_level["held_by"]["genus"], 1);
  EXPECT_NE(torus.err.find("genus 1; --allow-topology-change may let it go further"), std::string::npos) << torus.err;

  auto [half, half_level] = simplify("torus.obj", "--ratio 0.5");
  EXPECT_EQ(half_level["triangles"], 128);
  EXPECT_EQ(half_level["target_reached"], true);
  EXPECT_FALSE(half_level.contains("held_by"));
  EXPECT_EQ(half.err.find("warning"), std::string::npos) << half.err;

  // build: on stderr, whatever --quiet says, and in the report.
  const auto built = test::run_command(meshlod_binary + " build " + dir + "/torus.obj -o " + dir +
                                       "/torus.glb --levels 0.5,0.01 --quiet --report " + dir + "/build.json");
  ASSERT_EQ(built.exit_code, 0) << built.err;
  EXPECT_NE(built.err.find("torus.obj: warning: LOD2 stopped at"), std::string::npos) << built.err;
  EXPECT_EQ(built.err.find("warning: LOD1"), std::string::npos) << built.err;
  EXPECT_EQ(built.out, "");
  std::ifstream build_report(dir + "/build.json");
  const auto levels = nlohmann::json::parse(build_report)["levels"];
  EXPECT_EQ(levels[1]["target_reached"], true);
  EXPECT_EQ(levels[2]["target_reached"], false);
  EXPECT_EQ(levels[2]["held_by"]["genus"], 1);
}

}  // namespace
}  // namespace meshlod
