// meshlod transfer: the whole `meshlod bake` job on files: read both meshes, give the LOD its
// atlas, normals and tangents, bake, write the maps, the LOD (GLB, maps attached) and a JSON
// summary into one directory.
#pragma once

#include "meshlod/transfer.h"

#include <string>
#include <vector>

namespace meshlod {

enum class AtlasChoice { automatic, keep, triangles, charts };

// Whether the mesh has a first UV set and all of it lies inside [0,1]^2, where the atlas
// `automatic` keeps it.
bool uvs_inside_unit_square(const Mesh& mesh);

// Gives `lod` what a bake needs: its atlas (automatic: keep its UVs when they lie inside
// [0,1]^2, else charts), smooth normals when it has none, and MikkTSpace tangents. Returns the
// atlas used ("keep", "triangles" or "charts"). Throws InputError naming `name`.
std::string prepare_for_bake(Mesh& lod, AtlasChoice choice, int size, const std::string& name);

struct BakeFilesOptions {
  std::string original_path, lod_path, output_directory;
  BakeOptions bake;
  // automatic: keep the LOD's UVs when it has them inside [0,1]^2, else a chart atlas.
  AtlasChoice atlas = AtlasChoice::automatic;
  ImageBits bits = ImageBits::uint8;  // half_float writes EXR, the others PNG
  // Also write lod_uv_transfer.glb: the LOD with the original's UVs and materials at the
  // corresponding points, so it can reuse the original's textures without a bake.
  bool uv_transfer = false;
  // With bake.bake_color: leave the colour map out, instead of failing, when the original has
  // neither vertex colours nor a base-colour texture.
  bool color_only_if_available = false;
  // Also write the tangent-space normal map and the colour map block-compressed with their
  // mip chains (OUTDIR/normal.dds as BC5, color.dds as BC1 or BC3), referenced from lod.glb
  // through MSFT_texture_dds with the PNG as the fallback; the summary gives each level's
  // error and how far down the chains stay clean. Needs PNG maps and tangent space (BC5 keeps
  // X and Y only); displacement maps stay uncompressed.
  bool compress = false;
};

struct BakeFilesResult {
  BakeStats stats;
  std::string atlas;                 // "keep" or "triangles"
  std::vector<std::string> written;  // every file, in the order written
  double total_seconds = 0;
};

// Writes OUTDIR/normal.png (or .exr), color.png, displacement.png as requested (with compress,
// normal.dds and color.dds too), OUTDIR/lod.glb
// (new UVs, normals, tangents; a tangent-space normal map and the colour map attached as its
// material when they are PNGs), OUTDIR/summary.json and, with uv_transfer,
// OUTDIR/lod_uv_transfer.glb. Throws InputError naming the file at fault and UsageError for
// options out of range, before anything is written; if writing fails midway, the files already
// written are removed again.
BakeFilesResult bake_files(const BakeFilesOptions& options);

// Each LOD wedge gets the UV of the original at its corresponding point (closest point, seen
// from just inside each of its triangles; an LOD triangle that an original seam runs through
// takes all three from the original triangle under its centroid, so it never spans the seam;
// wedges whose triangles disagree are split). The LOD takes the original's materials.
// Returns the texture-space distortion: the area-weighted mean |log| of each LOD triangle's
// UV-to-surface area ratio over that of the original triangle under its centroid (0: none).
double transfer_uvs(const Mesh& original, Mesh& lod);

}  // namespace meshlod
