#include "meshlod/memory.h"

#include "meshlod/huge_pages.h"

#ifdef __GLIBC__
#include <malloc.h>
#endif
// AddressSanitizer checks only what operator new hands out (older Clang names it only through
// __has_feature).
#if defined(__SANITIZE_ADDRESS__)
#define MESHLOD_ADDRESS_SANITIZER 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MESHLOD_ADDRESS_SANITIZER 1
#endif
#endif
#if defined(__linux__) && !defined(MESHLOD_ADDRESS_SANITIZER)
#include <sys/mman.h>
#define MESHLOD_MAP_LARGE_BLOCKS 1
#endif

namespace meshlod {

void return_free_memory() {
#ifdef __GLIBC__
  malloc_trim(0);
#endif
}

namespace {
constexpr std::size_t kMappedBlock = std::size_t(64) << 10;
}

bool large_blocks_are_mapped() {
#ifdef MESHLOD_MAP_LARGE_BLOCKS
  return true;
#else
  return false;
#endif
}

void* allocate_large(std::size_t bytes) {
#ifdef MESHLOD_MAP_LARGE_BLOCKS
  if (bytes >= kMappedBlock) {
    void* data = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (data == MAP_FAILED) throw std::bad_alloc();
    advise_huge_pages(data, bytes);
    return data;
  }
#endif
  return ::operator new(bytes);
}

void free_large(void* data, std::size_t bytes) noexcept {
#ifdef MESHLOD_MAP_LARGE_BLOCKS
  if (bytes >= kMappedBlock) {
    munmap(data, bytes);
    return;
  }
#endif
  ::operator delete(data);
}

}  // namespace meshlod
