// meshlod-view: the dense error maps, then screenshots and montages of a small chain, read back
// and checked pixel by pixel.
// The chain is a convex ellipsoid (every surface point facing the camera is visible), built by
// the real `meshlod chain`. Needs an X display: CTest runs this under tests/with_display.sh.
#include "fixtures.h"
#include "meshlod/io.h"
#include "meshlod/viewer.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>

namespace meshlod::test {
namespace {

namespace fs = std::filesystem;

constexpr int chain_levels = 3;

bool have_display() {
  const char* display = std::getenv("DISPLAY");
  return display && *display;
}

#define MESHLOD_REQUIRE_DISPLAY() \
  if (!have_display()) GTEST_SKIP() << "no X display (and no xvfb-run to make one): viewer test skipped"

// An ellipsoid with axes 1.5, 1 and 0.7: convex, with a curvature that varies over the surface,
// so the levels' errors do too, built in `dir`. Returns the chain directory.
std::string make_chain(const std::string& dir) {
  Mesh ellipsoid = make_icosphere(4);
  for (Vec3f& p : ellipsoid.positions) p = p.cwiseProduct(Vec3f(1.5f, 1.0f, 0.7f));
  ellipsoid.normals.clear();
  const std::string original = dir + "/ellipsoid.ply";
  save_mesh(ellipsoid, original);
  const CommandResult chain =
      run_command(std::string(MESHLOD_BINARY) + " chain " + original + " " + dir + "/chain --levels 0.2,0.05,0.012");
  EXPECT_EQ(chain.exit_code, 0) << chain.err;
  return dir + "/chain";
}

RenderedImage read_png(const std::string& path) {
  RenderedImage image;
  auto input = OIIO::ImageInput::open(path);
  if (!input) {
    ADD_FAILURE() << path << ": " << OIIO::geterror();
    return image;
  }
  image.width = input->spec().width;
  image.height = input->spec().height;
  image.rgb.resize(size_t(image.width) * image.height * 3);
  EXPECT_TRUE(input->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, image.rgb.data()));
  return image;
}

CommandResult run_viewer(const std::string& arguments) {
  return run_command(std::string(MESHLOD_VIEW_BINARY) + " " + arguments);
}

bool near(const std::array<uint8_t, 3>& a, const std::array<uint8_t, 3>& b, int tolerance = 2) {
  for (int c = 0; c < 3; ++c)
    if (std::abs(int(a[c]) - int(b[c])) > tolerance) return false;
  return true;
}

// Where `rgb` lies on the error colour map (0 cold, 1 hot), and how far (0-255 units) it is from
// the map's nearest colour.
std::pair<double, double> position_on_colour_map(const std::array<uint8_t, 3>& rgb) {
  double best_t = 0, best_distance = 1e9;
  for (int i = 0; i <= 1000; ++i) {
    const std::array<double, 3> c = error_colour(i / 1000.0);
    const double d = std::sqrt(std::pow(c[0] * 255 - rgb[0], 2) + std::pow(c[1] * 255 - rgb[1], 2) +
                               std::pow(c[2] * 255 - rgb[2], 2));
    if (d < best_distance) best_distance = d, best_t = i / 1000.0;
  }
  return {best_t, best_distance};
}

// The colour-map positions drawn within a pixel of `point`'s projection (lowest, highest): the
// projection and the pixel grid may disagree by a pixel, and near a sharp peak of the error one
// pixel already shows a colour lower down the map. A point on the outline (a level's vertex at
// the tip of the shape, say) has the panel's background among those pixels: they are left out,
// and every other pixel must be a colour of the map.
std::pair<double, double> drawn_positions(const RenderedImage& image, const Vec3f& point) {
  const std::array<double, 2> pixel = image.error_panel.pixel(point);
  const int column = static_cast<int>(pixel[0]), row = static_cast<int>(pixel[1]);
  EXPECT_GE(column, image.error_panel.x + 1);
  EXPECT_LT(column, image.error_panel.x + image.error_panel.width - 1);
  EXPECT_GE(row, image.error_panel.y + 1);
  EXPECT_LT(row, image.error_panel.y + image.error_panel.height - 1);
  // The panel's bottom corner shows its background: the surface is drawn in its middle.
  const std::array<uint8_t, 3> background =
      image.at(image.error_panel.x + 2, image.error_panel.y + image.error_panel.height - 3);
  double lowest = 1, highest = 0;
  int on_surface = 0;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const std::array<uint8_t, 3> rgb = image.at(column + dx, row + dy);
      if (near(rgb, background)) continue;
      ++on_surface;
      const auto [t, off_map] = position_on_colour_map(rgb);
      EXPECT_LT(off_map, 12.0) << "pixel " << column + dx << "," << row + dy << " is not a colour of the map";
      lowest = std::min(lowest, t);
      highest = std::max(highest, t);
    }
  EXPECT_GE(on_surface, 3) << "the point at pixel " << column << "," << row << " is not drawn";
  return {lowest, highest};
}

