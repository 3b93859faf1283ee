#pragma once
/// The extraction service's processing of one recorded frame, for the off-line tools: its
/// configuration (services/extraction settings), its frame decoding and the library's
/// FrameProcessor, and its conversion to the StripProfile topic type.

#include <memory>
#include <string>

#include <flatsight/idl/Frame.h>
#include <flatsight/idl/StripProfile.h>

namespace flatsight::tools {

class FrameStage {
 public:
  /// From the extraction service's configuration `config` (empty: the defaults) and the
  /// calibration `calibration` (empty: the configuration's). nullptr with one line per problem in
  /// `error` (naming the file and the key).
  static std::unique_ptr<FrameStage> create(const std::string& config, const std::string& calibration,
                                            std::string* error);
  virtual ~FrameStage() = default;
  /// One frame as the service takes it: decoded, processed, converted. Returns nullptr on
  /// success, else the name of the defect ("wrong_size", "truncated", ..., "rejected").
  virtual const char* process(const idl::Frame& frame, idl::StripProfile& out) = 0;
  virtual std::string calibration() const = 0;
};

}  // namespace flatsight::tools
