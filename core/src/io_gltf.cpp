// glTF 2.0 and GLB through tinygltf. Every triangle primitive of every mesh instanced in the
// scene is read with its node's world transform; images are kept encoded (OpenImageIO decodes
// them when a stage needs pixels), so loading never pays for decoding.
#include "io_common.h"

#include <tiny_gltf.h>
#include <fmt/format.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <functional>

namespace meshlod {

namespace detail {

namespace {

std::string directory_of(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? "" : path.substr(0, slash + 1);
}

// Keeps every image as its encoded bytes instead of decoding it.
bool keep_encoded(tinygltf::Image* image, const int, std::string*, std::string*, int, int,
                  const unsigned char* bytes, int size, void*) {
  image->image.assign(bytes, bytes + size);
  image->as_is = true;
  return true;
}

// Reads one accessor as `components` floats per element, checking every byte it touches.
class AccessorReader {
 public:
  AccessorReader(const tinygltf::Model& model, const std::string& path) : model_(model), path_(path) {}

  std::vector<float> floats(int accessor_index, int components, const char* what) const {
    const tinygltf::Accessor& accessor = get(accessor_index, what);
    if (tinygltf::GetNumComponentsInType(accessor.type) != components)
      throw InputError(path_, fmt::format("{} accessor has {} components, expected {}", what,
                                          tinygltf::GetNumComponentsInType(accessor.type), components));
    const unsigned char* data = bytes(accessor, what);  // checks the bounds before any allocation
    std::vector<float> out(accessor.count * components);
    const int stride = stride_of(accessor);
    const int type = accessor.componentType;
    for (size_t i = 0; i < accessor.count; ++i)
      for (int c = 0; c < components; ++c) {
        const unsigned char* p = data + i * stride + c * tinygltf::GetComponentSizeInBytes(type);
        out[i * components + c] = component(p, type, accessor.normalized, what);
      }
    return out;
  }

  std::vector<uint32_t> indices(int accessor_index) const {
    const tinygltf::Accessor& accessor = get(accessor_index, "index");
    if (accessor.type != TINYGLTF_TYPE_SCALAR) throw InputError(path_, "index accessor is not scalar");
    const unsigned char* data = bytes(accessor, "index");
    const int stride = stride_of(accessor);
    std::vector<uint32_t> out(accessor.count);
    for (size_t i = 0; i < accessor.count; ++i) {
      const unsigned char* p = data + i * stride;
      switch (accessor.componentType) {
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: out[i] = *p; break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: out[i] = load<uint16_t>(p); break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: out[i] = load<uint32_t>(p); break;
        default: throw InputError(path_, "index accessor has a non-integer component type");
      }
    }
    return out;
  }

  size_t count(int accessor_index, const char* what) const { return get(accessor_index, what).count; }

 private:
  template <typename T>
  static T load(const unsigned char* p) {
    T value;
    std::memcpy(&value, p, sizeof value);
    return value;
  }

  const tinygltf::Accessor& get(int index, const char* what) const {
    if (index < 0 || static_cast<size_t>(index) >= model_.accessors.size())
      throw InputError(path_, fmt::format("{} accessor {} does not exist", what, index));
    const tinygltf::Accessor& accessor = model_.accessors[index];
    if (accessor.sparse.isSparse) throw InputError(path_, fmt::format("sparse {} accessors are not supported", what));
    return accessor;
  }

  int stride_of(const tinygltf::Accessor& accessor) const {
    return accessor.ByteStride(model_.bufferViews[accessor.bufferView]);
  }

