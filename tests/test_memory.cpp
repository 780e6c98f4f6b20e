// LargeVector: values survive growth across the mapped-block size, and a freed array goes back
// to the system at once, with no malloc_trim.
#include "meshlod/memory.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <numeric>
#include <vector>

#ifdef __linux__
#include <sys/mman.h>
#include <unistd.h>
#endif

namespace {

TEST(LargeVector, KeepsItsValuesAsItGrowsPastTheMappedSize) {
  meshlod::LargeVector<uint32_t> values;
  for (uint32_t i = 0; i < 100000; ++i) values.push_back(i * 7u);  // from heap blocks to mapped ones
  for (uint32_t i = 0; i < 100000; ++i) ASSERT_EQ(values[i], i * 7u) << "at " << i;
  values.resize(10);
  values.shrink_to_fit();  // back to a heap block
  EXPECT_EQ(values.back(), 63u);
}

#ifdef __linux__
// Whether all of [data, data + bytes) is mapped in this process: mincore fails on a range with
// unmapped pages (and, unlike the resident-memory counters, exactly).
bool is_mapped(const void* data, size_t bytes) {
  const uintptr_t page = uintptr_t(sysconf(_SC_PAGESIZE));
  const uintptr_t begin = reinterpret_cast<uintptr_t>(data) & ~(page - 1);
  const uintptr_t end = reinterpret_cast<uintptr_t>(data) + bytes;
  std::vector<unsigned char> resident((end - begin + page - 1) / page);
  return mincore(reinterpret_cast<void*>(begin), end - begin, resident.data()) == 0;
}

TEST(LargeVector, ReturnsItsMemoryWhenFreed) {
  if (!meshlod::large_blocks_are_mapped()) GTEST_SKIP() << "this build takes every block from operator new";
  // glibc maps a block this large itself, but once it has freed one it raises its threshold
  // to that size (and its heap trimming threshold to twice that), and keeps the blocks that
  // come after in its heap: the case LargeVector is for. (MALLOC_MMAP_THRESHOLD_ and the like
  // in the environment fix the thresholds, and then a heap block would pass as well.)
  constexpr size_t kPrimingBytes = size_t(20) << 20;
  void* priming = std::malloc(kPrimingBytes);
  ASSERT_NE(priming, nullptr);
  static_cast<volatile char*>(priming)[0] = 1;
  std::free(priming);
  constexpr size_t kCount = size_t(4) << 20;  // 16 MB of uint32_t
  const void* data = nullptr;
  {
    meshlod::LargeVector<uint32_t> values(kCount);
    std::iota(values.begin(), values.end(), 0u);
    data = values.data();
    ASSERT_TRUE(is_mapped(data, kCount * sizeof(uint32_t)));
    EXPECT_EQ(values[kCount - 1], uint32_t(kCount - 1));
  }
  EXPECT_FALSE(is_mapped(data, kCount * sizeof(uint32_t))) << "the freed array is still mapped";
}
#endif

}  // namespace