// The six axis views and the direction each looks from.
const std::pair<ViewDirection, Vec3f> axis_views[] = {
    {ViewDirection::front, {0, 0, 1}}, {ViewDirection::back, {0, 0, -1}}, {ViewDirection::right, {1, 0, 0}},
    {ViewDirection::left, {-1, 0, 0}}, {ViewDirection::top, {0, 1, 0}},   {ViewDirection::bottom, {0, -1, 0}}};

// The grids cover each triangle exactly once, keep its orientation, and stay within the budget.
TEST(ErrorMap, ResampledSurfaceCoversEveryTriangleOnce) {
  const Mesh sphere = make_icosphere(2);
  ResampleOptions options;
  options.target_points = 20000;
  const ResampledSurface surface = resample_surface(sphere, options);
  EXPECT_LE(surface.points.size(), options.target_points);
  EXPECT_GT(surface.points.size(), options.target_points / 2);
  std::vector<double> area(sphere.triangles.size(), 0.0);
  for (const Triangle& t : surface.triangles) {
    const Vec3f n = (surface.points[t[1]] - surface.points[t[0]]).cross(surface.points[t[2]] - surface.points[t[0]]);
    const uint32_t source = surface.source_triangle[t[0]];
    EXPECT_EQ(surface.source_triangle[t[1]], source);
    EXPECT_EQ(surface.source_triangle[t[2]], source);
    EXPECT_GT(n.dot(triangle_area_vector(sphere, source)), 0.0f) << "a sub-triangle is flipped";
    area[source] += 0.5 * n.norm();
  }
  for (size_t t = 0; t < sphere.triangles.size(); ++t)
    EXPECT_NEAR(area[t], 0.5 * triangle_area_vector(sphere, t).norm(), 1e-6) << "triangle " << t;
}

// Every point of a plane lies 0.25 from a parallel plane, wherever it is inside a face.
TEST(ErrorMap, DistancesAreExactInsideFacesAndTheSameForAnyThreadCount) {
  Mesh far_plane = make_grid(3);
  for (Vec3f& p : far_plane.positions) p = 4.0f * p - Vec3f(1.5f, 1.5f, -0.25f);
  ResampleOptions options;
  options.target_points = 5000;
  const ResampledSurface surface = resample_surface(make_grid(2), options);
  const SurfaceQuery query(far_plane);
  const std::vector<float> distance = distances_to(surface.points, query);
  for (float d : distance) ASSERT_NEAR(d, 0.25f, 1e-6f);

  const Mesh sphere = make_icosphere(3), coarse = make_icosphere(1);
  const ResampledSurface on_sphere = resample_surface(sphere, options);
  const SurfaceQuery to_coarse(coarse);
  const std::vector<float> all_threads = distances_to(on_sphere.points, to_coarse);
  tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
  EXPECT_EQ(distances_to(resample_surface(sphere, options).points, to_coarse), all_threads);
}

// A chain directory gives its files (found even after the directory moved) and the distances
// the chain measured, which are `meshlod measure`'s.
TEST(Viewer, ChainDirectoryGivesItsFilesAndMeasuredDistances) {
  const TempDir dir("viewer_chain_dir");
  const std::string chain = make_chain(dir.path());
  const std::string moved = fs::path(chain).parent_path().string() + "/moved";
  fs::rename(chain, moved);
  const ViewerInputs inputs = read_chain_directory(moved);
  ASSERT_EQ(inputs.levels.size(), size_t(chain_levels));
  EXPECT_EQ(inputs.levels[2], moved + "/lod3.glb");
  EXPECT_EQ(fs::path(inputs.original).filename(), "ellipsoid.ply");
  ASSERT_EQ(inputs.recorded.size(), size_t(chain_levels));
  const SurfaceDistance measured = measure_distance(load_mesh(inputs.original), load_mesh(inputs.levels[2]));
  EXPECT_NEAR(inputs.recorded[2].level_to_original.max, measured.b_to_a.stats.max, 1e-3 * measured.b_to_a.stats.max);
  EXPECT_NEAR(inputs.recorded[2].original_to_level.rms, measured.a_to_b.stats.rms, 1e-3 * measured.a_to_b.stats.rms);
  // Another original: the recorded distances are not its own.
  EXPECT_TRUE(read_chain_directory(moved, inputs.original).recorded.empty());
}

