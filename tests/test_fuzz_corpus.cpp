// Replays the fuzzers' saved corpus (fuzz/corpus/<target>/) through the same code the fuzz
// targets run: every input ends normally or with meshlod::Error, never another exception (a
// crash or a sanitizer report would end the test too).
#include "fuzz_inputs.h"
#include "meshlod/mesh.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <vector>

namespace meshlod {
namespace {

namespace fs = std::filesystem;

void replay(const std::string& target, const std::function<void(const uint8_t*, size_t)>& run) {
  const fs::path dir = fs::path(MESHLOD_SOURCE_DIR) / "fuzz" / "corpus" / target;
  ASSERT_TRUE(fs::is_directory(dir)) << dir;
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.is_regular_file()) files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  ASSERT_FALSE(files.empty()) << dir;
  for (const fs::path& file : files) {
    std::ifstream in(file, std::ios::binary);
    const std::vector<uint8_t> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    try {
      run(bytes.data(), bytes.size());
    } catch (const Error&) {
      // the clear answer to bad input
    } catch (const std::exception& e) {
      ADD_FAILURE() << file << ": " << e.what();
    }
  }
}

TEST(FuzzCorpus, Load) { replay("load", fuzz::load_one); }
TEST(FuzzCorpus, Simplify) { replay("simplify", fuzz::simplify_one); }
TEST(FuzzCorpus, Bake) { replay("bake", fuzz::bake_one); }

}  // namespace
}  // namespace meshlod
