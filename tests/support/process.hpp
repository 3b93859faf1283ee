#pragma once
// Starting real processes from system tests: spawn with arguments and environment, capture
// stdout/stderr to files, wait with a timeout, stop with SIGTERM.

#include <csignal>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

namespace flatsight::testing {

/// A child process; its stdout and stderr go to files in a temporary directory.
class Process {
 public:
  /// Starts `argv[0]` (a path) with `argv`, adding `env` to the environment.
  Process(const std::vector<std::string>& argv, const std::map<std::string, std::string>& env = {});
  ~Process();  ///< kills the child if it still runs
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  /// Waits up to `timeout_s` for the exit; returns the exit status, or -1 on timeout
  /// (128+N when killed by signal N).
  int wait(double timeout_s);
  /// Sends `sig` (SIGTERM by default).
  void signal(int sig = SIGTERM);
  bool running();
  std::string out() const;  ///< everything written to stdout so far
  std::string err() const;  ///< everything written to stderr so far
  int pid() const { return pid_; }

 private:
  int pid_ = -1;
  int status_ = -1;
  bool exited_ = false;
  std::string out_path_;
  std::string err_path_;
};

/// A DDS domain for this test process, so that parallel tests and a running demo don't mix:
/// 100 + pid % 100.
int test_domain();
/// $FLATSIGHT_BIN_DIR/name.
std::string bin(const std::string& name);
/// A new empty directory under /tmp.
std::string temp_dir(const std::string& prefix);

}  // namespace flatsight::testing
