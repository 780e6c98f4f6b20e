// Small meshes built in code, with exactly known properties, for the tests of every module.
#pragma once

#include "meshlod/mesh.h"

#include <string>

namespace meshlod::test {

// Unit cube [0,1]^3, 8 positions. With `textured`, each face has its own 4 wedges (normal
// and UV seams on every edge: 24 wedges) and material 0 uses `texture_path` as base color.
Mesh make_cube(bool textured = false, const std::string& texture_path = "");

// Unit cube with each face an n x n grid, each face with its own wedges (normal and UV
// seams along all 12 cube edges) in a 3 x 2 atlas, material 0 using `texture_path`.
Mesh make_textured_cube(int n, const std::string& texture_path = "");

// Latitude-longitude sphere: `rings` bands, `segments` around. Normals and UVs per wedge; the
// UV seam at longitude 0 and the poles give positions with several wedges.
Mesh make_uv_sphere(int rings, int segments, float radius = 1.0f);

// Icosahedron inscribed in the unit sphere, each face split `subdivisions` times (4^s x 20
// faces) with new vertices projected onto the sphere.
Mesh make_icosphere(int subdivisions);

// make_icosphere(subdivisions) with every triangle a UV chart of its own (a cell of a 40 x 40
// grid, for up to 1,600 triangles), so that every position is a seam corner; unit normals.
Mesh make_sphere_of_charts(int subdivisions);

// Torus with major radius R and minor radius r: genus 1, closed.
Mesh make_torus(int major_segments, int minor_segments, float R = 1.0f, float r = 0.3f);

// n x n quads in the z = 0 plane over [0,1]^2, two triangles each: an open disc.
Mesh make_grid(int n);

// The exact distance from p to triangle t of the mesh (closest_on_triangle, in double).
double distance_to_triangle(const Mesh& mesh, uint32_t t, const Vec3f& p);

// Appends b to a (positions, wedges, triangles; materials are not merged).
void append(Mesh& a, const Mesh& b);

// A fresh empty directory under the system's temporary directory, named after `name` and the
// process, removed with what it holds when the object goes (also when a failed ASSERT returns
// early).
class TempDir {
 public:
  explicit TempDir(const std::string& name);
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// Path of a scan in ../shared/data, or "" when that folder is absent.
std::string shared_data(const std::string& relative);

// Writes a w x h 8-bit RGB checkerboard PNG through OpenImageIO.
void write_checker_png(const std::string& path, int w, int h);

}  // namespace meshlod::test

// Skips the current test with a clear message when a shared scan is missing.
#define MESHLOD_REQUIRE_SHARED(var, relative)                     \
  const std::string var = ::meshlod::test::shared_data(relative); \
  if (var.empty()) GTEST_SKIP() << "../shared/data/" << relative << " not found: skipped"

namespace meshlod::test {

struct CommandResult {
  int exit_code = -1;
  std::string out, err;
  long peak_rss_kb = 0;  // the largest resident set of the shell and everything it ran
};
// Runs a shell command, capturing standard output and standard error separately.
CommandResult run_command(const std::string& command);

}  // namespace meshlod::test
