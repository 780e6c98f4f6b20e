// meshlod core: reading and writing meshes.
//
// Readers are the libraries': tinyobjloader (OBJ + MTL), OpenMesh (PLY, OFF, STL), tinygltf
// (glTF 2.0 and GLB); OpenImageIO checks that every referenced texture can be read.
// benchmarks/bench_readers.cpp measured the alternatives; see benchmarks/results/readers.md.
#pragma once

#include "meshlod/mesh.h"

#include <string>
#include <vector>

namespace meshlod {

struct LoadOptions {
  bool drop_degenerate = false;  // remove faces with repeated positions or zero area
  bool check_textures = true;    // open every referenced texture with OpenImageIO
};

// What loading changed or noticed, for `meshlod info` and the build report.
struct LoadReport {
  std::string format;                 // "obj", "ply", "off", "stl", "gltf", "glb"
  size_t source_vertices = 0;         // vertices as stored in the file
  size_t source_faces = 0;            // faces as stored (polygons count once)
  size_t triangulated_polygons = 0;   // faces with more than 3 corners that were fanned
  size_t welded_positions = 0;        // exact duplicate positions merged
  size_t welded_wedges = 0;           // exact duplicate (position, attributes) merged
  size_t dropped_degenerate = 0;      // only with LoadOptions::drop_degenerate
  size_t unreferenced_positions = 0;  // positions no face uses (kept out of the mesh)
  std::vector<std::string> warnings;  // one line each
};

// Reads OBJ, PLY, OFF, STL, glTF or GLB (chosen by extension). Throws InputError naming
// `path` and the problem on any unreadable, malformed or inconsistent file; never returns a
// mesh that fails validate(). Node transforms of glTF scenes are applied.
Mesh load_mesh(const std::string& path, const LoadOptions& options = {},
               LoadReport* report = nullptr);

// Writes binary little-endian PLY, OBJ (+ MTL beside it) or GLB (chosen by extension).
// The file appears only when complete: it is written to a temporary name and renamed.
// PLY stores one vertex per wedge (its format has no seams); OBJ and GLB keep the wedge
// structure and materials. GLB embeds the material textures.
void save_mesh(const Mesh& mesh, const std::string& path);

// One asset, several levels of detail, as glTF 2.0 / GLB with Microsoft's MSFT_lod
// extension: the scene holds one node, LOD0, whose extension lists the nodes of the coarser
// levels, and whose extras.MSFT_screencoverage gives, for each level, the smallest screen
// coverage at which it is shown (one value per level; the last one is 0: the coarsest level
// is never culled). Viewers that ignore the extension show LOD0. Textures with identical bytes
// are stored once. Written atomically, like save_mesh.
struct LodAssetLevel {
  const Mesh* mesh = nullptr;
  double min_screen_coverage = 0;  // in [0, 1], decreasing from level to level
};
void save_lod_glb(const std::vector<LodAssetLevel>& levels, const std::string& path);

// A glTF scene with its structure kept, for tools that treat each primitive on its own
// (`meshlod build` gives each its own LOD chain). `nodes` are those reachable from the default
// scene (every root node when there is none), depth first, a parent before its children; each
// keeps its name and local transform as authored. Each mesh a node uses is loaded once, each
// triangle primitive as its own Mesh in the mesh's space (not transformed), with its one
// material as materials[0], and welded, validated and texture-checked as load_mesh does.
// Points and lines are skipped with a warning; a mesh left without triangles is dropped from
// its nodes.
struct SceneNode {
  std::string name;
  std::vector<double> matrix, translation, rotation, scale;  // as in glTF; empty when absent
  int mesh = -1;                                             // index into GltfScene::meshes
  std::vector<int> children;                                 // indices into GltfScene::nodes
};
struct SceneMesh {
  std::string name;
  std::vector<Mesh> primitives;
};
struct GltfScene {
  std::vector<SceneNode> nodes;
  std::vector<int> roots;
  std::vector<SceneMesh> meshes;
  size_t primitive_count() const;
};
// Throws InputError like load_mesh. `report` sums the primitives' counters.
GltfScene load_gltf_scene(const std::string& path, const LoadOptions& options = {}, LoadReport* report = nullptr);

// Writes a scene as GLB with its nodes and meshes, each node with a mesh carrying MSFT_lod:
// node i of `nodes` is node i of the file (its transform and children kept) and shows level 0
// of its mesh; each coarser level is one more node, with the same transform and no children,
// whose mesh has that level's primitives (the nodes' extras.MSFT_screencoverage as in
// save_lod_glb). Every mesh needs the same number of levels and, per level, one Mesh per
// primitive; with one level, no MSFT_lod is written. Written atomically.
struct LodSceneMesh {
  std::string name;
  std::vector<std::vector<const Mesh*>> levels;  // [level][primitive], level 0 first
  std::vector<double> min_screen_coverage;       // per level, as in LodAssetLevel
};
void save_lod_scene_glb(const std::vector<SceneNode>& nodes, const std::vector<int>& roots,
                        const std::vector<LodSceneMesh>& meshes, const std::string& path);

// Writes `bytes` to `path` through a temporary file and a rename.
void write_file_atomically(const std::string& path, const std::string& bytes);

// The lower-case extension of `path` without the dot ("" when there is none).
std::string file_extension(const std::string& path);

}  // namespace meshlod
