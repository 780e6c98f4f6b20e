#include "fixtures.h"

#include "meshlod/closest_point.h"

#include <OpenImageIO/imageio.h>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

namespace meshlod::test {

namespace fs = std::filesystem;

namespace {

uint32_t add_wedge(Mesh& m, uint32_t position) {
  m.wedge_position.push_back(position);
  return static_cast<uint32_t>(m.wedge_position.size() - 1);
}

}  // namespace

Mesh make_cube(bool textured, const std::string& texture_path) {
  Mesh m;
  for (int i = 0; i < 8; ++i) m.positions.emplace_back(float(i & 1), float((i >> 1) & 1), float((i >> 2) & 1));
  // Faces as corner position lists, counter-clockwise seen from outside.
  const int faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  const Vec3f normals[6] = {{0, 0, -1}, {0, 0, 1}, {0, -1, 0}, {0, 1, 0}, {-1, 0, 0}, {1, 0, 0}};
  const Vec2f uvs[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  if (!textured) {
    for (uint32_t p = 0; p < 8; ++p) add_wedge(m, p);
    for (const auto& f : faces) {
      m.triangles.push_back({uint32_t(f[0]), uint32_t(f[1]), uint32_t(f[2])});
      m.triangles.push_back({uint32_t(f[0]), uint32_t(f[2]), uint32_t(f[3])});
    }
    return m;
  }
  for (int f = 0; f < 6; ++f) {
    uint32_t w[4];
    for (int k = 0; k < 4; ++k) {
      w[k] = add_wedge(m, uint32_t(faces[f][k]));
      m.normals.push_back(normals[f]);
      // Each face in its own cell of a 3 x 2 atlas.
      m.uvs[0].push_back(Vec2f((f % 3 + uvs[k].x()) / 3.0f, (f / 3 + uvs[k].y()) / 2.0f));
    }
    m.triangles.push_back({w[0], w[1], w[2]});
    m.triangles.push_back({w[0], w[2], w[3]});
  }
  Material material;
  material.name = "checker";
  material.base_color_texture.path = texture_path;
  m.materials.push_back(material);
  m.triangle_material.assign(m.triangles.size(), 0);
  return m;
}

Mesh make_textured_cube(int n, const std::string& texture_path) {
  Mesh m;
  std::map<std::array<int, 3>, uint32_t> position_of;  // lattice point -> position
  auto position = [&](const std::array<int, 3>& lattice) {
    auto [it, inserted] = position_of.emplace(lattice, uint32_t(m.positions.size()));
    if (inserted) m.positions.emplace_back(float(lattice[0]) / n, float(lattice[1]) / n, float(lattice[2]) / n);
    return it->second;
  };
  // Each face: an axis, a side, and two in-plane axes ordered so the normal points outwards.
  for (int f = 0; f < 6; ++f) {
    const int axis = f / 2, side = f % 2;
    int u = (axis + 1) % 3, v = (axis + 2) % 3;
    if (side == 0) std::swap(u, v);
    Vec3f normal(0, 0, 0);
    normal[axis] = side ? 1.0f : -1.0f;
    const uint32_t first = uint32_t(m.wedge_position.size());
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        std::array<int, 3> lattice{};
        lattice[axis] = side * n;
        lattice[u] = i;
        lattice[v] = j;
        add_wedge(m, position(lattice));
        m.normals.push_back(normal);
        m.uvs[0].emplace_back((f % 3 + float(i) / n) / 3.0f, (f / 3 + float(j) / n) / 2.0f);
      }
    auto w = [&](int i, int j) { return first + uint32_t(j * (n + 1) + i); };
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        m.triangles.push_back({w(i, j), w(i + 1, j), w(i + 1, j + 1)});
        m.triangles.push_back({w(i, j), w(i + 1, j + 1), w(i, j + 1)});
      }
  }
  Material material;
  material.name = "atlas";
  material.base_color_texture.path = texture_path;
  m.materials.push_back(material);
  m.triangle_material.assign(m.triangles.size(), 0);
  return m;
}

