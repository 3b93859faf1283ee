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

/// Serialises `sample` with `type` straight into `out` (resized to the bytes written; its storage
/// is reused, no payload of its own is allocated and copied out of). False if Fast DDS refused
/// (e.g. a bound exceeded).
template <typename PubSubT>
bool to_cdr(PubSubT& type, const typename PubSubT::type& sample, std::vector<std::uint8_t>& out) {
  auto* data = const_cast<typename PubSubT::type*>(&sample);
  const std::uint32_t size = type.getSerializedSizeProvider(data)();
  if (out.size() < size) out.resize(size);
  eprosima::fastrtps::rtps::SerializedPayload_t payload;
  payload.data = out.data();
  payload.max_size = size;
  bool ok = false;
  try {
    ok = type.serialize(data, &payload);
  } catch (...) {
    ok = false;
  }
  const std::uint32_t length = payload.length;
  payload.data = nullptr;  // out's storage: not the payload's to free
  payload.max_size = 0;
  if (!ok || length > size) return false;
  out.resize(length);
  return true;
}

/// The same with a type support of its own.
template <typename PubSubT>
bool to_cdr(const typename PubSubT::type& sample, std::vector<std::uint8_t>& out) {
  PubSubT type;
  return to_cdr(type, sample, out);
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