TEST(Viewer, ScreenshotsAreNotBlankAndDifferBetweenLevels) {
  MESHLOD_REQUIRE_DISPLAY();
  const TempDir dir("viewer_screenshots");
  const std::string chain = make_chain(dir.path());
  const std::string first = chain + "/../level1.png", last = chain + "/../level3.png";
  for (const auto& [level, path] : {std::pair{1, first}, std::pair{3, last}}) {
    const CommandResult run = run_viewer(chain + " --samples 20000 --size 720x420 --view iso --level " +
                                         std::to_string(level) + " --screenshot " + path);
    ASSERT_EQ(run.exit_code, 0) << run.err;
  }
  const RenderedImage a = read_png(first), b = read_png(last);
  ASSERT_EQ(a.width, 720);
  ASSERT_EQ(a.height, 420);
  ASSERT_EQ(b.width, 720);

  // Not blank: the panels cover much of the top row with many colours, and the error map puts
  // plenty of pixels on the colour map (the grey meshes and the text have none there).
  const std::array<uint8_t, 3> background = a.at(1, a.height / 2);
  size_t covered = 0, on_colour_map = 0, samples = 0;
  std::vector<uint32_t> colours;
  for (int y = 0; y < a.height * 7 / 10; y += 2)
    for (int x = 0; x < a.width; x += 2, ++samples) {
      const auto c = a.at(x, y);
      if (!near(c, background)) ++covered;
      if (position_on_colour_map(c).second < 6) ++on_colour_map;
      colours.push_back(c[0] << 16 | c[1] << 8 | c[2]);
    }
  std::sort(colours.begin(), colours.end());
  EXPECT_GT(covered, samples / 10);
  EXPECT_GT(on_colour_map, samples / 40);
  EXPECT_GT(std::unique(colours.begin(), colours.end()) - colours.begin(), 30);

  // The levels differ: the coarser one is another mesh with larger errors.
  size_t different = 0;
  for (size_t i = 0; i < a.rgb.size(); i += 3)
    if (!near({a.rgb[i], a.rgb[i + 1], a.rgb[i + 2]}, {b.rgb[i], b.rgb[i + 1], b.rgb[i + 2]}, 8)) ++different;
  EXPECT_GT(different, a.rgb.size() / 3 / 50);
  // Written atomically: no temporary file is left beside the screenshots.
  for (const auto& entry : fs::directory_iterator(fs::path(chain).parent_path()))
    EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << entry.path();
}

// On either surface, by direction: the level (where it departs) or the original (what was lost).
class ViewerExtremes : public ::testing::TestWithParam<ErrorDirection> {};

TEST_P(ViewerExtremes, AreDrawnAtTheEndsOfTheColourMap) {
  MESHLOD_REQUIRE_DISPLAY();
  SessionOptions options;
  options.direction = GetParam();
  options.resample.target_points = 60000;
  const TempDir dir("viewer_extremes");
  const ViewerSession session = open_session(read_chain_directory(make_chain(dir.path())), options);
  ASSERT_EQ(session.levels.size(), size_t(chain_levels));
  // The default range ends at the chain's largest distance, found on one of its levels.
  size_t worst = 0;
  for (size_t k = 0; k < session.levels.size(); ++k)
    if (session.levels[k].error.max_distance() > session.levels[worst].error.max_distance()) worst = k;
  EXPECT_DOUBLE_EQ(session.range_max, session.levels[worst].error.max_distance());
  // --range sets it instead, whatever the levels hold.
  SessionOptions fixed = options;
  fixed.range_max = 0.123;
  EXPECT_EQ(
      open_session(read_chain_directory(fs::path(session.levels[0].path).parent_path().string()), fixed).range_max,
      0.123);

  const ViewerLevel& level = session.levels[worst];
  const ResampledSurface& surface = *level.error.surface;
  const Mesh& coloured = GetParam() == ErrorDirection::lod ? level.mesh : session.original;
  auto normal_at = [&](size_t point) {
    return triangle_area_vector(coloured, surface.source_triangle[point]).normalized().eval();
  };
  // The hottest point, seen from the axis its face turns to most.
  const size_t hottest = level.error.argmax();
  const auto& [view, towards_camera] =
      *std::max_element(std::begin(axis_views), std::end(axis_views), [&](const auto& x, const auto& y) {
        return normal_at(hottest).dot(x.second) < normal_at(hottest).dot(y.second);
      });
  // The coldest point among those facing that view squarely.
  size_t coldest = hottest;
  for (size_t i = 0; i < surface.points.size(); ++i)
    if (normal_at(i).dot(towards_camera) > 0.8f && level.error.distance[i] < level.error.distance[coldest]) coldest = i;
  ASSERT_LT(level.error.distance[coldest], 0.05 * session.range_max);

  RenderOptions render;
  render.width = 900;
  render.height = 520;
  render.level = worst;
  render.view = view;
  const RenderedImage image = render_level(session, render);
  EXPECT_GE(drawn_positions(image, surface.points[hottest]).second, 0.9) << "the largest error is not drawn hot";
  EXPECT_LE(drawn_positions(image, surface.points[coldest]).first, 0.1) << "the smallest error is not drawn cold";
}

