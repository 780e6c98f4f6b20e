// `meshlod build`: the arguments and the batch logic around build_asset (pipeline.h).
#pragma once

#include "meshlod/pipeline.h"

#include <string>
#include <vector>

namespace meshlod {

struct BuildArguments {
  std::vector<std::string> inputs;
  std::string output;    // -o: one input
  std::string outdir;    // --outdir: outputs are OUTDIR/<input stem>.glb
  std::string manifest;  // --manifest: a JSON list of {"input": ..., "output": ...}
  std::string report;    // --report: one input; default OUT.report.json beside each output
  bool split = false;
  bool quiet = false;
  size_t jobs = 1;
  BuildOptions options;
};

// Builds every asset (in parallel with `jobs`), writes each one's outputs and report, and
// prints a table per asset in input order. One failed asset does not stop the others: each
// failure is one line on stderr, and the call throws at the end (InputError when every
// failure was bad input, std::runtime_error otherwise) so that the exit code is not 0.
void run_build(const BuildArguments& arguments);

}  // namespace meshlod