  // Start of the accessor's data, after checking that all of it lies inside its buffer view
  // and the view inside its buffer.
  const unsigned char* bytes(const tinygltf::Accessor& accessor, const char* what) const {
    if (accessor.bufferView < 0 || static_cast<size_t>(accessor.bufferView) >= model_.bufferViews.size())
      throw InputError(path_, fmt::format("{} accessor has no buffer view", what));
    const tinygltf::BufferView& view = model_.bufferViews[accessor.bufferView];
    if (view.buffer < 0 || static_cast<size_t>(view.buffer) >= model_.buffers.size())
      throw InputError(path_, fmt::format("{} buffer view refers to a missing buffer", what));
    const tinygltf::Buffer& buffer = model_.buffers[view.buffer];
    const int stride = stride_of(accessor);
    const int element = tinygltf::GetComponentSizeInBytes(accessor.componentType) *
                        tinygltf::GetNumComponentsInType(accessor.type);
    if (stride <= 0 || element <= 0) throw InputError(path_, fmt::format("{} accessor has an invalid layout", what));
    // In 64-bit arithmetic that cannot wrap: counts come from the file and may be absurd.
    const size_t available = std::min(view.byteLength, buffer.data.size());
    const bool view_fits = view.byteOffset <= buffer.data.size() && view.byteLength <= buffer.data.size() - view.byteOffset;
    const bool accessor_fits =
        accessor.count == 0 ||
        (accessor.byteOffset <= view.byteLength && size_t(element) <= view.byteLength - accessor.byteOffset &&
         accessor.count - 1 <= (view.byteLength - accessor.byteOffset - element) / size_t(stride));
    if (!view_fits || !accessor_fits)
      throw InputError(path_, fmt::format("{} accessor overruns its buffer ({} elements of {} bytes declared, {} bytes "
                                          "available)", what, accessor.count, stride, available));
    return buffer.data.data() + view.byteOffset + accessor.byteOffset;
  }

  float component(const unsigned char* p, int type, bool normalized, const char* what) const {
    switch (type) {
      case TINYGLTF_COMPONENT_TYPE_FLOAT: return load<float>(p);
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? *p / 255.0f : *p;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
        return normalized ? load<uint16_t>(p) / 65535.0f : load<uint16_t>(p);
      case TINYGLTF_COMPONENT_TYPE_BYTE:
        return normalized ? std::max(load<int8_t>(p) / 127.0f, -1.0f) : load<int8_t>(p);
      case TINYGLTF_COMPONENT_TYPE_SHORT:
        return normalized ? std::max(load<int16_t>(p) / 32767.0f, -1.0f) : load<int16_t>(p);
      default: throw InputError(path_, fmt::format("{} accessor has an unsupported component type {}", what, type));
    }
  }

  const tinygltf::Model& model_;
  const std::string& path_;
};

Eigen::Matrix4d node_matrix(const tinygltf::Node& node) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  if (node.matrix.size() == 16) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) m(r, c) = node.matrix[c * 4 + r];  // column-major
    return m;
  }
  Eigen::Affine3d t = Eigen::Affine3d::Identity();
  if (node.translation.size() == 3) t.translate(Eigen::Vector3d(node.translation[0], node.translation[1], node.translation[2]));
  if (node.rotation.size() == 4)
    t.rotate(Eigen::Quaterniond(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]).normalized());
  if (node.scale.size() == 3) t.scale(Eigen::Vector3d(node.scale[0], node.scale[1], node.scale[2]));
  return t.matrix();
}

WrapMode wrap_mode(int gl) {
  if (gl == TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE) return WrapMode::clamp_to_edge;
  if (gl == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT) return WrapMode::mirrored_repeat;
  return WrapMode::repeat;
}

