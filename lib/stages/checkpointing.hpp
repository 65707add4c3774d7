// Checkpoint and resume of a long stage (lpbf-deposit and lpbf-stress --resume; docs/HARDENING.md, docs/FORMAT.md
// "Checkpoint files"). With `save` set, an interrupt (core/interrupt.hpp) stops the stage's loop at its next
// consistent point -- the DEM after a whole step (it looks every 64 steps), the geometric deposit between two
// particles, the stress solve between two load increments --, hands the loop's complete state to `save`, then
// throws lpbf::Interrupted; without it, the interrupt only throws. Given that state back in `resume`, with the same
// options and inputs, the loop continues from it and ends bit for bit where the uninterrupted run ends. The state is
// opaque bytes (core/bytes.hpp, little-endian; its layout is the stage's); the stage reads and writes no file: the
// caller keeps the bytes (cli/checkpoint.hpp).
#pragma once
#include <functional>
#include <string>

namespace lpbf::stages {

struct Checkpointing {
  // state: the bytes to keep; where: the point reached, for messages ("DEM step 4096", "particle 812 of 2475").
  std::function<void(const std::string& state, const std::string& where)> save;
  std::string resume;  // a state from save, to continue from; empty: start at the beginning
};

}  // namespace lpbf::stages
