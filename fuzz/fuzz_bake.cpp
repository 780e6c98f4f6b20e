// libFuzzer entry point: see fuzz_inputs.h for what one input does.
#include "fuzz_inputs.h"
#include "meshlod/mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    meshlod::fuzz::bake_one(data, size);
  } catch (const meshlod::Error&) {
    // A clear error on bad input is the right answer; anything else escapes and is reported.
  }
  return 0;
}
