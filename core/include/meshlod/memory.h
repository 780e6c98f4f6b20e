// Returning freed memory to the system between the steps of a large computation.
#pragma once

namespace meshlod {

// Returns the free pages of the process's heap to the system (glibc's malloc_trim; nothing
// elsewhere). glibc keeps freed memory resident, and arrays allocated after a large free do not
// always fit where it was: without this a step's peak stacks on what an earlier step freed.
void return_free_memory();

}  // namespace meshlod