INSTANTIATE_TEST_SUITE_P(Viewer, ViewerExtremes, ::testing::Values(ErrorDirection::lod, ErrorDirection::original),
                         [](const auto& info) {
                           return info.param == ErrorDirection::lod ? "OnTheLevel" : "OnTheOriginal";
                         });

// The baked look puts the level's texture on screen; a level without one still renders.
TEST(Viewer, BakedAppearanceShowsTheTexturesAndDegradesWithoutThem) {
  MESHLOD_REQUIRE_DISPLAY();
  const TempDir temp("viewer_baked");
  const std::string& dir = temp.path();
  write_checker_png(dir + "/checker.png", 64, 64);
  save_mesh(make_textured_cube(6, dir + "/checker.png"), dir + "/cube.obj");
  const CommandResult chain =
      run_command(std::string(MESHLOD_BINARY) + " chain " + dir + "/cube.obj " + dir + "/chain --levels 0.5");
  ASSERT_EQ(chain.exit_code, 0) << chain.err;
  const std::string common = " --samples 5000 --size 600x360 --view iso --screenshot ";
  ASSERT_EQ(run_viewer(dir + "/chain" + common + dir + "/plain.png").exit_code, 0);
  ASSERT_EQ(run_viewer(dir + "/chain --baked" + common + dir + "/baked.png").exit_code, 0);
  const RenderedImage plain = read_png(dir + "/plain.png"), baked = read_png(dir + "/baked.png");
  ASSERT_EQ(plain.rgb.size(), baked.rgb.size());
  size_t different = 0;
  for (size_t i = 0; i < plain.rgb.size(); i += 3)
    if (!near({plain.rgb[i], plain.rgb[i + 1], plain.rgb[i + 2]}, {baked.rgb[i], baked.rgb[i + 1], baked.rgb[i + 2]},
              24))
      ++different;
  EXPECT_GT(different, plain.rgb.size() / 3 / 20) << "the checker texture does not show";

  save_mesh(make_cube(), dir + "/untextured.ply");
  const CommandResult untextured =
      run_viewer(dir + "/untextured.ply " + dir + "/untextured.ply --baked" + common + dir + "/untextured.png");
  EXPECT_EQ(untextured.exit_code, 0) << untextured.err;
  EXPECT_TRUE(fs::exists(dir + "/untextured.png"));
}

// Panels are the rectangles of the panel background between separator-coloured gaps: bands of
// columns and rows that hold panel pixels, crossed, keeping the cells that do hold some.
int count_montage_panels(const RenderedImage& image) {
  std::vector<char> column_has(image.width, 0), row_has(image.height, 0);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (near(image.at(x, y), montage_panel_rgb)) column_has[x] = row_has[y] = 1;
  auto bands = [](const std::vector<char>& has) {
    std::vector<std::pair<int, int>> runs;
    for (int i = 0; i < int(has.size()); ++i)
      if (has[i] && (i == 0 || !has[i - 1]))
        runs.push_back({i, i});
      else if (has[i])
        runs.back().second = i;
    return runs;
  };
  int panels = 0;
  for (const auto& [y0, y1] : bands(row_has))
    for (const auto& [x0, x1] : bands(column_has)) {
      size_t inside = 0;
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) inside += near(image.at(x, y), montage_panel_rgb);
      // Each gap around a panel is the separator colour all along.
      EXPECT_TRUE(near(image.at(x0 - 1, (y0 + y1) / 2), montage_separator_rgb));
      EXPECT_TRUE(near(image.at((x0 + x1) / 2, y0 - 1), montage_separator_rgb));
      if (inside > size_t(x1 - x0 + 1) * (y1 - y0 + 1) / 4) ++panels;
    }
  return panels;
}

