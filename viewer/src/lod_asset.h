// Internal: the levels of one MSFT_lod GLB (as `meshlod build` writes it), each loadable as a
// mesh of its own. A level is named "FILE.glb#LODk" (k = 0 for the full-detail node), so the
// session and its labels can treat it like any other file.
#pragma once

#include "meshlod/mesh.h"

#include <string>

namespace meshlod::detail {

std::string lod_level_name(const std::string& glb, int level);

// How many levels FILE.glb holds (1 + its MSFT_lod ids), 0 when it has no MSFT_lod node.
// Throws InputError naming the file when it is not a readable GLB.
int count_lod_levels(const std::string& glb);

// A "FILE.glb#LODk" name's level, or a plain file, through load_mesh.
Mesh load_level_or_file(const std::string& name);

}  // namespace meshlod::detail