std::string decode_uri(const std::string& uri) {
  std::string out;
  for (size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() && std::isxdigit(uri[i + 1]) && std::isxdigit(uri[i + 2])) {
      out += static_cast<char>(std::stoi(uri.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += uri[i];
    }
  }
  return out;
}

Texture texture_of(const tinygltf::Model& model, int texture_index, const std::string& directory,
                   Material& material, bool set_wrap) {
  Texture texture;
  if (texture_index < 0 || static_cast<size_t>(texture_index) >= model.textures.size()) return texture;
  const tinygltf::Texture& t = model.textures[texture_index];
  if (t.source < 0 || static_cast<size_t>(t.source) >= model.images.size()) return texture;
  const tinygltf::Image& image = model.images[t.source];
  if (!image.uri.empty() && image.uri.rfind("data:", 0) != 0) {
    texture.path = directory + decode_uri(image.uri);
  } else {
    texture.encoded = image.image;
  }
  texture.mime_type = image.mimeType;
  if (texture.mime_type.empty()) {
    const std::string ext = file_extension(texture.path);
    texture.mime_type = ext == "png" ? "image/png" : (ext == "jpg" || ext == "jpeg") ? "image/jpeg" : "";
  }
  if (set_wrap && t.sampler >= 0 && static_cast<size_t>(t.sampler) < model.samplers.size()) {
    material.wrap_s = wrap_mode(model.samplers[t.sampler].wrapS);
    material.wrap_t = wrap_mode(model.samplers[t.sampler].wrapT);
  }
  return texture;
}

// The model in `path`, images kept encoded.
tinygltf::Model parse_gltf(const std::string& path, LoadReport& report) {
  const std::string bytes = read_file(path);
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(keep_encoded, nullptr);
  tinygltf::Model model;
  std::string error, warning;
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
  const bool ok = file_extension(path) == "glb"
                      ? loader.LoadBinaryFromMemory(&model, &error, &warning, data, static_cast<unsigned>(bytes.size()),
                                                    directory_of(path))
                      : loader.LoadASCIIFromString(&model, &error, &warning, bytes.data(),
                                                   static_cast<unsigned>(bytes.size()), directory_of(path));
  if (!ok) {
    std::replace(error.begin(), error.end(), '\n', ' ');
    while (!error.empty() && error.back() == ' ') error.pop_back();
    throw InputError(path, error.empty() ? "not a readable glTF file" : error);
  }
  if (!warning.empty()) {
    std::replace(warning.begin(), warning.end(), '\n', ' ');
    report.warnings.push_back(warning);
  }
  return model;
}

// Materials as glTF has them.
std::vector<Material> gltf_materials(const tinygltf::Model& model, const std::string& path) {
  std::vector<Material> materials;
  for (const tinygltf::Material& m : model.materials) {
    Material material;
    material.name = m.name;
    const auto& f = m.pbrMetallicRoughness.baseColorFactor;
    if (f.size() == 4) material.base_color_factor = Vec4f(float(f[0]), float(f[1]), float(f[2]), float(f[3]));
    material.base_color_texture =
        texture_of(model, m.pbrMetallicRoughness.baseColorTexture.index, directory_of(path), material, true);
    material.normal_texture = texture_of(model, m.normalTexture.index, directory_of(path), material, false);
    materials.push_back(material);
  }
  return materials;
}

// Appends triangle primitives to one mesh, each with its node's world transform. `mesh` starts
// with the model's materials; a default one is added for primitives without a material. An
// attribute survives only if every primitive has it (finish()).
class PrimitiveAppender {
 public:
  PrimitiveAppender(const tinygltf::Model& model, const std::string& path, Mesh& mesh, LoadReport& report)
      : model_(model), path_(path), mesh_(mesh), report_(report), reader_(model, path) {}

  void add(const tinygltf::Primitive& primitive, const Eigen::Matrix4d& world) {
    if (primitive.mode != TINYGLTF_MODE_TRIANGLES && primitive.mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
        primitive.mode != TINYGLTF_MODE_TRIANGLE_FAN) {
      report_.warnings.push_back(fmt::format("a primitive of mode {} (points or lines) was skipped", primitive.mode));
      return;
    }
    auto attribute = [&](const char* name) {
      auto it = primitive.attributes.find(name);
      return it == primitive.attributes.end() ? -1 : it->second;
    };
    const int position_accessor = attribute("POSITION");
    if (position_accessor < 0) throw InputError(path_, "a primitive has no POSITION attribute");
    const std::vector<float> positions = reader_.floats(position_accessor, 3, "POSITION");
    const size_t n = positions.size() / 3;
    const uint32_t base = static_cast<uint32_t>(mesh_.positions.size());

    const Eigen::Matrix3d linear = world.topLeftCorner<3, 3>();
    const Eigen::Matrix3d normal_matrix = linear.inverse().transpose();
    const bool mirrored = linear.determinant() < 0;
    for (size_t v = 0; v < n; ++v) {
      Eigen::Vector4d p(positions[3 * v], positions[3 * v + 1], positions[3 * v + 2], 1.0);
      mesh_.positions.push_back((world * p).head<3>().cast<float>());
      mesh_.wedge_position.push_back(base + static_cast<uint32_t>(v));
    }
    auto read_optional = [&](const char* name, int components, bool& keep, auto&& append) {
      const int accessor = attribute(name);
      if (accessor < 0) {
        keep = false;
        return;
      }
      if (reader_.count(accessor, name) != n)
        throw InputError(path_, fmt::format("{} count differs from POSITION count", name));
      if (!keep) return;
      append(reader_.floats(accessor, components, name));
    };
    read_optional("NORMAL", 3, present_.normals, [&](const std::vector<float>& values) {
      for (size_t v = 0; v < n; ++v) {
        Eigen::Vector3d normal = normal_matrix * Eigen::Vector3d(values[3 * v], values[3 * v + 1], values[3 * v + 2]);
        const double length = normal.norm();
        mesh_.normals.push_back((length > 0 ? normal / length : normal).cast<float>());
      }
    });
    read_optional("TEXCOORD_0", 2, present_.uv0, [&](const std::vector<float>& values) {
      for (size_t v = 0; v < n; ++v) mesh_.uvs[0].emplace_back(values[2 * v], values[2 * v + 1]);
    });
    read_optional("TEXCOORD_1", 2, present_.uv1, [&](const std::vector<float>& values) {
      for (size_t v = 0; v < n; ++v) mesh_.uvs[1].emplace_back(values[2 * v], values[2 * v + 1]);
    });
    {
      const int accessor = attribute("COLOR_0");
      if (accessor < 0) {
        present_.colors = false;
      } else if (present_.colors) {
        const int components = tinygltf::GetNumComponentsInType(model_.accessors[accessor].type);
        if (components != 3 && components != 4) throw InputError(path_, "COLOR_0 must be VEC3 or VEC4");
        if (reader_.count(accessor, "COLOR_0") != n)
          throw InputError(path_, "COLOR_0 count differs from POSITION count");
        const std::vector<float> values = reader_.floats(accessor, components, "COLOR_0");
        for (size_t v = 0; v < n; ++v)
          mesh_.colors.emplace_back(values[components * v], values[components * v + 1], values[components * v + 2],
                                    components == 4 ? values[components * v + 3] : 1.0f);
      }
    }

    std::vector<uint32_t> indices;
    if (primitive.indices >= 0) {
      indices = reader_.indices(primitive.indices);
    } else {
      indices.resize(n);
      for (size_t v = 0; v < n; ++v) indices[v] = static_cast<uint32_t>(v);
    }
    for (uint32_t index : indices)
      if (index >= n) throw InputError(path_, fmt::format("index {} is out of range for {} vertices", index, n));

    uint32_t material = 0;
    if (primitive.material >= 0 && static_cast<size_t>(primitive.material) < model_.materials.size()) {
      material = static_cast<uint32_t>(primitive.material);
    } else {
      if (default_material_ < 0) {
        default_material_ = static_cast<int>(mesh_.materials.size());
        mesh_.materials.push_back(Material{"default", {1, 1, 1, 1}, {}, {}, {}, {}});
      }
      material = static_cast<uint32_t>(default_material_);
    }
    auto emit = [&](uint32_t a, uint32_t b, uint32_t c) {
      if (mirrored) std::swap(b, c);
      mesh_.triangles.push_back({base + a, base + b, base + c});
      mesh_.triangle_material.push_back(material);
    };
    size_t triangles = 0;
    if (primitive.mode == TINYGLTF_MODE_TRIANGLES) {
      if (indices.size() % 3 != 0) throw InputError(path_, "a triangle primitive's index count is not a multiple of 3");
      for (size_t i = 0; i + 2 < indices.size(); i += 3, ++triangles) emit(indices[i], indices[i + 1], indices[i + 2]);
    } else if (primitive.mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
      for (size_t i = 0; i + 2 < indices.size(); ++i, ++triangles)
        i % 2 ? emit(indices[i + 1], indices[i], indices[i + 2]) : emit(indices[i], indices[i + 1], indices[i + 2]);
    } else {
      for (size_t i = 1; i + 1 < indices.size(); ++i, ++triangles) emit(indices[0], indices[i], indices[i + 1]);
    }
    report_.source_vertices += n;
    report_.source_faces += triangles;
  }

  // Drops the attributes some primitive lacked; a model without any material leaves the mesh
  // without one (rather than one invented default).
  void finish() {
    const size_t wedges = mesh_.wedge_position.size();
    auto settle = [&](bool keep, auto& values, const char* what) {
      if (keep && values.size() == wedges) return;
      if (!values.empty()) report_.warnings.push_back(fmt::format("{} on only some primitives: dropped", what));
      values.clear();
    };
    settle(present_.normals, mesh_.normals, "normals");
    settle(present_.uv0, mesh_.uvs[0], "TEXCOORD_0");
    settle(present_.uv1, mesh_.uvs[1], "TEXCOORD_1");
    settle(present_.colors, mesh_.colors, "COLOR_0");
    if (model_.materials.empty()) {
      mesh_.materials.clear();
      mesh_.triangle_material.clear();
    }
  }

 private:
  const tinygltf::Model& model_;
  const std::string& path_;
  Mesh& mesh_;
  LoadReport& report_;
  AccessorReader reader_;
  struct Attributes {
    bool normals = true, uv0 = true, uv1 = true, colors = true;
  } present_;
  int default_material_ = -1;
};

// Walks the default scene (or every root node when there is none) depth first, calling
// visit(node, parent node or -1, world transform) for each node before its children.
void walk_scene(const tinygltf::Model& model, const std::string& path,
                const std::function<void(int, int, const Eigen::Matrix4d&)>& visit) {
  std::vector<int> roots;
  const int scene = model.defaultScene >= 0 ? model.defaultScene : (model.scenes.empty() ? -1 : 0);
  if (scene >= 0 && static_cast<size_t>(scene) < model.scenes.size()) {
    roots = model.scenes[scene].nodes;
  } else {
    std::vector<char> is_child(model.nodes.size(), 0);
    for (const tinygltf::Node& node : model.nodes)
      for (int child : node.children)
        if (child >= 0 && static_cast<size_t>(child) < model.nodes.size()) is_child[child] = 1;
    for (size_t i = 0; i < model.nodes.size(); ++i)
      if (!is_child[i]) roots.push_back(static_cast<int>(i));
  }
  std::vector<char> visiting(model.nodes.size(), 0);
  std::function<void(int, int, const Eigen::Matrix4d&)> walk = [&](int index, int parent,
                                                                   const Eigen::Matrix4d& parent_world) {
    if (index < 0 || static_cast<size_t>(index) >= model.nodes.size())
      throw InputError(path, fmt::format("node {} does not exist", index));
    if (visiting[index]) throw InputError(path, "the node hierarchy has a cycle");
    visiting[index] = 1;
    const tinygltf::Node& node = model.nodes[index];
    if (node.mesh >= 0 && static_cast<size_t>(node.mesh) >= model.meshes.size())
      throw InputError(path, fmt::format("mesh {} does not exist", node.mesh));
    const Eigen::Matrix4d world = parent_world * node_matrix(node);
    visit(index, parent, world);
    for (int child : node.children) walk(child, index, world);
    visiting[index] = 0;
  };
  for (int root : roots) walk(root, -1, Eigen::Matrix4d::Identity());
}

}  // namespace

