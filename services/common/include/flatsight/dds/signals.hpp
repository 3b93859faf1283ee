#pragma once
/// SIGINT/SIGTERM through signalfd: no handler runs in signal context; the main loop asks.

#include <chrono>

namespace flatsight::dds {

/// Blocks SIGINT, SIGTERM (and SIGHUP, SIGPIPE) in the calling thread and every thread created
/// after it, and reads them from a signalfd. Construct it first thing in main().
class TerminationSignals {
 public:
  TerminationSignals();
  ~TerminationSignals();
  TerminationSignals(const TerminationSignals&) = delete;
  TerminationSignals& operator=(const TerminationSignals&) = delete;

  /// Waits up to `timeout` for SIGINT or SIGTERM. Returns true once one has arrived (and stays
  /// true afterwards).
  bool wait_for(std::chrono::milliseconds timeout);
  /// True if termination was requested (non-blocking).
  bool requested() { return wait_for(std::chrono::milliseconds(0)); }
  /// The signal that ended it, 0 if none.
  int signal() const { return signal_; }

 private:
  int fd_ = -1;
  int signal_ = 0;
};

}  // namespace flatsight::dds
