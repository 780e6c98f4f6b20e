// Internal to core/: what every reader shares.
#pragma once

#include "meshlod/io.h"

namespace tinygltf {
class Model;
}

namespace meshlod::detail {

// Readers fill a Mesh with one wedge per source vertex or corner and no welding; finish_load
// welds exact duplicate positions and wedges, drops unreferenced ones, optionally drops
// degenerate faces, validates, and fills the report's counters.
void finish_load(Mesh& mesh, const std::string& path, const LoadOptions& options,
                 LoadReport& report);

void read_obj(const std::string& path, Mesh& mesh, LoadReport& report);
void read_with_openmesh(const std::string& path, Mesh& mesh, LoadReport& report);  // PLY, OFF
void read_stl(const std::string& path, Mesh& mesh, LoadReport& report);
void read_gltf(const std::string& path, Mesh& mesh, LoadReport& report);

// Opens each material texture with OpenImageIO; throws InputError naming the texture.
void check_textures(const Mesh& mesh, const std::string& path);

std::string read_file(const std::string& path);

// The glTF model of one mesh (shared vertex streams, one primitive per material, textures
// embedded), and a model as GLB bytes.
tinygltf::Model gltf_model(const Mesh& mesh, const std::string& path);
std::string encode_glb(const tinygltf::Model& model);

// True when the whole token is a number (strtod's syntax).
bool is_number(const std::string& token);

}  // namespace meshlod::detail
