// Hostile option sets and dirty-but-usable meshes against the real meshlod binary:
// tests/data/hostile/cases.tsv lists each case with the exit code, a piece of the message
// and the files it must leave behind. Each case runs in a child process in a directory of
// its own, under a time and address-space limit, and its peak memory is checked.
#include "fixtures.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace meshlod {
namespace {

namespace fs = std::filesystem;

#if defined(__SANITIZE_ADDRESS__)
constexpr const char* kMemoryLimit = "";  // ASan reserves terabytes of address space
#else
constexpr const char* kMemoryLimit = "ulimit -v 4194304; ";
#endif
// The inputs are a few hundred bytes: whatever a case allocates beyond the program's own
// footprint is a bug (a count believed, an option not bounded).
constexpr long kPeakLimitKb = 400 * 1024;

struct Case {
  std::string name, arguments, expected_text;
  int exit_code = 0;
  std::set<std::string> files;
};

void PrintTo(const Case& c, std::ostream* os) {
  *os << c.name;
}

std::string hostile_dir() {
  return std::string(MESHLOD_TEST_DATA_DIR) + "/hostile";
}

std::vector<Case> read_cases() {
  std::vector<Case> cases;
  std::ifstream in(hostile_dir() + "/cases.tsv");
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    Case c;
    std::string code, files;
    std::getline(fields, c.name, '\t');
    std::getline(fields, c.arguments, '\t');
    std::getline(fields, code, '\t');
    std::getline(fields, c.expected_text, '\t');
    std::getline(fields, files);
    c.exit_code = std::stoi(code);
    std::istringstream names(files);
    for (std::string name; std::getline(names, name, ',');)
      if (!name.empty()) c.files.insert(name);
    cases.push_back(c);
  }
  return cases;
}

std::string replace_all(std::string text, const std::string& from, const std::string& to) {
  for (size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size()))
    text.replace(at, from.size(), to);
  return text;
}

std::set<std::string> files_in(const std::string& dir) {
  std::set<std::string> names;
  for (const auto& entry : fs::recursive_directory_iterator(dir))
    if (entry.is_regular_file()) names.insert(fs::relative(entry.path(), dir).string());
  return names;
}

class Hostile : public testing::TestWithParam<Case> {};

TEST_P(Hostile, GivesTheDocumentedOutcome) {
  const Case& c = GetParam();
  const test::TempDir temp("hostile");
  const std::string& out = temp.path();
  const std::string arguments = replace_all(replace_all(c.arguments, "{in}", hostile_dir()), "{out}", out);
  const auto r = test::run_command(std::string(kMemoryLimit) + "timeout 30 " + MESHLOD_BINARY + " " + arguments);
  SCOPED_TRACE("meshlod " + arguments + "\nstdout: " + r.out + "\nstderr: " + r.err);

  EXPECT_EQ(r.exit_code, c.exit_code);
  EXPECT_LT(r.peak_rss_kb, kPeakLimitKb);
  if (c.exit_code != 0) {
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one line";
    EXPECT_NE(r.err.find(c.expected_text), std::string::npos) << "expected to contain: " << c.expected_text;
  } else {
    EXPECT_EQ(r.err, "");
    EXPECT_NE(r.out.find(c.expected_text), std::string::npos) << "expected to contain: " << c.expected_text;
  }
  // Exactly the outputs a success writes; nothing, not even a temporary file, after a failure.
  EXPECT_EQ(files_in(out), c.files);
  // Every mesh written is valid: no non-manifold element the input did not have (LOD0 of a
  // build is the input as it came; the levels below it are repaired).
  auto topology_of = [](const std::string& path) {
    const auto info = test::run_command(std::string(MESHLOD_BINARY) + " info --json " + path);
    EXPECT_EQ(info.exit_code, 0) << path << ": " << info.err;
    return info.exit_code == 0 ? nlohmann::json::parse(info.out) : nlohmann::json::object();
  };
  std::istringstream words(arguments);
  std::string command, input;
  words >> command >> input;
  const nlohmann::json before = c.files.empty() ? nlohmann::json::object() : topology_of(input);
  for (const std::string& file : c.files) {
    if (fs::path(file).extension() == ".json") continue;
    const nlohmann::json after = topology_of(out + "/" + file);
    if (after.empty() || before.empty()) continue;
    for (const char* key : {"non_manifold_edges", "non_manifold_vertices"})
      EXPECT_LE(after["topology"][key].get<size_t>(), before["topology"][key].get<size_t>()) << file << " " << key;
    EXPECT_GT(after["triangles"].get<size_t>(), 0u) << file;
  }
}

// A missing or mangled list would otherwise pass by generating no tests at all.
TEST(HostileList, HoldsTheCases) {
  EXPECT_GE(read_cases().size(), 40u);
}

INSTANTIATE_TEST_SUITE_P(Cases, Hostile, testing::ValuesIn(read_cases()),
                         [](const testing::TestParamInfo<Case>& info) { return info.param.name; });

}  // namespace
}  // namespace meshlod
