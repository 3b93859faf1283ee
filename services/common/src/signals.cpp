#include "flatsight/dds/signals.hpp"

#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <stdexcept>

namespace flatsight::dds {

TerminationSignals::TerminationSignals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  // A peer that goes away must not kill us through a broken pipe.
  sigaddset(&set, SIGPIPE);
  if (pthread_sigmask(SIG_BLOCK, &set, nullptr) != 0) throw std::runtime_error("pthread_sigmask");
  sigdelset(&set, SIGPIPE);
  fd_ = signalfd(-1, &set, SFD_CLOEXEC | SFD_NONBLOCK);
  if (fd_ < 0) throw std::runtime_error("signalfd");
}

TerminationSignals::~TerminationSignals() {
  if (fd_ >= 0) close(fd_);
}

bool TerminationSignals::wait_for(std::chrono::milliseconds timeout) {
  if (signal_ != 0) return true;
  pollfd p{fd_, POLLIN, 0};
  if (poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return false;
  signalfd_siginfo info{};
  while (read(fd_, &info, sizeof(info)) == static_cast<ssize_t>(sizeof(info))) {
    // SIGHUP is read and ignored: services reload nothing, and must not die of a closed terminal.
    if (info.ssi_signo == SIGINT || info.ssi_signo == SIGTERM) {
      signal_ = static_cast<int>(info.ssi_signo);
    }
  }
  return signal_ != 0;
}

}  // namespace flatsight::dds
