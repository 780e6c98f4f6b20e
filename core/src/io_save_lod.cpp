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

// Screen coverages per level: in [0, 1] and not increasing.
void check_screen_coverages(const std::vector<double>& coverages, const std::string& path) {
  for (size_t i = 0; i < coverages.size(); ++i)
    if (!(coverages[i] >= 0 && coverages[i] <= 1) || (i > 0 && coverages[i] > coverages[i - 1]))
      throw UsageError(path, "screen coverages must be in [0, 1] and decrease from level to level");
}

}  // namespace

void save_lod_glb(const std::vector<LodAssetLevel>& levels, const std::string& path) {
  if (levels.empty()) throw UsageError(path, "an LOD asset needs at least one level");
  std::vector<double> coverages;
  for (const LodAssetLevel& level : levels) {
    coverages.push_back(level.min_screen_coverage);
    validate(*level.mesh, path);
  }
  check_screen_coverages(coverages, path);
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

void save_lod_scene_glb(const std::vector<SceneNode>& nodes, const std::vector<int>& roots,
                        const std::vector<LodSceneMesh>& meshes, const std::string& path) {
  const size_t level_count = meshes.empty() ? 0 : meshes[0].levels.size();
  if (level_count == 0) throw UsageError(path, "a scene needs at least one mesh with at least one level");
  for (const LodSceneMesh& mesh : meshes) {
    if (mesh.levels.size() != level_count || mesh.min_screen_coverage.size() != level_count)
      throw UsageError(path, "every mesh needs the same number of levels, each with a screen coverage");
    check_screen_coverages(mesh.min_screen_coverage, path);
    for (const std::vector<const Mesh*>& level : mesh.levels) {
      if (level.empty() || level.size() != mesh.levels[0].size())
        throw UsageError(path, "every level of a mesh needs one mesh per primitive");
      for (const Mesh* primitive : level) validate(*primitive, path);
    }
  }
  for (const SceneNode& node : nodes)
    if (node.mesh >= static_cast<int>(meshes.size())) throw UsageError(path, "a node refers to a missing mesh");

  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "meshlod";
  model.buffers.emplace_back();
  // Each level of each mesh: its primitives, each built as its own model and appended, gathered
  // into one glTF mesh.
  std::vector<std::vector<int>> level_mesh(meshes.size());  // [mesh][level] -> glTF mesh
  for (size_t m = 0; m < meshes.size(); ++m)
    for (size_t k = 0; k < level_count; ++k) {
      tinygltf::Mesh merged;
      merged.name = k == 0 ? meshes[m].name : meshes[m].name + "_LOD" + std::to_string(k);
      for (const Mesh* primitive : meshes[m].levels[k]) {
        const size_t first = static_cast<size_t>(append_model(model, detail::gltf_model(*primitive, path)));
        for (size_t i = first; i < model.meshes.size(); ++i)
          merged.primitives.insert(merged.primitives.end(), model.meshes[i].primitives.begin(),
                                   model.meshes[i].primitives.end());
        model.meshes.resize(first);
      }
      level_mesh[m].push_back(static_cast<int>(model.meshes.size()));
      model.meshes.push_back(merged);
    }
  for (const SceneNode& node : nodes) {
    tinygltf::Node out;
    out.name = node.name;
    out.matrix = node.matrix;
    out.translation = node.translation;
    out.rotation = node.rotation;
    out.scale = node.scale;
    out.children = node.children;
    if (node.mesh >= 0) out.mesh = level_mesh[node.mesh][0];
    model.nodes.push_back(out);
  }
  // The coarser levels of each node: nodes outside the scene, placed as the node is.
  for (size_t n = 0; n < nodes.size() && level_count > 1; ++n) {
    if (nodes[n].mesh < 0) continue;
    tinygltf::Value::Array ids, coverage;
    coverage.emplace_back(meshes[nodes[n].mesh].min_screen_coverage[0]);
    for (size_t k = 1; k < level_count; ++k) {
      tinygltf::Node lod = model.nodes[n];
      lod.name = (nodes[n].name.empty() ? "node" + std::to_string(n) : nodes[n].name) + "_LOD" + std::to_string(k);
      lod.children.clear();
      lod.mesh = level_mesh[nodes[n].mesh][k];
      ids.emplace_back(static_cast<int>(model.nodes.size()));
      coverage.emplace_back(meshes[nodes[n].mesh].min_screen_coverage[k]);
      model.nodes.push_back(lod);
    }
    tinygltf::Value::Object extension, extras;
    extension["ids"] = tinygltf::Value(ids);
    model.nodes[n].extensions["MSFT_lod"] = tinygltf::Value(extension);
    extras["MSFT_screencoverage"] = tinygltf::Value(coverage);
    model.nodes[n].extras = tinygltf::Value(extras);
    if (std::find(model.extensionsUsed.begin(), model.extensionsUsed.end(), "MSFT_lod") == model.extensionsUsed.end())
      model.extensionsUsed.push_back("MSFT_lod");
  }
  tinygltf::Scene scene;
  scene.nodes = roots;
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  write_file_atomically(path, detail::encode_glb(model));
}

}  // namespace meshlod
