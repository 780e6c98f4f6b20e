// Levels of an MSFT_lod GLB. glTF keeps the coarser levels out of the scene (only LOD0's
// extension lists their nodes), so load_mesh sees LOD0 alone. To load level k, the GLB is
// rewritten with a scene holding that level's node instead of LOD0, and the same binary chunk
// (buffers and images untouched), then read by load_mesh like any GLB.
#include "lod_asset.h"

#include "meshlod/io.h"

#include <nlohmann/json.hpp>

#include <unistd.h>
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace meshlod::detail {

namespace {

constexpr const char* level_marker = "#LOD";

struct Glb {
  nlohmann::json json;
  std::string binary;  // the BIN chunk's bytes, empty when there is none
};

uint32_t read_u32(const std::string& bytes, size_t at) {
  uint32_t value = 0;
  std::memcpy(&value, bytes.data() + at, 4);  // GLB is little-endian, as every target here
  return value;
}

Glb read_glb(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw InputError(path, "cannot be read");
  const std::string bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  if (bytes.size() < 20 || bytes.compare(0, 4, "glTF") != 0 || read_u32(bytes, 4) != 2)
    throw InputError(path, "not a glTF 2.0 binary (GLB) file");
  const size_t json_length = read_u32(bytes, 12);
  if (bytes.compare(16, 4, "JSON") != 0 || 20 + json_length > bytes.size())
    throw InputError(path, "GLB without a complete JSON chunk");
  Glb glb;
  try {
    glb.json = nlohmann::json::parse(bytes.substr(20, json_length));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("GLB JSON chunk: ") + e.what());
  }
  const size_t binary_at = 20 + json_length;
  if (binary_at + 8 <= bytes.size() && bytes.compare(binary_at + 4, 4, std::string("BIN\0", 4)) == 0) {
    const size_t binary_length = read_u32(bytes, binary_at);
    if (binary_at + 8 + binary_length > bytes.size()) throw InputError(path, "GLB binary chunk is truncated");
    glb.binary = bytes.substr(binary_at + 8, binary_length);
  }
  return glb;
}

void append_u32(std::string& out, uint32_t value) {
  char bytes[4];
  std::memcpy(bytes, &value, 4);
  out.append(bytes, 4);
}

std::string write_glb(const Glb& glb) {
  std::string json = glb.json.dump();
  json.append((4 - json.size() % 4) % 4, ' ');  // chunks are 4-byte aligned; JSON pads with spaces
  std::string binary = glb.binary;
  binary.append((4 - binary.size() % 4) % 4, '\0');
  std::string out = "glTF";
  append_u32(out, 2);
  append_u32(out, static_cast<uint32_t>(12 + 8 + json.size() + (binary.empty() ? 0 : 8 + binary.size())));
  append_u32(out, static_cast<uint32_t>(json.size()));
  out += "JSON" + json;
  if (!binary.empty()) {
    append_u32(out, static_cast<uint32_t>(binary.size()));
    out += std::string("BIN\0", 4) + binary;
  }
  return out;
}

// The scene's node carrying MSFT_lod, and the level nodes it names (itself first); empty when
// there is none.
std::vector<int> lod_nodes(const nlohmann::json& json, size_t& scene, size_t& slot) {
  scene = json.value("scene", 0);
  if (!json.contains("scenes") || scene >= json["scenes"].size()) return {};
  const nlohmann::json& roots = json["scenes"][scene].value("nodes", nlohmann::json::array());
  for (slot = 0; slot < roots.size(); ++slot) {
    const int root = roots[slot].get<int>();
    const nlohmann::json& node = json["nodes"].at(root);
    if (!node.contains("extensions") || !node["extensions"].contains("MSFT_lod")) continue;
    std::vector<int> nodes{root};
    for (const auto& id : node["extensions"]["MSFT_lod"].value("ids", nlohmann::json::array()))
      nodes.push_back(id.get<int>());
    return nodes;
  }
  return {};
}

}  // namespace

std::string lod_level_name(const std::string& glb, int level) {
  return glb + level_marker + std::to_string(level);
}

int count_lod_levels(const std::string& glb) {
  const Glb asset = read_glb(glb);
  size_t scene = 0, slot = 0;
  try {
    return static_cast<int>(lod_nodes(asset.json, scene, slot).size());
  } catch (const nlohmann::json::exception& e) {
    throw InputError(glb, std::string("malformed MSFT_lod nodes: ") + e.what());
  }
}

Mesh load_level_or_file(const std::string& name) {
  const size_t marker = name.rfind(level_marker);
  if (marker == std::string::npos || file_extension(name.substr(0, marker)) != "glb") return load_mesh(name);
  const std::string path = name.substr(0, marker);
  const int level = std::atoi(name.c_str() + marker + std::strlen(level_marker));
  Glb asset = read_glb(path);
  size_t scene = 0, slot = 0;
  std::vector<int> nodes;
  try {
    nodes = lod_nodes(asset.json, scene, slot);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("malformed MSFT_lod nodes: ") + e.what());
  }
  if (level < 0 || level >= static_cast<int>(nodes.size()))
    throw InputError(name, "no such level (the file holds " + std::to_string(nodes.size()) + ")");
  asset.json["scenes"][scene]["nodes"][slot] = nodes[level];

  // load_mesh reads files; the rewritten asset goes to a temporary one, removed when read.
  struct TemporaryFile {
    std::filesystem::path path;
    ~TemporaryFile() {
      std::error_code ignored;
      std::filesystem::remove(path, ignored);
    }
  } temporary{std::filesystem::temp_directory_path() / ("meshlod-view-" + std::to_string(::getpid()) + "-level.glb")};
  write_file_atomically(temporary.path.string(), write_glb(asset));
  try {
    return load_mesh(temporary.path.string());
  } catch (const InputError& e) {
    // Name the level, not the temporary file.
    const std::string what = e.what();
    throw InputError(name, e.file().empty() ? what : what.substr(std::min(what.size(), e.file().size() + 2)));
  }
}

}  // namespace meshlod::detail
