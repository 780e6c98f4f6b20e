// Writers: binary PLY and OBJ + MTL are plain formats written directly; GLB goes through
// tinygltf. Every file is written to a temporary name and renamed when complete.
#include "io_common.h"

#include <fmt/format.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <unistd.h>

namespace meshlod {

namespace fs = std::filesystem;

void write_file_atomically(const std::string& path, const std::string& bytes) {
  const std::string temporary = path + fmt::format(".tmp{}", static_cast<long>(getpid()));
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError(path, "cannot create the file");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      out.close();
      std::remove(temporary.c_str());
      throw InputError(path, "write failed (disk full?)");
    }
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    std::remove(temporary.c_str());
    throw InputError(path, "cannot rename the finished file into place");
  }
}

namespace {

template <typename T>
void append_raw(std::string& out, const T& value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof value);
}

uint8_t to_byte(float v) { return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); }

std::string encode_ply(const Mesh& mesh) {
  std::string out = fmt::format("ply\nformat binary_little_endian 1.0\ncomment written by meshlod\n"
                                "element vertex {}\nproperty float x\nproperty float y\nproperty float z\n",
                                mesh.wedge_count());
  if (mesh.has_normals()) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (mesh.has_uvs()) out += "property float s\nproperty float t\n";
  if (mesh.has_colors()) out += "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n";
  out += fmt::format("element face {}\nproperty list uchar int vertex_indices\nend_header\n", mesh.triangles.size());
  for (size_t w = 0; w < mesh.wedge_count(); ++w) {
    const Vec3f& p = mesh.positions[mesh.wedge_position[w]];
    for (int k = 0; k < 3; ++k) append_raw(out, p[k]);
    if (mesh.has_normals())
      for (int k = 0; k < 3; ++k) append_raw(out, mesh.normals[w][k]);
    if (mesh.has_uvs()) {
      append_raw(out, mesh.uvs[0][w].x());
      append_raw(out, 1.0f - mesh.uvs[0][w].y());  // back to PLY's bottom-left origin
    }
    if (mesh.has_colors())
      for (int k = 0; k < 4; ++k) append_raw(out, to_byte(mesh.colors[w][k]));
  }
  for (const Triangle& t : mesh.triangles) {
    append_raw(out, uint8_t{3});
    for (uint32_t w : t) append_raw(out, static_cast<int32_t>(w));
  }
  return out;
}

std::string extension_for(const Texture& texture) {
  if (texture.mime_type == "image/png") return "png";
  if (texture.mime_type == "image/jpeg") return "jpg";
  const std::string ext = file_extension(texture.path);
  return ext.empty() ? "png" : ext;
}

std::vector<uint8_t> texture_bytes(const Texture& texture, const std::string& mesh_path) {
  if (!texture.encoded.empty()) return texture.encoded;
  std::ifstream in(texture.path, std::ios::binary);
  if (!in) throw InputError(texture.path, fmt::format("texture needed for {} cannot be read", mesh_path));
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// The MTL's reference to a texture: a path relative to the OBJ, or a file written beside it
// for embedded images.
std::string texture_reference(const Texture& texture, const std::string& obj_path, const std::string& stem,
                              const std::string& suffix) {
  const fs::path directory = fs::absolute(fs::path(obj_path)).parent_path();
  if (texture.encoded.empty()) return fs::relative(fs::absolute(texture.path), directory).generic_string();
  const std::string name = stem + "_" + suffix + "." + extension_for(texture);
  const std::vector<uint8_t>& bytes = texture.encoded;
  write_file_atomically((directory / name).string(), std::string(bytes.begin(), bytes.end()));
  return name;
}

void save_obj(const Mesh& mesh, const std::string& path) {
  const fs::path obj(path);
  const std::string stem = obj.stem().string();
  std::string text = "# written by meshlod\n";
  std::string mtl;
  if (!mesh.materials.empty()) {
    text += fmt::format("mtllib {}.mtl\n", stem);
    for (size_t m = 0; m < mesh.materials.size(); ++m) {
      const Material& material = mesh.materials[m];
      const Vec4f& c = material.base_color_factor;
      mtl += fmt::format("newmtl {}\nKd {} {} {}\nd {}\n", material.name.empty() ? fmt::format("material{}", m) : material.name,
                         c[0], c[1], c[2], c[3]);
      if (!material.base_color_texture.empty())
        mtl += "map_Kd " + texture_reference(material.base_color_texture, path, stem, fmt::format("m{}_basecolor", m)) + "\n";
      if (!material.normal_texture.empty())
        mtl += "norm " + texture_reference(material.normal_texture, path, stem, fmt::format("m{}_normal", m)) + "\n";
    }
  }
  // OBJ colours are per position (the common "v x y z r g b" extension): the first wedge's.
  std::vector<Vec4f> color;
  if (mesh.has_colors()) {
    color.assign(mesh.positions.size(), Vec4f(1, 1, 1, 1));
    for (size_t w = mesh.wedge_count(); w-- > 0;) color[mesh.wedge_position[w]] = mesh.colors[w];
  }
  for (size_t p = 0; p < mesh.positions.size(); ++p) {
    const Vec3f& v = mesh.positions[p];
    text += color.empty() ? fmt::format("v {} {} {}\n", v.x(), v.y(), v.z())
                          : fmt::format("v {} {} {} {} {} {}\n", v.x(), v.y(), v.z(), color[p][0], color[p][1], color[p][2]);
  }
  for (const Vec2f& uv : mesh.uvs[0]) text += fmt::format("vt {} {}\n", uv.x(), 1.0f - uv.y());
  for (const Vec3f& n : mesh.normals) text += fmt::format("vn {} {} {}\n", n.x(), n.y(), n.z());
  uint32_t current_material = UINT32_MAX;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (!mesh.materials.empty()) {
      const uint32_t m = mesh.triangle_material.empty() ? 0 : mesh.triangle_material[t];
      if (m != current_material) {
        const std::string& name = mesh.materials[m].name;
        text += fmt::format("usemtl {}\n", name.empty() ? fmt::format("material{}", m) : name);
        current_material = m;
      }
    }
    text += "f";
    for (uint32_t w : mesh.triangles[t]) {
      const uint32_t p = mesh.wedge_position[w] + 1;
      if (mesh.has_uvs() && mesh.has_normals()) text += fmt::format(" {}/{}/{}", p, w + 1, w + 1);
      else if (mesh.has_uvs()) text += fmt::format(" {}/{}", p, w + 1);
      else if (mesh.has_normals()) text += fmt::format(" {}//{}", p, w + 1);
      else text += fmt::format(" {}", p);
    }
    text += "\n";
  }
  if (!mtl.empty()) write_file_atomically((obj.parent_path() / (stem + ".mtl")).string(), mtl);
  write_file_atomically(path, text);
}

