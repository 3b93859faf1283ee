#pragma once
/// A sample as the bytes Fast DDS puts on the wire (CDR, encapsulation header included), and back.
/// The recorder stores these bytes in MCAP (message encoding "cdr"); playback and the off-line
/// tools decode them with the same type support, so a recorded sample is the sample published.

#include <fastdds/rtps/common/SerializedPayload.h>

#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

namespace flatsight::dds {

/// Serialises `sample` with `PubSubT` into `out`. False if Fast DDS refused (e.g. a bound exceeded).
template <typename PubSubT>
bool to_cdr(const typename PubSubT::type& sample, std::vector<std::uint8_t>& out) {
  PubSubT type;
  auto* data = const_cast<typename PubSubT::type*>(&sample);
  const std::uint32_t size = type.getSerializedSizeProvider(data)();
  eprosima::fastrtps::rtps::SerializedPayload_t payload(size);
  try {
    if (!type.serialize(data, &payload)) return false;
  } catch (...) {
    return false;
  }
  out.assign(payload.data, payload.data + payload.length);
  return true;
}

/// Deserialises CDR `bytes` (encapsulation header first) into `sample` with `PubSubT`. False on
/// bytes that are not a valid sample of that type (too short, bad lengths); never throws.
template <typename PubSubT>
bool from_cdr(std::span<const std::uint8_t> bytes, typename PubSubT::type& sample) {
  if (bytes.size() < 4 || bytes.size() > 0xFFFFFFF0u) return false;
  PubSubT type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<std::uint32_t>(bytes.size()));
  std::memcpy(payload.data, bytes.data(), bytes.size());
  payload.length = static_cast<std::uint32_t>(bytes.size());
  try {
    return type.deserialize(&payload, &sample);
  } catch (...) {
    return false;
  }
}

}  // namespace flatsight::dds