Mesh make_uv_sphere(int rings, int segments, float radius) {
  Mesh m;
  // Positions: the two poles, then (rings - 1) latitude circles.
  m.positions.emplace_back(0, 0, radius);
  m.positions.emplace_back(0, 0, -radius);
  for (int i = 1; i < rings; ++i) {
    const double theta = M_PI * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double phi = 2 * M_PI * j / segments;
      m.positions.emplace_back(float(radius * std::sin(theta) * std::cos(phi)),
                               float(radius * std::sin(theta) * std::sin(phi)), float(radius * std::cos(theta)));
    }
  }
  auto position = [&](int i, int j) -> uint32_t {
    if (i == 0) return 0;
    if (i == rings) return 1;
    return uint32_t(2 + (i - 1) * segments + (j % segments));
  };
  // One wedge per (i, j) grid node with j in [0, segments]: column `segments` duplicates
  // column 0 with u = 1 (the UV seam); pole wedges differ per column.
  std::vector<uint32_t> wedge((rings + 1) * (segments + 1));
  for (int i = 0; i <= rings; ++i)
    for (int j = 0; j <= segments; ++j) {
      const uint32_t p = position(i, j);
      wedge[i * (segments + 1) + j] = add_wedge(m, p);
      m.normals.push_back(m.positions[p].normalized());
      m.uvs[0].emplace_back(float(j) / segments, float(i) / rings);
    }
  auto w = [&](int i, int j) { return wedge[i * (segments + 1) + j]; };
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      if (i > 0) m.triangles.push_back({w(i, j), w(i + 1, j), w(i, j + 1)});
      if (i < rings - 1) m.triangles.push_back({w(i, j + 1), w(i + 1, j), w(i + 1, j + 1)});
    }
  return m;
}

