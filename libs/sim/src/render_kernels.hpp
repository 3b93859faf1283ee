#pragma once
// The per-pixel passes of the emulator, kept apart so that they can be compiled with -O3 (they
// are the only loops over every pixel of a frame).

#include <cstdint>

namespace flatsight::sim::detail {

/// out[i] = clamp(black + (ambient[i] * gain_q >> 7) + round(noise[i] * sigma_q[i] / 128), 0, max)
/// ambient: stray light in DN at gain 1; gain_q: gain * 128 (0..255); sigma_q: noise standard
/// deviation in DN * 8; noise: standard normal * 16 (a window of the precomputed table).
void background_u8(std::uint8_t* out, const std::uint8_t* ambient, const std::uint8_t* sigma_q,
                   const std::int8_t* noise, int n, int black, int gain_q);
void background_u16(std::uint16_t* out, const std::uint16_t* ambient, const std::uint16_t* sigma_q,
                    const std::int8_t* noise, int n, int black, int gain_q, int max_value);
/// The same without noise.
void ambient_u8(std::uint8_t* out, const std::uint8_t* ambient, int n, int black, int gain_q);
void ambient_u16(std::uint16_t* out, const std::uint16_t* ambient, int n, int black, int gain_q,
                 int max_value);

}  // namespace flatsight::sim::detail
