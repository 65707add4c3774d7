#include "core/interrupt.hpp"

#include <csignal>
#include <cstring>
#include <string>

namespace lpbf {

namespace {
volatile std::sig_atomic_t received_signal = 0;

extern "C" void record_signal(int s) {
  if (received_signal != 0) {  // the second: the user insists
    std::signal(s, SIG_DFL);
    std::raise(s);
    return;
  }
  received_signal = s;
}
}  // namespace

Interrupted::Interrupted(int signal_number, const std::string& note)
    : Error(std::string("interrupted by ") + (signal_number == SIGINT ? "SIGINT" : signal_number == SIGTERM ? "SIGTERM"
                                                                                                             : "a signal") +
            ": stopped before writing any output" + (note.empty() ? "" : "; " + note)),
      signal(signal_number) {}

namespace interrupt {

void install_handlers() {
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = record_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

int received() { return received_signal; }

}  // namespace interrupt
}  // namespace lpbf
