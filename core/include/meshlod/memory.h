// Memory for large computations: arrays that give their memory back to the system when freed,
// and returning the heap's free pages between steps.
#pragma once

#include <cstddef>
#include <new>
#include <vector>

namespace meshlod {

// Returns the free pages of the process's heap to the system (glibc's malloc_trim; nothing
// elsewhere). glibc keeps freed memory resident, and arrays allocated after a large free do not
// always fit where it was: without this a step's peak stacks on what an earlier step freed.
void return_free_memory();

// Blocks of 64 KiB and more mapped from the system one by one (on Linux, outside
// AddressSanitizer builds, which keep operator new and its checks), so that freeing one
// returns it at once: glibc keeps freed blocks of up to 32 MB in its heap (its mapping
// threshold rises to the size of each mapped block freed), and arrays allocated later in
// other sizes stack on them (14 B per vertex above the live arrays at the simplifier's peak
// on the bunny). The whole 2 MiB pages inside a block are advised onto huge pages, as
// advise_huge_pages does. Smaller blocks, and all of them elsewhere, come from operator new.
void* allocate_large(std::size_t bytes);  // throws std::bad_alloc
void free_large(void* data, std::size_t bytes) noexcept;
// Whether blocks of 64 KiB and more are mapped as above in this build.
bool large_blocks_are_mapped();

template <typename T>
struct LargeArrayAllocator {
  // Mapped blocks are page-aligned, the others as operator new aligns.
  static_assert(alignof(T) <= __STDCPP_DEFAULT_NEW_ALIGNMENT__, "over-aligned types need aligned blocks");
  using value_type = T;
  LargeArrayAllocator() = default;
  template <typename U>
  LargeArrayAllocator(const LargeArrayAllocator<U>&) noexcept {}
  T* allocate(std::size_t count) {
    if (count > std::size_t(-1) / sizeof(T)) throw std::bad_alloc();
    return static_cast<T*>(allocate_large(count * sizeof(T)));
  }
  void deallocate(T* data, std::size_t count) noexcept { free_large(data, count * sizeof(T)); }
};

// Stateless: any one frees what any other allocated.
template <typename T, typename U>
bool operator==(const LargeArrayAllocator<T>&, const LargeArrayAllocator<U>&) {
  return true;
}
template <typename T, typename U>
bool operator!=(const LargeArrayAllocator<T>&, const LargeArrayAllocator<U>&) {
  return false;
}

// A working array as large as the mesh.
template <typename T>
using LargeVector = std::vector<T, LargeArrayAllocator<T>>;

}  // namespace meshlod
