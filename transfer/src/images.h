// transfer internals: decoding the original's textures and sampling them.
#pragma once

#include "meshlod/transfer.h"

namespace meshlod::detail {

// Decodes a material texture with OpenImageIO, from its path or from its encoded bytes (an
// in-memory reader, no temporary file). Throws InputError naming the texture or `mesh_name`.
BakedMap decode_texture(const Texture& texture, const std::string& mesh_name);

// Bilinear lookup at UV (glTF convention: texel centres at (i + 0.5) / width) with the
// material's wrap modes. Grey images give (g, g, g, 1), RGB ones alpha 1.
Vec4f sample_bilinear(const BakedMap& image, const Vec2f& uv, WrapMode wrap_s, WrapMode wrap_t);

}  // namespace meshlod::detail
