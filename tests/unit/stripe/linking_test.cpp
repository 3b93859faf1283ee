#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "flatsight/stripe/linking.hpp"

using flatsight::stripe::PeakSpan;
using flatsight::stripe::split_peaks;

TEST_CASE("a smooth curved stripe is one spline", "[stripe][linking]") {
  // A wave of 20 px amplitude over 1000 columns: lines would split it, Akima splines need not.
  std::vector<int> c;
  std::vector<float> r;
  for (int i = 0; i < 1000; ++i) {
    c.push_back(i);
    r.push_back(static_cast<float>(500 + 20 * std::sin(i / 80.0)));
  }
  std::vector<PeakSpan> spans;
  split_peaks(c.data(), r.data(), static_cast<int>(c.size()), 1.0, 16, spans);
  REQUIRE(spans.size() == 1);
  CHECK(spans[0].size() == 1000);
}

TEST_CASE("a step in the peaks is split exactly at the jump", "[stripe][linking]") {
  std::vector<int> c;
  std::vector<float> r;
  for (int i = 0; i < 300; ++i) {
    c.push_back(i * 2);  // gaps between peaks do not matter
    r.push_back(i < 170 ? 100.0F : 130.0F);
  }
  std::vector<PeakSpan> spans;
  split_peaks(c.data(), r.data(), static_cast<int>(c.size()), 1.0, 16, spans);
  // Splits leave at most a few short pieces at the step; the two long sides end/start at 170.
  int longest_left = -1, longest_right = -1;
  for (const PeakSpan& s : spans) {
    CHECK(((s.last < 170) || (s.first >= 170)));  // no span crosses the jump
    if (s.last < 170 && s.size() > 100) longest_left = s.last;
    if (s.first >= 170 && s.size() > 100) longest_right = s.first;
  }
  CHECK(longest_left >= 166);
  CHECK(longest_right <= 173);
}

TEST_CASE("isolated outliers end up in short spans", "[stripe][linking]") {
  std::vector<int> c;
  std::vector<float> r;
  for (int i = 0; i < 400; ++i) {
    c.push_back(i);
    r.push_back((i % 97) == 50 ? 300.0F : 200.0F + 0.05F * i);
  }
  std::vector<PeakSpan> spans;
  split_peaks(c.data(), r.data(), static_cast<int>(c.size()), 1.0, 16, spans);
  for (const PeakSpan& s : spans) {
    bool has_outlier = false;
    for (int k = s.first; k <= s.last; ++k) has_outlier |= (k % 97) == 50;
    if (has_outlier) CHECK(s.size() <= 2);
  }
  // Spans cover every peak once, in order.
  int next = 0;
  for (const PeakSpan& s : spans) {
    CHECK(s.first == next);
    next = s.last + 1;
  }
  CHECK(next == 400);
}
