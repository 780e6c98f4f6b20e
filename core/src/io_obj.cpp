// OBJ + MTL through tinyobjloader. Polygons are fanned here (not by the library) so that the
// report can count them; OBJ's bottom-left UV origin is flipped to glTF's top-left.
#include "io_common.h"

#include <fmt/format.h>
#include <tiny_obj_loader.h>

namespace meshlod::detail {

namespace {

std::string directory_of(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

Texture texture_from(const std::string& name, const std::string& directory) {
  Texture texture;
  if (!name.empty()) texture.path = (!name.empty() && name[0] == '/') ? name : directory + name;
  return texture;
}

}  // namespace

void read_obj(const std::string& path, Mesh& mesh, LoadReport& report) {
  // Clear wording for the commonest failures before the parser's own.
  if (read_file(path).empty()) throw InputError(path, "the file is empty");
  tinyobj::ObjReaderConfig config;
  config.triangulate = false;
  config.vertex_color = true;
  config.mtl_search_path = directory_of(path);
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(path, config)) {
    std::string why = reader.Error();
    while (!why.empty() && (why.back() == '\n' || why.back() == ' ')) why.pop_back();
    std::replace(why.begin(), why.end(), '\n', ' ');
    throw InputError(path, why.empty() ? "not a readable OBJ file" : why);
  }
  std::string warning = reader.Warning();
  if (!warning.empty()) {
    std::replace(warning.begin(), warning.end(), '\n', ' ');
    report.warnings.push_back(warning);
  }

  const tinyobj::attrib_t& attrib = reader.GetAttrib();
  const size_t vertex_count = attrib.vertices.size() / 3;
  const size_t normal_count = attrib.normals.size() / 3;
  const size_t uv_count = attrib.texcoords.size() / 2;
  report.source_vertices = vertex_count;
  mesh.positions.resize(vertex_count);
  for (size_t v = 0; v < vertex_count; ++v)
    mesh.positions[v] = Vec3f(attrib.vertices[3 * v], attrib.vertices[3 * v + 1], attrib.vertices[3 * v + 2]);
  const bool has_colors = std::any_of(attrib.colors.begin(), attrib.colors.end(),
                                      [](float c) { return c != 1.0f; });

  // Count corners with normals and UVs: an attribute is kept only if every corner has one.
  size_t corners = 0, corners_with_normal = 0, corners_with_uv = 0;
  for (const tinyobj::shape_t& shape : reader.GetShapes())
    for (const tinyobj::index_t& index : shape.mesh.indices) {
      ++corners;
      corners_with_normal += index.normal_index >= 0;
      corners_with_uv += index.texcoord_index >= 0;
    }
  const bool keep_normals = corners > 0 && corners_with_normal == corners;
  const bool keep_uvs = corners > 0 && corners_with_uv == corners;
  if (corners_with_normal > 0 && !keep_normals)
    report.warnings.push_back("normals on only some faces: normals dropped");
  if (corners_with_uv > 0 && !keep_uvs)
    report.warnings.push_back("texture coordinates on only some faces: UVs dropped");

  // Materials; faces without one get a default material appended at the end.
  const auto& source_materials = reader.GetMaterials();
  bool any_material = false, any_unassigned = false;
  for (const tinyobj::shape_t& shape : reader.GetShapes())
    for (int id : shape.mesh.material_ids) {
      if (id >= 0 && static_cast<size_t>(id) < source_materials.size()) any_material = true;
      else any_unassigned = true;
    }
  const std::string directory = directory_of(path);
  if (any_material) {
    for (const tinyobj::material_t& m : source_materials) {
      Material material;
      material.name = m.name;
      material.base_color_factor = Vec4f(m.diffuse[0], m.diffuse[1], m.diffuse[2], m.dissolve);
      material.base_color_texture = texture_from(m.diffuse_texname, directory);
      material.normal_texture = texture_from(
          !m.normal_texname.empty() ? m.normal_texname : m.bump_texname, directory);
      mesh.materials.push_back(material);
    }
    if (any_unassigned) mesh.materials.push_back(Material{"default", {1, 1, 1, 1}, {}, {}, {}, {}});
  }
  const uint32_t default_material = static_cast<uint32_t>(mesh.materials.size()) - 1;

  mesh.wedge_position.reserve(corners);
  for (const tinyobj::shape_t& shape : reader.GetShapes()) {
    size_t offset = 0;
    for (size_t f = 0; f < shape.mesh.num_face_vertices.size(); ++f) {
      const size_t n = shape.mesh.num_face_vertices[f];
      ++report.source_faces;
      const uint32_t first_wedge = static_cast<uint32_t>(mesh.wedge_position.size());
      for (size_t k = 0; k < n; ++k) {
        const tinyobj::index_t& index = shape.mesh.indices[offset + k];
        if (index.vertex_index < 0 || static_cast<size_t>(index.vertex_index) >= vertex_count)
          throw InputError(path, fmt::format("face {} refers to vertex {} of {}", report.source_faces,
                                             index.vertex_index + 1, vertex_count));
        mesh.wedge_position.push_back(static_cast<uint32_t>(index.vertex_index));
        if (keep_normals) {
          if (static_cast<size_t>(index.normal_index) >= normal_count)
            throw InputError(path, fmt::format("face {} refers to normal {} of {}", report.source_faces,
                                               index.normal_index + 1, normal_count));
          const float* n3 = &attrib.normals[3 * index.normal_index];
          mesh.normals.emplace_back(n3[0], n3[1], n3[2]);
        }
        if (keep_uvs) {
          if (static_cast<size_t>(index.texcoord_index) >= uv_count)
            throw InputError(path, fmt::format("face {} refers to texture coordinate {} of {}",
                                               report.source_faces, index.texcoord_index + 1, uv_count));
          const float* t2 = &attrib.texcoords[2 * index.texcoord_index];
          mesh.uvs[0].emplace_back(t2[0], 1.0f - t2[1]);
        }
        if (has_colors) {
          const float* c3 = &attrib.colors[3 * index.vertex_index];
          mesh.colors.emplace_back(c3[0], c3[1], c3[2], 1.0f);
        }
      }
      if (n > 3) ++report.triangulated_polygons;
      int material = shape.mesh.material_ids.empty() ? -1 : shape.mesh.material_ids[f];
      if (material < 0 || static_cast<size_t>(material) >= source_materials.size())
        material = static_cast<int>(default_material);
      for (size_t k = 1; k + 1 < n; ++k) {
        mesh.triangles.push_back({first_wedge, first_wedge + static_cast<uint32_t>(k),
                                  first_wedge + static_cast<uint32_t>(k + 1)});
        if (any_material) mesh.triangle_material.push_back(static_cast<uint32_t>(material));
      }
      if (n < 3) report.warnings.push_back(fmt::format("face {} has {} corners: skipped", report.source_faces, n));
      offset += n;
    }
  }
}

}  // namespace meshlod::detail
