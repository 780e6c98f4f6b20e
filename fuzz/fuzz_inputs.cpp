#include "fuzz_inputs.h"

#include "meshlod/io.h"
#include "meshlod/repair.h"
#include "meshlod/simplify.h"
#include "meshlod/bake_files.h"

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

namespace meshlod::fuzz {

namespace {

namespace fs = std::filesystem;

// A temporary file of this process, removed when it goes out of scope.
class TemporaryFile {
 public:
  explicit TemporaryFile(const std::string& extension)
      : path_((fs::temp_directory_path() / ("meshlod-fuzz-" + std::to_string(getpid()) + "." + extension)).string()) {}
  ~TemporaryFile() {
    std::error_code ignored;
    fs::remove(path_, ignored);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// Reads the bytes in order; past the end it yields zeros.
class ByteReader {
 public:
  ByteReader(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  uint8_t byte() { return at_ < size_ ? data_[at_++] : 0; }
  float unit() { return byte() / 255.0f; }

 private:
  const uint8_t* data_;
  size_t size_, at_ = 0;
};

Mesh small_mesh(ByteReader& in) {
  Mesh mesh;
  const size_t positions = 3 + in.byte() % 62, triangles = 1 + in.byte();
  for (size_t p = 0; p < positions; ++p) mesh.positions.emplace_back(in.unit(), in.unit(), in.unit());
  mesh.wedge_position.resize(positions);
  for (uint32_t p = 0; p < positions; ++p) mesh.wedge_position[p] = p;
  for (size_t t = 0; t < triangles; ++t)
    mesh.triangles.push_back({uint32_t(in.byte() % positions), uint32_t(in.byte() % positions), uint32_t(in.byte() % positions)});
  if (in.byte() & 1)
    for (size_t p = 0; p < positions; ++p) mesh.uvs[0].emplace_back(in.unit(), in.unit());
  return mesh;
}

}  // namespace

void load_one(const uint8_t* data, size_t size) {
  if (size == 0) return;
  static const char* const formats[] = {"obj", "ply", "off", "stl", "gltf", "glb"};
  const TemporaryFile file(formats[data[0] % 6]);
  std::ofstream(file.path(), std::ios::binary).write(reinterpret_cast<const char*>(data + 1), std::streamsize(size - 1));
  LoadOptions options;
  options.check_textures = false;  // textures named by a fuzzed file are not there
  Mesh mesh = load_mesh(file.path(), options);
  for (Material& m : mesh.materials) m.base_color_texture = m.normal_texture = {};  // nothing to embed
  static const char* const outputs[] = {"glb", "ply", "obj"};
  const TemporaryFile saved(outputs[data[0] % 3]);
  save_mesh(mesh, saved.path());
  const Mesh again = load_mesh(saved.path(), options);
  if (again.triangles.size() > mesh.triangles.size()) throw std::logic_error("a saved mesh came back with more faces");
  std::error_code ignored;
  fs::remove(fs::path(saved.path()).replace_extension(".mtl"), ignored);
}

namespace {

// The small mesh of the bytes, repaired, and its simplification to a target, with the border
// lock, topology change and 0-2 rounds of the vertex fit the bytes choose; false when repair
// leaves no face.
bool simplified_small_mesh(ByteReader& in, Mesh& original, Mesh& simplified) {
  original = small_mesh(in);
  repair_mesh(original);
  if (original.triangles.empty()) return false;
  SimplifyOptions options;
  options.target_triangles = 1 + in.byte() % original.triangles.size();
  const uint8_t switches = in.byte();
  options.lock_border = switches & 1;
  options.allow_topology_change = switches & 2;
  options.lock_seam_corners = switches & 4;
  options.fit_iterations = in.byte() % 3;
  simplified = simplify(original, options).mesh;
  return true;
}

}  // namespace

void simplify_one(const uint8_t* data, size_t size) {
  ByteReader in(data, size);
  Mesh original, simplified;
  if (simplified_small_mesh(in, original, simplified)) validate(simplified, "simplified");
}

void bake_one(const uint8_t* data, size_t size) {
  ByteReader in(data, size);
  Mesh original, lod;
  if (!simplified_small_mesh(in, original, lod)) return;
  prepare_for_bake(lod, AtlasChoice::triangles, 16, "lod");
  BakeOptions bake_options;
  bake_options.size = 16;
  bake_options.supersample = 1 + in.byte() % 2;
  bake_options.bake_color = false;
  const BakeResult baked = bake(original, lod, bake_options);
  for (const BakedMap& map : baked.maps)
    for (float v : map.texels)
      if (!std::isfinite(v)) throw std::logic_error("a baked texel is not finite");
}

}  // namespace meshlod::fuzz