Mesh make_icosphere(int subdivisions) {
  Mesh m;
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  const float raw[12][3] = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                            {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  for (const auto& v : raw) m.positions.push_back(Vec3f(v[0], v[1], v[2]).normalized());
  std::vector<Triangle> faces = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                 {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> midpoint;
    auto mid = [&](uint32_t a, uint32_t b) {
      auto key = std::minmax(a, b);
      auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      m.positions.push_back((m.positions[a] + m.positions[b]).normalized());
      const uint32_t id = uint32_t(m.positions.size() - 1);
      midpoint[key] = id;
      return id;
    };
    std::vector<Triangle> finer;
    for (const Triangle& f : faces) {
      const uint32_t a = mid(f[0], f[1]), b = mid(f[1], f[2]), c = mid(f[2], f[0]);
      finer.push_back({f[0], a, c});
      finer.push_back({f[1], b, a});
      finer.push_back({f[2], c, b});
      finer.push_back({a, b, c});
    }
    faces.swap(finer);
  }
  for (uint32_t p = 0; p < m.positions.size(); ++p) add_wedge(m, p);
  m.triangles = faces;
  return m;
}

Mesh make_sphere_of_charts(int subdivisions) {
  const Mesh sphere = make_icosphere(subdivisions);
  Mesh charts;
  charts.positions = sphere.positions;
  for (size_t t = 0; t < sphere.triangles.size(); ++t) {
    Triangle corners;
    for (int k = 0; k < 3; ++k) {
      const uint32_t p = sphere.position_triangle(t)[k];
      corners[k] = uint32_t(charts.wedge_position.size());
      charts.wedge_position.push_back(p);
      charts.normals.push_back(charts.positions[p].normalized());
      const float cell_u = float(t % 40) / 40, cell_v = float(t / 40) / 40;
      charts.uvs[0].emplace_back(cell_u + 0.02f * float(k == 1), cell_v + 0.02f * float(k == 2));
    }
    charts.triangles.push_back(corners);
  }
  return charts;
}

Mesh make_torus(int major_segments, int minor_segments, float R, float r) {
  Mesh m;
  for (int i = 0; i < major_segments; ++i)
    for (int j = 0; j < minor_segments; ++j) {
      const double u = 2 * M_PI * i / major_segments, v = 2 * M_PI * j / minor_segments;
      m.positions.emplace_back(float((R + r * std::cos(v)) * std::cos(u)), float((R + r * std::cos(v)) * std::sin(u)),
                               float(r * std::sin(v)));
      add_wedge(m, uint32_t(m.positions.size() - 1));
    }
  auto id = [&](int i, int j) { return uint32_t((i % major_segments) * minor_segments + (j % minor_segments)); };
  for (int i = 0; i < major_segments; ++i)
    for (int j = 0; j < minor_segments; ++j) {
      m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

Mesh make_grid(int n) {
  Mesh m;
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x) {
      m.positions.emplace_back(float(x) / n, float(y) / n, 0.0f);
      add_wedge(m, uint32_t(m.positions.size() - 1));
    }
  auto id = [&](int x, int y) { return uint32_t(y * (n + 1) + x); };
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      m.triangles.push_back({id(x, y), id(x + 1, y), id(x + 1, y + 1)});
      m.triangles.push_back({id(x, y), id(x + 1, y + 1), id(x, y + 1)});
    }
  return m;
}

double distance_to_triangle(const Mesh& mesh, uint32_t t, const Vec3f& p) {
  const Triangle c = mesh.position_triangle(t);
  const Eigen::Vector3d a = mesh.positions[c[0]].cast<double>(), b = mesh.positions[c[1]].cast<double>(),
                        d = mesh.positions[c[2]].cast<double>();
  const Eigen::Vector2d bc = closest_on_triangle(p.cast<double>(), a, b, d);
  return (a + bc[0] * (b - a) + bc[1] * (d - a) - p.cast<double>()).norm();
}

void append(Mesh& a, const Mesh& b) {
  const uint32_t position_offset = uint32_t(a.positions.size()), wedge_offset = uint32_t(a.wedge_count());
  a.positions.insert(a.positions.end(), b.positions.begin(), b.positions.end());
  for (uint32_t p : b.wedge_position) a.wedge_position.push_back(p + position_offset);
  a.normals.insert(a.normals.end(), b.normals.begin(), b.normals.end());
  for (int s = 0; s < 2; ++s) a.uvs[s].insert(a.uvs[s].end(), b.uvs[s].begin(), b.uvs[s].end());
  a.colors.insert(a.colors.end(), b.colors.begin(), b.colors.end());
  for (const Triangle& t : b.triangles)
    a.triangles.push_back({t[0] + wedge_offset, t[1] + wedge_offset, t[2] + wedge_offset});
}

TempDir::TempDir(const std::string& name)
    : path_((fs::temp_directory_path() / ("meshlod-test-" + name + "-" + std::to_string(::getpid()))).string()) {
  fs::remove_all(path_);
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code error;
  fs::remove_all(path_, error);
  if (error) std::fprintf(stderr, "cannot remove %s: %s\n", path_.c_str(), error.message().c_str());
}

std::string shared_data(const std::string& relative) {
  for (const char* root : {MESHLOD_SHARED_DATA_DIR, "../shared/data"}) {
    const fs::path path = fs::path(root) / relative;
    if (fs::exists(path)) return path.string();
  }
  return "";
}

void write_checker_png(const std::string& path, int w, int h) {
  std::vector<unsigned char> pixels(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const bool on = ((x * 8 / w) + (y * 8 / h)) % 2;
      unsigned char* p = &pixels[(size_t(y) * w + x) * 3];
      p[0] = on ? 230 : 20;
      p[1] = on ? 200 : 60;
      p[2] = on ? 40 : 160;
    }
  auto out = OIIO::ImageOutput::create(path);
  OIIO::ImageSpec spec(w, h, 3, OIIO::TypeDesc::UINT8);
  if (!out || !out->open(path, spec) || !out->write_image(OIIO::TypeDesc::UINT8, pixels.data()))
    throw std::runtime_error("cannot write " + path);
  out->close();
}

}  // namespace meshlod::test

namespace meshlod::test {

CommandResult run_command(const std::string& command) {
  const TempDir temp("cmd");
  const std::string& dir = temp.path();
  const std::string out = dir + "/out", err = dir + "/err";
  const std::string line = command + " >" + out + " 2>" + err;
  CommandResult result;
  // fork and wait4 rather than std::system: wait4 reports the peak memory of this one
  // command and its descendants (getrusage's would be the largest of every command so far).
  const pid_t pid = fork();
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", line.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  int status = 0;
  rusage usage{};
  if (pid > 0 && wait4(pid, &status, 0, &usage) == pid) {
    result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    result.peak_rss_kb = usage.ru_maxrss;
  }
  auto slurp = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  result.out = slurp(out);
  result.err = slurp(err);
  return result;
}

}  // namespace meshlod::test
