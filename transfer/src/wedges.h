// transfer internals: giving every triangle corner its own value of a new wedge attribute.
#pragma once

#include "meshlod/mesh.h"

#include <algorithm>
#include <utility>
#include <vector>

namespace meshlod::detail {

// Appends a copy of element i (when the array is in use).
template <typename T>
void append_copy(std::vector<T>& values, size_t i) {
  if (values.empty()) return;
  const T copy = values[i];
  values.push_back(copy);
}

// Corner 3t+k of the mesh gets corner_value[3t+k]. A wedge whose corners have values that are
// not `same` is split into one copy per value (every other attribute copied along), so seams
// appear exactly where the values differ. Returns the new attribute, one value per wedge.
template <typename T, typename Same>
std::vector<T> split_wedges_by(Mesh& mesh, const std::vector<T>& corner_value, Same same) {
  std::vector<T> wedge_value(mesh.wedge_count());
  std::vector<std::vector<std::pair<T, uint32_t>>> variants(mesh.wedge_count());
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const uint32_t w = mesh.triangles[t][k];
      const T& value = corner_value[3 * t + k];
      auto& list = variants[w];
      auto found = std::find_if(list.begin(), list.end(), [&](const auto& v) { return same(v.first, value); });
      if (found != list.end()) {
        mesh.triangles[t][k] = found->second;
        continue;
      }
      uint32_t target = w;
      if (!list.empty()) {
        target = static_cast<uint32_t>(mesh.wedge_count());
        append_copy(mesh.wedge_position, w);
        append_copy(mesh.normals, w);
        for (auto& set : mesh.uvs) append_copy(set, w);
        append_copy(mesh.colors, w);
        append_copy(mesh.tangents, w);
        wedge_value.push_back(value);
      }
      wedge_value[target] = value;
      list.push_back({value, target});
      mesh.triangles[t][k] = target;
    }
  return wedge_value;
}

}  // namespace meshlod::detail