TEST(Viewer, MontageHasOnePanelPerLevel) {
  MESHLOD_REQUIRE_DISPLAY();
  const TempDir dir("viewer_montage");
  const std::string chain = make_chain(dir.path());
  const std::string whole = chain + "/../montage.png", two = chain + "/../montage-two.png";
  CommandResult run = run_viewer(chain + " --samples 20000 --direction original --montage " + whole);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(count_montage_panels(read_png(whole)), chain_levels);

  // An original and any LOD files, here two levels in a row.
  run = run_viewer(chain + "/../ellipsoid.ply " + chain + "/lod1.glb " + chain +
                   "/lod3.glb --samples 20000 --montage " + two);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(count_montage_panels(read_png(two)), 2);
}

TEST(Viewer, ErrorsNameTheFileAndUseTheExitCodes) {
  MESHLOD_REQUIRE_DISPLAY();
  const TempDir temp("viewer_errors");
  const std::string& dir = temp.path();
  save_mesh(make_icosphere(1), dir + "/sphere.ply");
  auto check = [](const CommandResult& r, int code, const std::string& start) {
    EXPECT_EQ(r.exit_code, code) << r.err;
    EXPECT_EQ(r.err.rfind(start, 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  };
  check(run_viewer(dir + "/sphere.ply " + dir + "/absent.ply --screenshot " + dir + "/x.png"), 1,
        "meshlod-view: " + dir + "/absent.ply: ");
  check(run_viewer(dir + " --montage " + dir + "/x.png"), 1, "meshlod-view: " + dir + "/report.json: ");
  check(run_viewer(dir + "/sphere.ply " + dir + "/sphere.ply --view sideways --screenshot " + dir + "/x.png"), 2,
        "meshlod-view: --view");
  check(run_viewer(dir + "/sphere.ply " + dir + "/sphere.ply --level 2 --screenshot " + dir + "/x.png"), 2,
        "meshlod-view: --level");
  check(run_viewer(dir + "/sphere.ply --screenshot " + dir + "/x.png"), 2, "meshlod-view: give an original");
  EXPECT_FALSE(fs::exists(dir + "/x.png"));
}

// `meshlod build` output: one GLB with MSFT_lod, or one file per level with --split, each with
// its report; the levels, the original (LOD0) and the measured distances come from them.
TEST(Viewer, BuildOutputsGiveTheirLevels) {
  MESHLOD_REQUIRE_DISPLAY();
  const TempDir temp("viewer_build");
  const std::string& dir = temp.path();
  Mesh ellipsoid = make_icosphere(3);
  for (Vec3f& p : ellipsoid.positions) p = p.cwiseProduct(Vec3f(1.5f, 1.0f, 0.7f));
  save_mesh(ellipsoid, dir + "/ellipsoid.ply");
  for (const std::string split : {"", " --split"}) {
    const CommandResult build = run_command(std::string(MESHLOD_BINARY) + " build " + dir + "/ellipsoid.ply -o " + dir +
                                            "/asset.glb --levels 0.25,0.06 --quiet" + split);
    ASSERT_EQ(build.exit_code, 0) << build.err;
    const ViewerInputs inputs = resolve_viewer_inputs({dir + "/asset.report.json"});
    ASSERT_EQ(inputs.levels.size(), 2u) << split;
    EXPECT_EQ(inputs.recorded.size(), 2u) << split;
    const ViewerSession session = open_session(inputs, SessionOptions{ErrorDirection::lod, 0, {5000, 48}});
    EXPECT_EQ(session.original.triangles.size(), ellipsoid.triangles.size()) << split;
    EXPECT_LT(session.levels[1].mesh.triangles.size(), session.levels[0].mesh.triangles.size()) << split;
    EXPECT_NEAR(session.levels[0].mesh.triangles.size(), 0.25 * ellipsoid.triangles.size(),
                0.02 * ellipsoid.triangles.size());
  }
  // The one-file asset by itself, through the command line: a montage with a panel per level.
  const ViewerInputs asset = resolve_viewer_inputs({dir + "/asset.glb"});
  EXPECT_EQ(asset.original, dir + "/asset.glb#LOD0");
  const CommandResult run = run_viewer(dir + "/asset.glb --samples 5000 --montage " + dir + "/asset.png");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(count_montage_panels(read_png(dir + "/asset.png")), 2);
  const CommandResult absent =
      run_viewer(dir + "/asset.glb#LOD7 " + dir + "/asset.glb#LOD1 --montage " + dir + "/x.png");
  EXPECT_EQ(absent.exit_code, 1);
  EXPECT_EQ(absent.err.rfind("meshlod-view: " + dir + "/asset.glb#LOD7: no such level", 0), 0u) << absent.err;
}

}  // namespace
}  // namespace meshlod::test
