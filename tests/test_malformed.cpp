// Hostile inputs against the real `meshlod info` binary: tests/data/malformed/expected.tsv
// lists each file with the exit code and a piece of the one-line error it must produce.
// The binary is run as a child process, not the library called in-process, because a
// crash, a hang or a second stderr line is exactly what these files are meant to provoke.
#include "fixtures.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#ifndef MESHLOD_TEST_DATA_DIR
#error "MESHLOD_TEST_DATA_DIR must name the tests/data directory"
#endif
#ifndef MESHLOD_BINARY
#error "MESHLOD_BINARY must name the meshlod executable"
#endif

namespace {

// AddressSanitizer reserves terabytes of address space up front, so under it the 4 GiB cap
// would fail every run; ASan's own allocation checks stand in for it there.
#if defined(__SANITIZE_ADDRESS__)
constexpr const char* kMemoryLimit = "";
#else
constexpr const char* kMemoryLimit = "ulimit -v 4194304; ";
#endif

struct Case {
  std::string file;
  int exit_code = 0;
  std::string substring;
};

// A function, not a global: the manifest is read while test parameters are registered.
std::string corpus_dir() {
  return std::string(MESHLOD_TEST_DATA_DIR) + "/malformed";
}

// Names the row in failure output instead of gtest's byte dump.
void PrintTo(const Case& c, std::ostream* os) {
  *os << c.file;
}

std::vector<Case> read_manifest() {
  std::vector<Case> cases;
  std::ifstream in(corpus_dir() + "/expected.tsv");
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    Case c;
    std::string code;
    std::getline(fields, c.file, '\t');
    std::getline(fields, code, '\t');
    std::getline(fields, c.substring);
    c.exit_code = std::stoi(code);
    cases.push_back(c);
  }
  return cases;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

// The command goes through /bin/sh, so paths are single-quoted.
std::string quoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// The inputs are at most a few kilobytes: a case that needs more than the program's own
// footprint believed a count it should have checked.
constexpr long kPeakLimitKb = 400 * 1024;

meshlod::test::CommandResult run_info(const std::string& path) {
  // timeout turns a hang into exit code 124 instead of a stuck test run; the address-space
  // limit turns allocating for a header's claimed counts into a fast failure rather than
  // gigabytes of RAM (a good load needs well under 1 GiB).
  return meshlod::test::run_command(std::string(kMemoryLimit) + "timeout 10 " + quoted(MESHLOD_BINARY) + " info " +
                                    quoted(path));
}

class Malformed : public testing::TestWithParam<Case> {};

TEST_P(Malformed, FailsWithOneLineNamingTheFile) {
  const Case& c = GetParam();
  const std::string path = corpus_dir() + "/" + c.file;
  const meshlod::test::CommandResult outcome = run_info(path);
  SCOPED_TRACE("stderr: " + outcome.err);

  EXPECT_EQ(outcome.exit_code, c.exit_code);
  EXPECT_LT(outcome.peak_rss_kb, kPeakLimitKb);
  EXPECT_EQ(std::count(outcome.err.begin(), outcome.err.end(), '\n'), 1);
  EXPECT_TRUE(!outcome.err.empty() && outcome.err.back() == '\n');
  EXPECT_EQ(outcome.err.rfind("meshlod info: ", 0), 0u);
  const size_t at = outcome.err.find(path);
  EXPECT_NE(at, std::string::npos) << "the message must name " << path;
  // Only the text after the path counts: the file names themselves say what is wrong with
  // them ("..._truncated_...") and would otherwise satisfy the check.
  const std::string problem = at == std::string::npos ? outcome.err : outcome.err.substr(at + path.size());
  EXPECT_NE(lower(problem).find(lower(c.substring)), std::string::npos) << "expected to contain: " << c.substring;
}

// A missing or mangled manifest would otherwise pass by generating no tests at all.
TEST(MalformedManifest, ListsTheCorpus) {
  EXPECT_GE(read_manifest().size(), 24u);
}

INSTANTIATE_TEST_SUITE_P(Corpus, Malformed, testing::ValuesIn(read_manifest()),
                         [](const testing::TestParamInfo<Case>& info) {
                           std::string name = info.param.file;
                           for (char& ch : name)
                             if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
                           return name;
                         });

}  // namespace
