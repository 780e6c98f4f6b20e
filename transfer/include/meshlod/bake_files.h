// meshlod transfer: the whole `meshlod bake` job on files: read both meshes, give the LOD its
// atlas, normals and tangents, bake, write the maps, the LOD (GLB, maps attached) and a JSON
// summary into one directory.
#pragma once

#include "meshlod/transfer.h"

#include <string>
#include <vector>

namespace meshlod {

enum class AtlasChoice { automatic, keep, triangles, charts };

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
};

struct BakeFilesResult {
  BakeStats stats;
  std::string atlas;                 // "keep" or "triangles"
  std::vector<std::string> written;  // every file, in the order written
  double total_seconds = 0;
};

// Writes OUTDIR/normal.png (or .exr), color.png, displacement.png as requested, OUTDIR/lod.glb
// (new UVs, normals, tangents; a tangent-space normal map and the colour map attached as its
// material when they are PNGs), OUTDIR/summary.json and, with uv_transfer,
// OUTDIR/lod_uv_transfer.glb. Throws InputError naming the file at fault and UsageError for
// options out of range, before anything is written; if writing fails midway, the files already
// written are removed again.
BakeFilesResult bake_files(const BakeFilesOptions& options);

// Each LOD wedge gets the UV of the original at its corresponding point, seen from inside the
// wedge's first triangle (so wedges on two sides of an original UV seam keep their own chart;
// wedges whose triangles disagree are split). The LOD takes the original's materials.
// Returns the texture-space distortion: the area-weighted mean |log| ratio between each
// triangle's UV-to-surface area ratio and the original's overall one (0 = no distortion).
double transfer_uvs(const Mesh& original, Mesh& lod);

}  // namespace meshlod
