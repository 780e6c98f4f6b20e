// What the fuzz targets do with one input, shared with the test that replays their corpus
// (tests/test_fuzz_corpus.cpp), so that a saved input is checked the same way in both.
//
// Every function returns normally or throws meshlod::Error (a clear InputError/UsageError);
// anything else (another exception, a crash, a sanitizer report) is a bug.
#pragma once

#include <cstddef>
#include <cstdint>

namespace meshlod::fuzz {

// The first byte picks the format (OBJ, PLY, OFF, STL, glTF, GLB); the rest is the file,
// written to a private temporary file and read with load_mesh. A loaded mesh is saved again
// (GLB, PLY, OBJ in turn) and must load back.
void load_one(const uint8_t* data, size_t size);

// The bytes become a small mesh (up to 64 positions, 256 triangles, optional UVs), which is
// repaired and simplified to a target the bytes also choose; the output must validate.
void simplify_one(const uint8_t* data, size_t size);

// The same small mesh, simplified, then baked onto at 16x16 texels (atlas, tangents, maps).
void bake_one(const uint8_t* data, size_t size);

}  // namespace meshlod::fuzz
