#include "render_kernels.hpp"

namespace flatsight::sim::detail {

// Written as plain branch-free loops over int so that the compiler vectorises them.

void background_u8(std::uint8_t* __restrict out, const std::uint8_t* __restrict ambient,
                   const std::uint8_t* __restrict sigma_q, const std::int8_t* __restrict noise,
                   int n, int black, int gain_q) {
  for (int i = 0; i < n; ++i) {
    int v = black + ((ambient[i] * gain_q) >> 7) + ((noise[i] * sigma_q[i] + 64) >> 7);
    v = v < 0 ? 0 : v;
    v = v > 255 ? 255 : v;
    out[i] = static_cast<std::uint8_t>(v);
  }
}

void background_u16(std::uint16_t* __restrict out, const std::uint16_t* __restrict ambient,
                    const std::uint16_t* __restrict sigma_q, const std::int8_t* __restrict noise,
                    int n, int black, int gain_q, int max_value) {
  for (int i = 0; i < n; ++i) {
    int v = black + ((ambient[i] * gain_q) >> 7) + ((noise[i] * sigma_q[i] + 64) >> 7);
    v = v < 0 ? 0 : v;
    v = v > max_value ? max_value : v;
    out[i] = static_cast<std::uint16_t>(v);
  }
}

void ambient_u8(std::uint8_t* __restrict out, const std::uint8_t* __restrict ambient, int n,
                int black, int gain_q) {
  for (int i = 0; i < n; ++i) {
    int v = black + ((ambient[i] * gain_q) >> 7);
    v = v > 255 ? 255 : v;
    out[i] = static_cast<std::uint8_t>(v);
  }
}

void ambient_u16(std::uint16_t* __restrict out, const std::uint16_t* __restrict ambient, int n,
                 int black, int gain_q, int max_value) {
  for (int i = 0; i < n; ++i) {
    int v = black + ((ambient[i] * gain_q) >> 7);
    v = v > max_value ? max_value : v;
    out[i] = static_cast<std::uint16_t>(v);
  }
}

}  // namespace flatsight::sim::detail
