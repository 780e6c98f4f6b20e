// LargeVector: values survive growth across the mapped-block size, and a freed array's memory
// goes back to the system at once, with no malloc_trim.
#include "meshlod/memory.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <numeric>
#include <string>

namespace {

// Resident memory of this process in bytes, from /proc (0 where there is none).
double resident_bytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) * 1024.0;
  return 0;
}

TEST(LargeVector, KeepsItsValuesAsItGrowsPastTheMappedSize) {
  meshlod::LargeVector<uint32_t> values;
  for (uint32_t i = 0; i < 100000; ++i) values.push_back(i * 7u);  // from heap blocks to mapped ones
  for (uint32_t i = 0; i < 100000; ++i) ASSERT_EQ(values[i], i * 7u) << "at " << i;
  values.resize(10);
  values.shrink_to_fit();  // back to a heap block
  EXPECT_EQ(values.back(), 63u);
}

TEST(LargeVector, ReturnsItsMemoryWhenFreed) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer builds take every block from operator new";
#else
  if (resident_bytes() == 0) GTEST_SKIP() << "no /proc/self/status here";
  // glibc maps a block this large itself, but once it has freed one it raises its threshold
  // to that size (and its heap trimming threshold to twice that), and keeps what comes after
  // in its heap: the case LargeVector is for.
  constexpr size_t kPrimingBytes = size_t(20) << 20;
  void* priming = std::malloc(kPrimingBytes);
  ASSERT_NE(priming, nullptr);
  static_cast<volatile char*>(priming)[0] = 1;
  std::free(priming);
  constexpr size_t kCount = size_t(4) << 20;  // 16 MB of uint32_t
  const double before = resident_bytes();
  {
    meshlod::LargeVector<uint32_t> values(kCount);
    std::iota(values.begin(), values.end(), 0u);
    EXPECT_GT(resident_bytes() - before, 0.9 * kCount * sizeof(uint32_t));
    EXPECT_EQ(values[kCount - 1], uint32_t(kCount - 1));
  }
  EXPECT_LT(resident_bytes() - before, 2e6) << "the freed array stayed resident";
#endif
}

}  // namespace
