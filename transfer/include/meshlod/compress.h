// meshlod transfer: block compression of mip chains into DDS files (NVIDIA Texture Tools 2),
// their decoding back (OpenImageIO), and the error the two steps introduce.
//
// Engines budget textures block-compressed: BC5 for tangent-space normal maps (X and Y in two
// BC4 channels, Z rebuilt in the shader as sqrt(1 - x^2 - y^2)), BC1 for opaque colour (8x
// smaller than RGBA8), BC3 for colour with alpha (4x). Debian's NVTT 2.0 has no BC7 encoder.
#pragma once

#include "meshlod/mips.h"

#include <cstdint>
#include <string>
#include <vector>

namespace meshlod {

enum class BlockFormat { bc1, bc3, bc5 };

const char* block_format_name(BlockFormat format);  // "BC1", "BC3", "BC5"

// BC5 for normal maps; for colour BC1 when every alpha is at least 254/255, else BC3.
BlockFormat choose_block_format(const BakedMap& base, MapEncoding encoding);

struct CompressedTexture {
  BlockFormat format = BlockFormat::bc1;
  std::vector<uint8_t> dds;  // the DDS file NVTT wrote: header and every level of the chain
  size_t rgba8_bytes = 0;    // the same chain as uncompressed RGBA8, for the size ratio
};

// Compresses every level of `chain` (level 0 first, sizes halving down to 1 x 1, as
// build_mip_chain gives) at NVTT's production quality (BC1: its fastest, the only BC1 mode that
// gives the same bytes on every run); the levels are quantized to 8 bits
// first. BC5 takes the normal's encoded X and Y (red, green). With `coverage` (per level, the
// texels the bake covered: coverage_chain), a block holding covered texels is compressed with
// its gutter texels clamped to the covered ones' range, so that its endpoints serve the
// surface alone. Deterministic. Throws std::runtime_error when NVTT fails.
CompressedTexture compress_mip_chain(const std::vector<BakedMap>& chain, BlockFormat format,
                                     const std::vector<std::vector<uint8_t>>& coverage = {});

// Every mip level of a DDS file as floats in [0,1] through OpenImageIO, level 0 first; `name`
// names it in errors (InputError). BC5 levels come back with Z rebuilt from X and Y.
std::vector<BakedMap> decode_dds(const std::vector<uint8_t>& dds, const std::string& name);

// Per level, what the decoded chain differs from the chain it was compressed from, over the
// level's covered texels (coverage_chain): angles between the normals (degrees) for normal
// maps, PSNR of the 8-bit RGB values (dB) for colour.
struct LevelError {
  int width = 0, height = 0;
  size_t texels = 0;  // covered texels compared
  double mean_angle_degrees = 0, p99_angle_degrees = 0;
  double psnr_db = 0;  // infinite when identical
};

std::vector<LevelError> compare_chains(const std::vector<BakedMap>& reference, const std::vector<BakedMap>& decoded,
                                       MapEncoding encoding, const std::vector<std::vector<uint8_t>>& coverage);

// A baked map made engine-ready: its mip chain (mips.h), block-compressed into a DDS file,
// decoded again through OpenImageIO and compared level by level with the chain.
struct EngineTexture {
  std::string name;  // the map's
  CompressedTexture compressed;
  std::vector<LevelError> errors;  // per level, over the texels the bake covered
};

EngineTexture make_engine_texture(const BakedMap& map, const TexelCharts& charts);

}  // namespace meshlod
