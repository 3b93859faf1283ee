#include "render_kernels.hpp"

namespace flatsight::sim::detail {

// Plain branch-free loops in 16-bit arithmetic (every intermediate fits) so that the compiler
// vectorises them; compiled for AVX2 and baseline x86-64 with run-time dispatch.
// Results are identical on every path (integer arithmetic only).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define FLATSIGHT_KERNEL __attribute__((target_clones("avx2", "default")))
#else
#define FLATSIGHT_KERNEL
#endif

FLATSIGHT_KERNEL
void background_u8(std::uint8_t* __restrict out, const std::uint8_t* __restrict ambient,
                   const std::uint8_t* __restrict sigma_q, const std::int8_t* __restrict noise,
                   int n, int black, int gain_q) {
  const auto g = static_cast<std::uint16_t>(gain_q);
  const auto b = static_cast<std::int16_t>(black);
  for (int i = 0; i < n; ++i) {
    const auto a = static_cast<std::int16_t>(static_cast<std::uint16_t>(ambient[i] * g) >> 7);
    const auto z = static_cast<std::int16_t>(static_cast<std::int16_t>(noise[i] * sigma_q[i] + 64) >> 7);
    std::int16_t v = static_cast<std::int16_t>(b + a + z);
    v = v < 0 ? 0 : v;
    v = v > 255 ? 255 : v;
    out[i] = static_cast<std::uint8_t>(v);
  }
}

FLATSIGHT_KERNEL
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

FLATSIGHT_KERNEL
void ambient_u8(std::uint8_t* __restrict out, const std::uint8_t* __restrict ambient, int n,
                int black, int gain_q) {
  const auto g = static_cast<std::uint16_t>(gain_q);
  for (int i = 0; i < n; ++i) {
    std::uint16_t v = static_cast<std::uint16_t>(black + (static_cast<std::uint16_t>(ambient[i] * g) >> 7));
    v = v > 255 ? 255 : v;
    out[i] = static_cast<std::uint8_t>(v);
  }
}

FLATSIGHT_KERNEL
void ambient_u16(std::uint16_t* __restrict out, const std::uint16_t* __restrict ambient, int n,
                 int black, int gain_q, int max_value) {
  for (int i = 0; i < n; ++i) {
    int v = black + ((ambient[i] * gain_q) >> 7);
    v = v > max_value ? max_value : v;
    out[i] = static_cast<std::uint16_t>(v);
  }
}

}  // namespace flatsight::sim::detail
