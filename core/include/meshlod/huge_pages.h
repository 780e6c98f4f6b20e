// Large arrays on transparent huge pages, where the system grants them on request (Linux with
// THP in "madvise" mode, as Debian ships it).
//
// A bake allocates a few hundred MB in maps and per-triangle tables and touches most of it
// once; on 4 KiB pages that is some 50,000 page faults, and the random reads of hit normals
// and map texels miss the TLB. On 2 MiB pages the dragon's 2048² bake takes ~15% less time;
// the simplifier's per-position and per-edge arrays behave alike.
#pragma once

#include <cstddef>
#include <vector>

namespace meshlod {

// Asks the kernel to back the whole 2 MiB pages inside [data, data + bytes) by huge pages when
// they are first written. A hint: without THP it does nothing, and small ranges are left alone.
void advise_huge_pages(void* data, std::size_t bytes);

// Makes room for `count` values before a resize, assign or run of push_backs: memory that has
// to be allocated anew is advised as above before it is first written.
template <typename T>
void reserve_on_huge_pages(std::vector<T>& values, std::size_t count) {
  if (count <= values.capacity()) return;
  std::vector<T> grown;
  grown.reserve(count);
  advise_huge_pages(grown.data(), count * sizeof(T));
  grown.insert(grown.end(), values.begin(), values.end());  // copied: no moved-from state on a throw
  values.swap(grown);
}

// `count` copies of `value`, in memory advised as above before it is first written.
template <typename T>
std::vector<T> huge_page_vector(std::size_t count, const T& value = T()) {
  std::vector<T> values;
  reserve_on_huge_pages(values, count);
  values.assign(count, value);
  return values;
}

}  // namespace meshlod
