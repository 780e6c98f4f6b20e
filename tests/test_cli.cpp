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
  const std::string dir = test::make_temp_dir("cli-info");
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
  std::filesystem::remove_all(dir);
}

TEST(Cli, MeasureJsonHasTopLevelHausdorff) {
  const std::string dir = test::make_temp_dir("cli-measure");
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
  std::filesystem::remove_all(dir);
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
  const std::string dir = test::make_temp_dir("cli-fit");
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
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace meshlod
