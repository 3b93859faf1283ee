// libFuzzer target for what a recording file can make the off-line tools do: McapReader opening
// and validating the bytes (every record, length, CRC, definition and the summary), reading every
// valid message again chunk by chunk, and `flatsight recording check`'s decoding of each frame
// (CDR Frame sample, zlib pixels inflated to the declared size): summarize_recording() in
// tools/flatsight/recording_file.cpp. Then recover() rewrites the file, and the target aborts
// unless the rewritten file reads whole with every message kept: recover()'s promise.
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "flatsight/recording/recover.hpp"
#include "recording_file.hpp"

namespace {

// A memory file and its path (/proc/self/fd/N), opened once and rewritten for each input.
struct MemFile {
  int fd = -1;
  std::string path;
  explicit MemFile(const char* name) {
    fd = ::memfd_create(name, 0);
    if (fd < 0) std::abort();
    path = "/proc/self/fd/" + std::to_string(fd);
  }
  void write_all(const std::uint8_t* data, std::size_t size) const {
    if (::ftruncate(fd, 0) != 0) std::abort();
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = ::pwrite(fd, data + done, size - done, static_cast<off_t>(done));
      if (n <= 0) std::abort();
      done += static_cast<std::size_t>(n);
    }
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const MemFile in("mcap_in");
  static const MemFile out("mcap_out");
  in.write_all(data, size);
  const flatsight::tools::RecordingSummary s = flatsight::tools::summarize_recording(in.path, true);
  if (s.status.ok() && !s.complete) std::abort();          // whole means closed with a Footer
  if (!s.status.ok() && s.status.message.empty()) std::abort();  // every failure says why
  const flatsight::recording::RecoverResult r = flatsight::recording::recover(in.path, out.path);
  if (r.status.ok()) {
    const flatsight::tools::RecordingSummary again = flatsight::tools::summarize_recording(out.path, false);
    if (!again.status.ok()) {
      std::fprintf(stderr, "recovered file does not read whole: %s\n", again.status.message.c_str());
      std::abort();
    }
    if (again.messages != r.messages_kept) std::abort();
  }
  return 0;
}
