// `meshlod bake` on files: the preparation of the LOD, the bake and the outputs, all or nothing.
#include "meshlod/bake_files.h"

#include "meshlod/io.h"
#include "meshlod/texture_report.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>

namespace meshlod {

bool uvs_inside_unit_square(const Mesh& mesh) {
  if (!mesh.has_uvs(0)) return false;
  for (const Vec2f& uv : mesh.uvs[0])
    if (uv.minCoeff() < 0 || uv.maxCoeff() > 1) return false;
  return true;
}

std::string prepare_for_bake(Mesh& lod, AtlasChoice choice, int size, const std::string& name) {
  const bool keep = choice == AtlasChoice::keep || (choice == AtlasChoice::automatic && uvs_inside_unit_square(lod));
  if (keep && !uvs_inside_unit_square(lod))
    throw InputError(name, "--atlas keep needs texture coordinates inside [0,1]");
  if (!lod.has_normals()) compute_smooth_normals(lod);
  std::string atlas;
  if (keep) {
    atlas = "keep";
  } else if (choice == AtlasChoice::triangles) {
    pack_triangles(lod, size);
    atlas = "triangles";
  } else {
    pack_charts(lod, size);
    atlas = "charts";
  }
  compute_tangents(lod, name);
  return atlas;
}

namespace {

// The LOD as baked: its atlas, normals and tangents.
Mesh prepare_lod(const BakeFilesOptions& options, std::string& atlas_name) {
  Mesh lod = load_mesh(options.lod_path);
  atlas_name = prepare_for_bake(lod, options.atlas, options.bake.size, options.lod_path);
  return lod;
}

// Removes the files written so far unless release() is called: no partial output.
class OutputTransaction {
 public:
  ~OutputTransaction() {
    if (!committed_)
      for (const std::string& path : written_) std::filesystem::remove(path);
  }
  void add(const std::string& path) { written_.push_back(path); }
  const std::vector<std::string>& written() const { return written_; }
  void commit() { committed_ = true; }

