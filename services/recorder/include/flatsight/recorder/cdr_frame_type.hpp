#pragma once
/// A type support for flatsight/frames whose samples are the frame's CDR bytes as they travel
/// (encapsulation header included), not a decoded `idl::Frame`: the recorder stores exactly these
/// bytes, so taking them this way costs one copy out of DDS's payload instead of a
/// deserialisation into a Frame and a serialisation back (two passes over every pixel). Same
/// type name, size bound and boundedness as `dds::FrameTypeSupport`, so it matches the frames'
/// writers and readers, through data sharing on one host too.
///
/// One participant registers one type support per type name: in the recorder every frames
/// endpoint (the frame reader, the playback's frame writer) uses this one.

#include <fastdds/rtps/common/SerializedPayload.h>

#include <cstdint>
#include <cstring>
#include <functional>
#include <vector>

#include "flatsight/dds/frame_type.hpp"

namespace flatsight::recorder {

/// A frame as its CDR bytes.
struct CdrFrame {
  std::vector<std::uint8_t> bytes;
};

class CdrFrameType : public dds::FrameTypeSupport {
 public:
  using type = CdrFrame;

  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override {
    const auto& bytes = static_cast<CdrFrame*>(data)->bytes;
    if (bytes.size() < 4 || bytes.size() > payload->max_size) return false;
    std::memcpy(payload->data, bytes.data(), bytes.size());
    payload->length = static_cast<std::uint32_t>(bytes.size());
    payload->encapsulation = bytes[1] == 0 ? CDR_BE : CDR_LE;  // the CDR encapsulation identifier's second byte
    return true;
  }

  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    auto& bytes = static_cast<CdrFrame*>(data)->bytes;
    if (payload->length < 4) return false;
    // Only a buffer shorter than the frame grows (and is zeroed as it grows); a recycled one of a
    // frame's size is written over.
    if (bytes.size() < payload->length) bytes.resize(payload->length);
    std::memcpy(bytes.data(), payload->data, payload->length);
    bytes.resize(payload->length);
    return true;
  }

  std::function<std::uint32_t()> getSerializedSizeProvider(void* data) override {
    const auto* frame = static_cast<CdrFrame*>(data);
    return [frame] { return static_cast<std::uint32_t>(frame->bytes.size()); };
  }

  void* createData() override { return new CdrFrame(); }
  void deleteData(void* data) override { delete static_cast<CdrFrame*>(data); }
};

}  // namespace flatsight::recorder
