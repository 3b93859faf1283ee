#pragma once
/// The type support used for frames.
///
/// Every member of Frame is bounded (string<64>, sequence<octet, FRAME_MAX_BYTES>), but
/// fastddsgen 2.3 declares every type unbounded, which keeps Fast DDS from using data sharing.
/// This type support says what the IDL says, so that on one host frames travel through data
/// sharing (one copy into shared memory, none through the transport).

#include <flatsight/idl/FramePubSubTypes.h>

namespace flatsight::dds {

class FrameTypeSupport : public idl::FramePubSubType {
 public:
#ifdef TOPIC_DATA_TYPE_API_HAS_IS_BOUNDED
  bool is_bounded() const override { return true; }
#endif
};

}  // namespace flatsight::dds