 private:
  std::vector<std::string> written_;
  bool committed_ = false;
};

nlohmann::ordered_json stats_json(const BakeStats& s) {
  const double samples = std::max<double>(1.0, static_cast<double>(s.samples));
  return {{"samples", s.samples},
          {"covered_texels", s.covered_texels},
          {"ray_hit_rate", s.ray_hits / samples},
          {"fallback_rate", s.fallbacks / samples},
          {"miss_rate", s.misses / samples},
          {"max_distance", s.max_distance},
          {"displacement_scale", s.displacement_scale},
          {"bake_seconds", s.seconds},
          {"setup_seconds", s.setup_seconds},
          {"sampling_seconds", s.sampling_seconds},
          {"samples_per_second", s.seconds > 0 ? s.samples / s.seconds : 0.0}};
}

}  // namespace

BakeFilesResult bake_files(const BakeFilesOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  BakeFilesResult result;
  if (options.compress && options.bits == ImageBits::half_float)
    throw UsageError("", "--compress needs PNG maps: the DDS files stand beside their PNG fallback");
  if (options.compress && options.bake.bake_normal && options.bake.normal_space != NormalSpace::tangent)
    throw UsageError("", "--compress needs --space tangent: BC5 keeps a normal's X and Y and rebuilds Z >= 0");
  // Everything is read and checked before the first file is written.
  const Mesh original = load_mesh(options.original_path);
  Mesh lod = prepare_lod(options, result.atlas);
  BakeOptions bake_options = options.bake;
  const bool has_color_source =
      original.has_colors() || std::any_of(original.materials.begin(), original.materials.end(),
                                           [](const Material& m) { return !m.base_color_texture.empty(); });
  if (options.color_only_if_available && !has_color_source) bake_options.bake_color = false;
  const BakeResult baked = bake(original, lod, bake_options, options.original_path, options.lod_path);
  result.stats = baked.stats;
  Mesh uv_transferred;
  double uv_distortion = 0;
  if (options.uv_transfer) {
    uv_transferred = load_mesh(options.lod_path);
    if (!original.has_uvs(0)) throw InputError(options.original_path, "--uv-transfer needs UVs on the original");
    uv_distortion = transfer_uvs(original, uv_transferred);
  }

  namespace fs = std::filesystem;
  fs::create_directories(options.output_directory);
  OutputTransaction output;
  const std::string extension = options.bits == ImageBits::half_float ? "exr" : "png";
  Material material;
  material.name = "baked";
  nlohmann::ordered_json maps = nlohmann::ordered_json::object();
  // Compression can fail too: it runs before the first file is written.
  std::vector<EngineTexture> compressed;
  if (options.compress)
    for (const BakedMap& map : baked.maps)
      if (map.name != "displacement") compressed.push_back(make_engine_texture(map, baked.texel_charts));
  size_t next_compressed = 0;
  for (const BakedMap& map : baked.maps) {
    const std::string path = (fs::path(options.output_directory) / (map.name + "." + extension)).string();
    write_map(map, path, options.bits);
    output.add(path);
    maps[map.name] = path;
    if (extension != "png") continue;  // glTF textures are PNG or JPEG
    Texture texture{path, {}, "image/png", {}};
    if (options.compress && map.name != "displacement") {
      texture.dds = compressed[next_compressed++].compressed.dds;
      const std::string dds_path = (fs::path(options.output_directory) / (map.name + ".dds")).string();
      write_file_atomically(dds_path, std::string(texture.dds.begin(), texture.dds.end()));
      output.add(dds_path);
      maps[map.name + "_dds"] = dds_path;
    }
    if (map.name == "color") material.base_color_texture = texture;
    if (map.name == "normal" && options.bake.normal_space == NormalSpace::tangent) material.normal_texture = texture;
  }
  lod.materials = {material};
  lod.triangle_material.clear();
  const std::string lod_out = (fs::path(options.output_directory) / "lod.glb").string();
  save_mesh(lod, lod_out);
  output.add(lod_out);
  if (options.uv_transfer) {
    const std::string path = (fs::path(options.output_directory) / "lod_uv_transfer.glb").string();
    save_mesh(uv_transferred, path);
    output.add(path);
  }

  result.total_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  nlohmann::ordered_json summary;
  summary["original"] = {{"file", options.original_path}, {"triangles", original.triangles.size()}};
  summary["lod"] = {{"file", options.lod_path},
                    {"triangles", lod.triangles.size()},
                    {"wedges", lod.wedge_count()},
                    {"output", lod_out}};
  summary["atlas"] = result.atlas;
  summary["size"] = options.bake.size;
  summary["supersample"] = options.bake.supersample;
  summary["filter"] = options.bake.filter == SampleFilter::tent ? "tent" : "box";
  summary["normal_space"] = options.bake.normal_space == NormalSpace::tangent ? "tangent" : "object";
  summary["format"] = options.bits == ImageBits::uint8    ? "png8"
                      : options.bits == ImageBits::uint16 ? "png16"
                                                          : "exr-half";
  summary["maps"] = maps;
  summary["stats"] = stats_json(baked.stats);
  if (options.uv_transfer) summary["uv_transfer"] = {{"distortion", uv_distortion}};
  if (options.compress) {
    summary["mips"] = mip_cleanliness_json(measure_mip_cleanliness(baked.texel_charts), options.bake.size);
    summary["compressed"] = engine_textures_json(compressed);
  }
  summary["seconds"] = result.total_seconds;
  const std::string summary_path = (fs::path(options.output_directory) / "summary.json").string();
  write_file_atomically(summary_path, summary.dump(2) + "\n");
  output.add(summary_path);
  output.commit();
  result.written = output.written();
  return result;
}

}  // namespace meshlod
