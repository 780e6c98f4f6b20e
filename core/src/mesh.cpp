#include "meshlod/mesh.h"

#include <fmt/format.h>

#include <cmath>

namespace meshlod {

namespace {

template <typename Vector>
void check_finite(const std::vector<Vector>& values, const std::string& name, const char* what) {
  for (size_t i = 0; i < values.size(); ++i)
    if (!values[i].allFinite())
      throw InputError(name, fmt::format("{} {} is not finite (NaN or Inf)", what, i));
}

template <typename Vector>
void check_size(const std::vector<Vector>& values, size_t wedges, const std::string& name,
                const char* what) {
  if (!values.empty() && values.size() != wedges)
    throw InputError(name, fmt::format("{} {} for {} wedges", values.size(), what, wedges));
}

}  // namespace

void validate(const Mesh& mesh, const std::string& name) {
  if (mesh.triangles.empty()) throw InputError(name, "the mesh has no triangles");
  const size_t wedges = mesh.wedge_count();
  for (size_t w = 0; w < wedges; ++w)
    if (mesh.wedge_position[w] >= mesh.positions.size())
      throw InputError(name, fmt::format("wedge {} refers to position {} of {}", w,
                                         mesh.wedge_position[w], mesh.positions.size()));
  check_size(mesh.normals, wedges, name, "normals");
  check_size(mesh.uvs[0], wedges, name, "UVs");
  check_size(mesh.uvs[1], wedges, name, "second-set UVs");
  check_size(mesh.colors, wedges, name, "colors");
  check_size(mesh.tangents, wedges, name, "tangents");
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (uint32_t w : mesh.triangles[t])
      if (w >= wedges)
        throw InputError(name, fmt::format("triangle {} refers to vertex {} of {}", t, w, wedges));
  if (!mesh.triangle_material.empty()) {
    if (mesh.triangle_material.size() != mesh.triangles.size())
      throw InputError(name, "material ids do not match the triangle count");
    for (uint32_t m : mesh.triangle_material)
      if (m >= mesh.materials.size())
        throw InputError(name, fmt::format("a triangle uses material {} of {}", m,
                                           mesh.materials.size()));
  }
  check_finite(mesh.positions, name, "position");
  check_finite(mesh.normals, name, "normal");
  check_finite(mesh.uvs[0], name, "UV");
  check_finite(mesh.uvs[1], name, "UV");
  check_finite(mesh.colors, name, "color");
  check_finite(mesh.tangents, name, "tangent");
}

BoundingBox bounding_box(const Mesh& mesh) {
  BoundingBox box;
  bool first = true;
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const Vec3f& p = mesh.corner_position(t, k);
      if (first) {
        box.min = box.max = p;
        first = false;
      }
      box.min = box.min.cwiseMin(p);
      box.max = box.max.cwiseMax(p);
    }
  return box;
}

Vec3f triangle_area_vector(const Mesh& mesh, size_t triangle) {
  const Vec3f& p0 = mesh.corner_position(triangle, 0);
  const Vec3f& p1 = mesh.corner_position(triangle, 1);
  const Vec3f& p2 = mesh.corner_position(triangle, 2);
  return (p1 - p0).cross(p2 - p0);
}

}  // namespace meshlod
