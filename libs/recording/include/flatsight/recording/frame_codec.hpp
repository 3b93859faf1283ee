#pragma once
/// Lossless encoding of recorded frames' pixels as zlib streams (RFC 1950, `FrameEncoding ZLIB`).
///
/// The encoder is ISA-L's igzip (level 1 by default): bench_frame_codec measured it three to seven
/// times as fast as zlib level 1 at the same ratio (docs/recording.md). Its output is a plain zlib
/// stream: zlib's inflate gives back the bytes bit for bit. The decoder is ISA-L's inflate, which
/// reads the same streams as zlib's (adler32 checked) in about half the time.
/// Thread-safe: every call uses its own (thread-local) state.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace flatsight::recording {

/// Encodes `raw` as one zlib stream into `out` (resized to the stream's length). `level` is
/// ISA-L's, 0..3 (1: the recorder's). Returns false (out cleared) if the encoder failed, which
/// the caller treats as "store the frame RAW".
bool encode_zlib(std::span<const std::uint8_t> raw, std::vector<std::uint8_t>& out, int level = 1);

/// The bytes encode_zlib's stream of `raw_size` bytes can take at most (stored blocks, header and
/// trailer included).
std::size_t zlib_bound(std::size_t raw_size);

/// The same stream written into `out` (at least zlib_bound(raw.size()) bytes, e.g. a buffer kept
/// from frame to frame: nothing is allocated or zeroed per frame). Returns its length, or 0 if
/// the encoder failed, `level` is out of 0..3 or `out` is too small.
std::size_t encode_zlib(std::span<const std::uint8_t> raw, std::span<std::uint8_t> out, int level = 1);

/// Inflates the zlib stream `encoded`, which must give exactly `expected_size` bytes, into `out`
/// (resized to `expected_size`). Returns false with a one-line reason in *error (if given) when the
/// stream is damaged, ends early, or gives more or fewer bytes than expected.
bool decode_zlib(std::span<const std::uint8_t> encoded, std::size_t expected_size,
                 std::vector<std::uint8_t>& out, std::string* error = nullptr);

}  // namespace flatsight::recording