// Appends `bytes` to the buffer as a new 4-byte aligned buffer view; returns its index.
int add_buffer_view(tinygltf::Model& model, const void* bytes, size_t size, int target) {
  std::vector<unsigned char>& data = model.buffers[0].data;
  while (data.size() % 4) data.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = data.size();
  view.byteLength = size;
  view.target = target;
  const auto* p = static_cast<const unsigned char*>(bytes);
  data.insert(data.end(), p, p + size);
  model.bufferViews.push_back(view);
  return static_cast<int>(model.bufferViews.size() - 1);
}

template <typename Vector>
int add_float_accessor(tinygltf::Model& model, const std::vector<Vector>& values, int type, bool bounds) {
  constexpr int components = Vector::RowsAtCompileTime;
  tinygltf::Accessor accessor;
  accessor.bufferView = add_buffer_view(model, values.data(), values.size() * sizeof(Vector), TINYGLTF_TARGET_ARRAY_BUFFER);
  accessor.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  accessor.count = values.size();
  accessor.type = type;
  if (bounds && !values.empty()) {
    Vector lo = values[0], hi = values[0];
    for (const Vector& v : values) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
    for (int k = 0; k < components; ++k) {
      accessor.minValues.push_back(lo[k]);
      accessor.maxValues.push_back(hi[k]);
    }
  }
  model.accessors.push_back(accessor);
  return static_cast<int>(model.accessors.size() - 1);
}

int add_texture(tinygltf::Model& model, const Texture& texture, const std::string& path, int sampler) {
  const std::vector<uint8_t> bytes = texture_bytes(texture, path);
  tinygltf::Image image;
  image.bufferView = add_buffer_view(model, bytes.data(), bytes.size(), 0);
  image.mimeType = texture.mime_type.empty() ? (extension_for(texture) == "png" ? "image/png" : "image/jpeg")
                                             : texture.mime_type;
  model.images.push_back(image);
  tinygltf::Texture t;
  t.source = static_cast<int>(model.images.size() - 1);
  t.sampler = sampler;
  if (!texture.dds.empty()) {
    // MSFT_texture_dds: clients that know it load the DDS, the others `source`; so the
    // extension is used but not required.
    tinygltf::Image dds;
    dds.bufferView = add_buffer_view(model, texture.dds.data(), texture.dds.size(), 0);
    dds.mimeType = "image/vnd-ms.dds";
    model.images.push_back(dds);
    tinygltf::Value::Object extension;
    extension["source"] = tinygltf::Value(static_cast<int>(model.images.size() - 1));
    t.extensions["MSFT_texture_dds"] = tinygltf::Value(extension);
    if (std::find(model.extensionsUsed.begin(), model.extensionsUsed.end(), "MSFT_texture_dds") ==
        model.extensionsUsed.end())
      model.extensionsUsed.push_back("MSFT_texture_dds");
  }
  model.textures.push_back(t);
  return static_cast<int>(model.textures.size() - 1);
}

