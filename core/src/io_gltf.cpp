// glTF 2.0 and GLB through tinygltf. Every triangle primitive of every mesh instanced in the
// scene is read with its node's world transform; images are kept encoded (OpenImageIO decodes
// them when a stage needs pixels), so loading never pays for decoding.
#include "io_common.h"

#include <tiny_gltf.h>
#include <fmt/format.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <functional>

namespace meshlod::detail {

namespace {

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

}  // namespace

void read_gltf(const std::string& path, Mesh& mesh, LoadReport& report) {
  const std::string bytes = read_file(path);
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(keep_encoded, nullptr);
  tinygltf::Model model;
  std::string error, warning;
  const size_t slash = path.find_last_of('/');
  const std::string directory = slash == std::string::npos ? "" : path.substr(0, slash + 1);
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
  const bool ok = file_extension(path) == "glb"
                      ? loader.LoadBinaryFromMemory(&model, &error, &warning, data, static_cast<unsigned>(bytes.size()), directory)
                      : loader.LoadASCIIFromString(&model, &error, &warning, bytes.data(),
                                                   static_cast<unsigned>(bytes.size()), directory);
  if (!ok) {
    std::replace(error.begin(), error.end(), '\n', ' ');
    while (!error.empty() && error.back() == ' ') error.pop_back();
    throw InputError(path, error.empty() ? "not a readable glTF file" : error);
  }
  if (!warning.empty()) {
    std::replace(warning.begin(), warning.end(), '\n', ' ');
    report.warnings.push_back(warning);
  }

  // Materials as glTF has them, plus a default for primitives without one (added on use).
  for (const tinygltf::Material& m : model.materials) {
    Material material;
    material.name = m.name;
    const auto& f = m.pbrMetallicRoughness.baseColorFactor;
    if (f.size() == 4) material.base_color_factor = Vec4f(float(f[0]), float(f[1]), float(f[2]), float(f[3]));
    material.base_color_texture = texture_of(model, m.pbrMetallicRoughness.baseColorTexture.index, directory, material, true);
    material.normal_texture = texture_of(model, m.normalTexture.index, directory, material, false);
    mesh.materials.push_back(material);
  }
  int default_material = -1;

  AccessorReader reader(model, path);
  struct Attributes { bool normals = true, uv0 = true, uv1 = true, colors = true; } present;
  std::vector<char> corner_has_normal, corner_has_uv0, corner_has_uv1, corner_has_color;

  auto add_primitive = [&](const tinygltf::Primitive& primitive, const Eigen::Matrix4d& world) {
    if (primitive.mode != TINYGLTF_MODE_TRIANGLES && primitive.mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
        primitive.mode != TINYGLTF_MODE_TRIANGLE_FAN) {
      report.warnings.push_back(fmt::format("a primitive of mode {} (points or lines) was skipped", primitive.mode));
      return;
    }
    auto attribute = [&](const char* name) {
      auto it = primitive.attributes.find(name);
      return it == primitive.attributes.end() ? -1 : it->second;
    };
    const int position_accessor = attribute("POSITION");
    if (position_accessor < 0) throw InputError(path, "a primitive has no POSITION attribute");
    const std::vector<float> positions = reader.floats(position_accessor, 3, "POSITION");
    const size_t n = positions.size() / 3;
    const uint32_t base = static_cast<uint32_t>(mesh.positions.size());

    const Eigen::Matrix3d linear = world.topLeftCorner<3, 3>();
    const Eigen::Matrix3d normal_matrix = linear.inverse().transpose();
    const bool mirrored = linear.determinant() < 0;
    for (size_t v = 0; v < n; ++v) {
      Eigen::Vector4d p(positions[3 * v], positions[3 * v + 1], positions[3 * v + 2], 1.0);
      mesh.positions.push_back((world * p).head<3>().cast<float>());
      mesh.wedge_position.push_back(base + static_cast<uint32_t>(v));
    }
    auto read_optional = [&](const char* name, int components, bool& keep, auto&& append) {
      const int accessor = attribute(name);
      if (accessor < 0) {
        keep = false;
        return;
      }
      if (reader.count(accessor, name) != n) throw InputError(path, fmt::format("{} count differs from POSITION count", name));
      if (!keep) return;
      append(reader.floats(accessor, components, name));
    };
    read_optional("NORMAL", 3, present.normals, [&](const std::vector<float>& values) {
      for (size_t v = 0; v < n; ++v) {
        Eigen::Vector3d normal = normal_matrix * Eigen::Vector3d(values[3 * v], values[3 * v + 1], values[3 * v + 2]);
        const double length = normal.norm();
        mesh.normals.push_back((length > 0 ? normal / length : normal).cast<float>());
      }
    });
    read_optional("TEXCOORD_0", 2, present.uv0, [&](const std::vector<float>& values) {
      for (size_t v = 0; v < n; ++v) mesh.uvs[0].emplace_back(values[2 * v], values[2 * v + 1]);
    });
    read_optional("TEXCOORD_1", 2, present.uv1, [&](const std::vector<float>& values) {
      for (size_t v = 0; v < n; ++v) mesh.uvs[1].emplace_back(values[2 * v], values[2 * v + 1]);
    });
    {
      const int accessor = attribute("COLOR_0");
      if (accessor < 0) {
        present.colors = false;
      } else if (present.colors) {
        const int components = tinygltf::GetNumComponentsInType(model.accessors[accessor].type);
        if (components != 3 && components != 4) throw InputError(path, "COLOR_0 must be VEC3 or VEC4");
        if (reader.count(accessor, "COLOR_0") != n) throw InputError(path, "COLOR_0 count differs from POSITION count");
        const std::vector<float> values = reader.floats(accessor, components, "COLOR_0");
        for (size_t v = 0; v < n; ++v)
          mesh.colors.emplace_back(values[components * v], values[components * v + 1], values[components * v + 2],
                                   components == 4 ? values[components * v + 3] : 1.0f);
      }
    }

    std::vector<uint32_t> indices;
    if (primitive.indices >= 0) {
      indices = reader.indices(primitive.indices);
    } else {
      indices.resize(n);
      for (size_t v = 0; v < n; ++v) indices[v] = static_cast<uint32_t>(v);
    }
    for (uint32_t index : indices)
      if (index >= n) throw InputError(path, fmt::format("index {} is out of range for {} vertices", index, n));

    uint32_t material = 0;
    if (primitive.material >= 0 && static_cast<size_t>(primitive.material) < mesh.materials.size()) {
      material = static_cast<uint32_t>(primitive.material);
    } else {
      if (default_material < 0) {
        default_material = static_cast<int>(mesh.materials.size());
        mesh.materials.push_back(Material{"default", {1, 1, 1, 1}, {}, {}, {}, {}});
      }
      material = static_cast<uint32_t>(default_material);
    }
    auto emit = [&](uint32_t a, uint32_t b, uint32_t c) {
      if (mirrored) std::swap(b, c);
      mesh.triangles.push_back({base + a, base + b, base + c});
      mesh.triangle_material.push_back(material);
    };
    size_t triangles = 0;
    if (primitive.mode == TINYGLTF_MODE_TRIANGLES) {
      if (indices.size() % 3 != 0) throw InputError(path, "a triangle primitive's index count is not a multiple of 3");
      for (size_t i = 0; i + 2 < indices.size(); i += 3, ++triangles) emit(indices[i], indices[i + 1], indices[i + 2]);
    } else if (primitive.mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
      for (size_t i = 0; i + 2 < indices.size(); ++i, ++triangles)
        i % 2 ? emit(indices[i + 1], indices[i], indices[i + 2]) : emit(indices[i], indices[i + 1], indices[i + 2]);
    } else {
      for (size_t i = 1; i + 1 < indices.size(); ++i, ++triangles) emit(indices[0], indices[i], indices[i + 1]);
    }
    report.source_vertices += n;
    report.source_faces += triangles;
  };

  // Walk the default scene (or every root node when there is none), depth first.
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
  std::function<void(int, const Eigen::Matrix4d&)> visit = [&](int index, const Eigen::Matrix4d& parent) {
    if (index < 0 || static_cast<size_t>(index) >= model.nodes.size()) throw InputError(path, fmt::format("node {} does not exist", index));
    if (visiting[index]) throw InputError(path, "the node hierarchy has a cycle");
    visiting[index] = 1;
    const tinygltf::Node& node = model.nodes[index];
    const Eigen::Matrix4d world = parent * node_matrix(node);
    if (node.mesh >= 0) {
      if (static_cast<size_t>(node.mesh) >= model.meshes.size()) throw InputError(path, fmt::format("mesh {} does not exist", node.mesh));
      for (const tinygltf::Primitive& primitive : model.meshes[node.mesh].primitives) add_primitive(primitive, world);
    }
    for (int child : node.children) visit(child, world);
    visiting[index] = 0;
  };
  for (int root : roots) visit(root, Eigen::Matrix4d::Identity());

  // An attribute survives only if every primitive has it.
  const size_t wedges = mesh.wedge_position.size();
  auto settle = [&](bool keep, auto& values, const char* what) {
    if (keep && values.size() == wedges) return;
    if (!values.empty()) report.warnings.push_back(fmt::format("{} on only some primitives: dropped", what));
    values.clear();
  };
  settle(present.normals, mesh.normals, "normals");
  settle(present.uv0, mesh.uvs[0], "TEXCOORD_0");
  settle(present.uv1, mesh.uvs[1], "TEXCOORD_1");
  settle(present.colors, mesh.colors, "COLOR_0");
  if (mesh.triangles.empty()) throw InputError(path, "the scene has no triangle primitives");
  // A file without any material stays without one (rather than one invented default).
  if (model.materials.empty()) {
    mesh.materials.clear();
    mesh.triangle_material.clear();
  }
}

}  // namespace meshlod::detail