void read_gltf(const std::string& path, Mesh& mesh, LoadReport& report) {
  const tinygltf::Model model = parse_gltf(path, report);
  mesh.materials = gltf_materials(model, path);
  PrimitiveAppender appender(model, path, mesh, report);
  walk_scene(model, path, [&](int index, int, const Eigen::Matrix4d& world) {
    const tinygltf::Node& node = model.nodes[index];
    if (node.mesh >= 0)
      for (const tinygltf::Primitive& primitive : model.meshes[node.mesh].primitives) appender.add(primitive, world);
  });
  appender.finish();
  if (mesh.triangles.empty()) throw InputError(path, "the scene has no triangle primitives");
}

}  // namespace detail

size_t GltfScene::primitive_count() const {
  size_t count = 0;
  for (const SceneMesh& mesh : meshes) count += mesh.primitives.size();
  return count;
}

GltfScene load_gltf_scene(const std::string& path, const LoadOptions& options, LoadReport* report) {
  LoadReport local;
  LoadReport& r = report ? *report : local;
  r = LoadReport{};
  r.format = file_extension(path);
  if (r.format != "gltf" && r.format != "glb") throw InputError(path, "not a glTF file (expected .gltf or .glb)");
  const tinygltf::Model model = detail::parse_gltf(path, r);
  const std::vector<Material> materials = detail::gltf_materials(model, path);

  GltfScene scene;
  std::vector<int> mesh_index(model.meshes.size(), -2);  // -2: not loaded yet, -1: no triangles
  // Each primitive alone, in the mesh's own space, then finished as load_mesh finishes a mesh.
  auto load_mesh_of = [&](int source) {
    if (mesh_index[source] != -2) return mesh_index[source];
    const tinygltf::Mesh& source_mesh = model.meshes[source];
    SceneMesh out;
    out.name = source_mesh.name.empty() ? fmt::format("mesh{}", source) : source_mesh.name;
    for (const tinygltf::Primitive& primitive : source_mesh.primitives) {
      Mesh mesh;  // its one material is set below (copying them all first could copy megabytes)
      LoadReport primitive_report;
      detail::PrimitiveAppender appender(model, path, mesh, primitive_report);
      appender.add(primitive, Eigen::Matrix4d::Identity());
      appender.finish();
      r.warnings.insert(r.warnings.end(), primitive_report.warnings.begin(), primitive_report.warnings.end());
      if (mesh.triangles.empty()) continue;
      if (!materials.empty()) {
        const bool has_material = primitive.material >= 0 && static_cast<size_t>(primitive.material) < materials.size();
        mesh.materials = {has_material ? materials[primitive.material] : mesh.materials.back()};  // else the default
        mesh.triangle_material.clear();
      }
      detail::finish_load(mesh, path, options, primitive_report);
      if (options.check_textures) detail::check_textures(mesh, path);
      r.source_vertices += primitive_report.source_vertices;
      r.source_faces += primitive_report.source_faces;
      r.welded_positions += primitive_report.welded_positions;
      r.welded_wedges += primitive_report.welded_wedges;
      r.dropped_degenerate += primitive_report.dropped_degenerate;
      r.unreferenced_positions += primitive_report.unreferenced_positions;
      out.primitives.push_back(std::move(mesh));
    }
    if (out.primitives.empty()) {
      r.warnings.push_back(fmt::format("mesh {} has no triangle primitives: left out", out.name));
      return mesh_index[source] = -1;
    }
    scene.meshes.push_back(std::move(out));
    return mesh_index[source] = static_cast<int>(scene.meshes.size() - 1);
  };
  std::vector<int> node_index(model.nodes.size(), -1);  // the source node's latest copy
  detail::walk_scene(model, path, [&](int source, int parent, const Eigen::Matrix4d&) {
    const tinygltf::Node& node = model.nodes[source];
    SceneNode out{node.name, node.matrix, node.translation, node.rotation, node.scale, -1, {}};
    if (node.mesh >= 0) out.mesh = load_mesh_of(node.mesh);
    node_index[source] = static_cast<int>(scene.nodes.size());
    if (parent < 0)
      scene.roots.push_back(node_index[source]);
    else
      scene.nodes[node_index[parent]].children.push_back(node_index[source]);
    scene.nodes.push_back(std::move(out));
  });
  if (scene.meshes.empty()) throw InputError(path, "the scene has no triangle primitives");
  return scene;
}

}  // namespace meshlod
