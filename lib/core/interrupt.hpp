// Interruption (SIGINT, SIGTERM) of a long run: the tools install a handler that only records the signal; the
// stages' long loops (time steps, DEM steps, stress increments) call throw_if_interrupted() at points where
// stopping leaves nothing half-done, so an interrupted tool unwinds like a failed one: no output file, snapshots
// removed, exit 128 + signal (130 for SIGINT, 143 for SIGTERM), one message. Outputs are written atomically, so
// a print interrupted and rerun with make continues from the last complete stage file.
#pragma once
#include "core/error.hpp"

namespace lpbf {

struct Interrupted : Error {
  // `note` (if any) follows the message, e.g. where a checkpoint went and how to resume from it.
  explicit Interrupted(int signal_number, const std::string& note = "");
  int signal;
};

namespace interrupt {

// Records SIGINT and SIGTERM instead of dying (idempotent). A second signal of either kind kills at once.
void install_handlers();

// The signal received since install_handlers() (0: none).
int received();

// Throws Interrupted if a signal was received.
inline void throw_if_interrupted() {
  if (const int s = received(); s != 0) throw Interrupted(s);
}

}  // namespace interrupt
}  // namespace lpbf