int gl_wrap(WrapMode mode) {
  switch (mode) {
    case WrapMode::clamp_to_edge: return TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
    case WrapMode::mirrored_repeat: return TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT;
    default: return TINYGLTF_TEXTURE_WRAP_REPEAT;
  }
}

}  // namespace

namespace detail {

// Builds the glTF model of one mesh: shared vertex streams, one primitive per material.
tinygltf::Model gltf_model(const Mesh& mesh, const std::string& path) {
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "meshlod";
  model.buffers.emplace_back();

  std::vector<Vec3f> positions(mesh.wedge_count());
  for (size_t w = 0; w < mesh.wedge_count(); ++w) positions[w] = mesh.positions[mesh.wedge_position[w]];
  tinygltf::Primitive shared;
  shared.mode = TINYGLTF_MODE_TRIANGLES;
  shared.attributes["POSITION"] = add_float_accessor(model, positions, TINYGLTF_TYPE_VEC3, true);
  if (mesh.has_normals()) shared.attributes["NORMAL"] = add_float_accessor(model, mesh.normals, TINYGLTF_TYPE_VEC3, false);
  if (mesh.has_uvs(0)) shared.attributes["TEXCOORD_0"] = add_float_accessor(model, mesh.uvs[0], TINYGLTF_TYPE_VEC2, false);
  if (mesh.has_uvs(1)) shared.attributes["TEXCOORD_1"] = add_float_accessor(model, mesh.uvs[1], TINYGLTF_TYPE_VEC2, false);
  if (mesh.has_colors()) shared.attributes["COLOR_0"] = add_float_accessor(model, mesh.colors, TINYGLTF_TYPE_VEC4, false);
  if (!mesh.tangents.empty())
    shared.attributes["TANGENT"] = add_float_accessor(model, mesh.tangents, TINYGLTF_TYPE_VEC4, false);

  for (size_t m = 0; m < mesh.materials.size(); ++m) {
    const Material& source = mesh.materials[m];
    tinygltf::Material material;
    material.name = source.name;
    material.pbrMetallicRoughness.baseColorFactor = {source.base_color_factor[0], source.base_color_factor[1],
                                                     source.base_color_factor[2], source.base_color_factor[3]};
    material.pbrMetallicRoughness.metallicFactor = 0.0;
    tinygltf::Sampler sampler;
    sampler.wrapS = gl_wrap(source.wrap_s);
    sampler.wrapT = gl_wrap(source.wrap_t);
    sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
    sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
    model.samplers.push_back(sampler);
    const int sampler_index = static_cast<int>(model.samplers.size() - 1);
    if (!source.base_color_texture.empty())
      material.pbrMetallicRoughness.baseColorTexture.index = add_texture(model, source.base_color_texture, path, sampler_index);
    if (!source.normal_texture.empty()) material.normalTexture.index = add_texture(model, source.normal_texture, path, sampler_index);
    model.materials.push_back(material);
  }

  // Group triangles by material, in material order, keeping file order within each.
  const size_t groups = std::max<size_t>(mesh.materials.size(), 1);
  std::vector<std::vector<uint32_t>> indices(groups);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const uint32_t m = mesh.triangle_material.empty() ? 0 : mesh.triangle_material[t];
    indices[m].insert(indices[m].end(), mesh.triangles[t].begin(), mesh.triangles[t].end());
  }
  tinygltf::Mesh gltf_mesh;
  for (size_t m = 0; m < groups; ++m) {
    if (indices[m].empty()) continue;
    tinygltf::Accessor accessor;
    accessor.bufferView = add_buffer_view(model, indices[m].data(), indices[m].size() * sizeof(uint32_t),
                                          TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    accessor.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    accessor.count = indices[m].size();
    accessor.type = TINYGLTF_TYPE_SCALAR;
    model.accessors.push_back(accessor);
    tinygltf::Primitive primitive = shared;
    primitive.indices = static_cast<int>(model.accessors.size() - 1);
    primitive.material = mesh.materials.empty() ? -1 : static_cast<int>(m);
    gltf_mesh.primitives.push_back(primitive);
  }
  model.meshes.push_back(gltf_mesh);
  tinygltf::Node node;
  node.mesh = 0;
  model.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes = {0};
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  return model;
}

std::string encode_glb(const tinygltf::Model& model) {
  tinygltf::TinyGLTF writer;
  std::ostringstream stream;
  if (!writer.WriteGltfSceneToStream(&model, stream, false, true)) throw InputError("", "tinygltf could not encode the GLB");
  return std::move(stream).str();
}

}  // namespace detail

void save_mesh(const Mesh& mesh, const std::string& path) {
  validate(mesh, path);
  const std::string format = file_extension(path);
  if (format == "ply") {
    write_file_atomically(path, encode_ply(mesh));
  } else if (format == "obj") {
    save_obj(mesh, path);
  } else if (format == "glb") {
    write_file_atomically(path, detail::encode_glb(detail::gltf_model(mesh, path)));
  } else {
    throw UsageError(path, "unknown output format (expected .ply, .obj or .glb)");
  }
}

}  // namespace meshlod
