// A chain of meshes as one GLB with MSFT_lod: each level is first built as its own glTF model
// (io_save.cpp), then the models are appended into one, their indices shifted.
#include "io_common.h"

#include <tiny_gltf.h>

#include <algorithm>
#include <map>

namespace meshlod {

namespace {

// Appends `part` to `whole`, shifting every index `part` uses; returns the index of part's
// first mesh in `whole`. Images with the same bytes as one already in `whole` are reused.
int append_model(tinygltf::Model& whole, const tinygltf::Model& part) {
  std::vector<unsigned char>& data = whole.buffers[0].data;
  const std::vector<unsigned char>& part_data = part.buffers[0].data;
  // Images: reuse one with the same encoded bytes (the levels share the original's textures);
  // the views of reused images are not copied.
  std::vector<int> image_index(part.images.size(), -1);
  std::vector<char> copy_view(part.bufferViews.size(), 1);
  for (size_t i = 0; i < part.images.size(); ++i) {
    const tinygltf::BufferView& view = part.bufferViews[part.images[i].bufferView];
    const auto bytes = part_data.begin() + view.byteOffset;
    for (size_t j = 0; j < whole.images.size() && image_index[i] < 0; ++j) {
      const tinygltf::BufferView& other = whole.bufferViews[whole.images[j].bufferView];
      if (other.byteLength == view.byteLength && std::equal(bytes, bytes + view.byteLength, data.begin() + other.byteOffset))
        image_index[i] = static_cast<int>(j);
    }
    if (image_index[i] >= 0) copy_view[part.images[i].bufferView] = 0;
  }
  std::vector<int> view_index(part.bufferViews.size(), -1);
  for (size_t v = 0; v < part.bufferViews.size(); ++v) {
    if (!copy_view[v]) continue;
    tinygltf::BufferView view = part.bufferViews[v];
    while (data.size() % 4) data.push_back(0);
    const auto first = part_data.begin() + view.byteOffset;
    view.byteOffset = data.size();
    data.insert(data.end(), first, first + view.byteLength);
    view_index[v] = static_cast<int>(whole.bufferViews.size());
    whole.bufferViews.push_back(view);
  }
  const int accessors = static_cast<int>(whole.accessors.size());
  for (tinygltf::Accessor accessor : part.accessors) {
    accessor.bufferView = view_index[accessor.bufferView];
    whole.accessors.push_back(accessor);
  }
  for (size_t i = 0; i < part.images.size(); ++i) {
    if (image_index[i] >= 0) continue;
    tinygltf::Image copy = part.images[i];
    copy.bufferView = view_index[copy.bufferView];
    image_index[i] = static_cast<int>(whole.images.size());
    whole.images.push_back(copy);
  }
  // Samplers and textures: reuse equal ones too, so that the levels' materials point at the
  // same textures.
  std::vector<int> sampler_index;
  for (const tinygltf::Sampler& sampler : part.samplers) {
    auto same = [&](const tinygltf::Sampler& other) {
      return other.minFilter == sampler.minFilter && other.magFilter == sampler.magFilter &&
             other.wrapS == sampler.wrapS && other.wrapT == sampler.wrapT;
    };
    const auto found = std::find_if(whole.samplers.begin(), whole.samplers.end(), same);
    sampler_index.push_back(static_cast<int>(found - whole.samplers.begin()));
    if (found == whole.samplers.end()) whole.samplers.push_back(sampler);
  }
  std::vector<int> texture_index;
  for (tinygltf::Texture texture : part.textures) {
    texture.source = image_index[texture.source];
    const auto dds = texture.extensions.find("MSFT_texture_dds");
    if (dds != texture.extensions.end()) {
      tinygltf::Value::Object extension;
      extension["source"] = tinygltf::Value(image_index[dds->second.Get("source").GetNumberAsInt()]);
      dds->second = tinygltf::Value(extension);
    }
    if (texture.sampler >= 0) texture.sampler = sampler_index[texture.sampler];
    const auto found = std::find_if(whole.textures.begin(), whole.textures.end(), [&](const tinygltf::Texture& other) {
      return other.source == texture.source && other.sampler == texture.sampler &&
             other.extensions == texture.extensions;
    });
    texture_index.push_back(static_cast<int>(found - whole.textures.begin()));
    if (found == whole.textures.end()) whole.textures.push_back(texture);
  }
  for (const std::string& extension : part.extensionsUsed)
    if (std::find(whole.extensionsUsed.begin(), whole.extensionsUsed.end(), extension) == whole.extensionsUsed.end())
      whole.extensionsUsed.push_back(extension);
  std::vector<int> material_index;  // equal materials are shared too
  for (tinygltf::Material material : part.materials) {
    for (tinygltf::TextureInfo* info : {&material.pbrMetallicRoughness.baseColorTexture,
                                        &material.pbrMetallicRoughness.metallicRoughnessTexture,
                                        &material.emissiveTexture})
      if (info->index >= 0) info->index = texture_index[info->index];
    if (material.normalTexture.index >= 0) material.normalTexture.index = texture_index[material.normalTexture.index];
    if (material.occlusionTexture.index >= 0) material.occlusionTexture.index = texture_index[material.occlusionTexture.index];
    const auto found = std::find(whole.materials.begin(), whole.materials.end(), material);
    material_index.push_back(static_cast<int>(found - whole.materials.begin()));
    if (found == whole.materials.end()) whole.materials.push_back(material);
  }
  const int first_mesh = static_cast<int>(whole.meshes.size());
  for (tinygltf::Mesh mesh : part.meshes) {
    for (tinygltf::Primitive& primitive : mesh.primitives) {
      for (auto& [name, accessor] : primitive.attributes) accessor += accessors;
      if (primitive.indices >= 0) primitive.indices += accessors;
      if (primitive.material >= 0) primitive.material = material_index[primitive.material];
    }
    whole.meshes.push_back(mesh);
  }
  return first_mesh;
}

}  // namespace

void save_lod_glb(const std::vector<LodAssetLevel>& levels, const std::string& path) {
  if (levels.empty()) throw UsageError(path, "an LOD asset needs at least one level");
  for (size_t i = 0; i < levels.size(); ++i) {
    const double c = levels[i].min_screen_coverage;
    if (!(c >= 0 && c <= 1) || (i > 0 && c > levels[i - 1].min_screen_coverage))
      throw UsageError(path, "screen coverages must be in [0, 1] and decrease from level to level");
    validate(*levels[i].mesh, path);
  }
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "meshlod";
  model.buffers.emplace_back();
  std::vector<int> lod_nodes;
  tinygltf::Value::Array coverage;
  for (size_t i = 0; i < levels.size(); ++i) {
    tinygltf::Node node;
    node.mesh = append_model(model, detail::gltf_model(*levels[i].mesh, path));
    node.name = "LOD" + std::to_string(i);
    model.meshes[node.mesh].name = node.name;
    model.nodes.push_back(node);
    if (i > 0) lod_nodes.push_back(static_cast<int>(i));
    coverage.emplace_back(levels[i].min_screen_coverage);
  }
  if (levels.size() > 1) {
    tinygltf::Value::Object ids;
    tinygltf::Value::Array id_list;
    for (int node : lod_nodes) id_list.emplace_back(node);
    ids["ids"] = tinygltf::Value(id_list);
    model.nodes[0].extensions["MSFT_lod"] = tinygltf::Value(ids);
    tinygltf::Value::Object extras;
    extras["MSFT_screencoverage"] = tinygltf::Value(coverage);
    model.nodes[0].extras = tinygltf::Value(extras);
    model.extensionsUsed.push_back("MSFT_lod");
  }
  tinygltf::Scene scene;
  scene.nodes = {0};
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  write_file_atomically(path, detail::encode_glb(model));
}

}  // namespace meshlod
