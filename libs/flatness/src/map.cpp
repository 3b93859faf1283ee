#include "flatsight/flatness/map.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <ostream>
#include <string_view>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace flatsight::flatness {

namespace {

std::string where(const std::string& path, std::size_t line, std::size_t column) {
  return path + ":" + std::to_string(line) + ":" + std::to_string(column) + ": ";
}

// Splits one CSV line (no quoting: the files are numeric) into fields.
void split(std::string_view line, std::vector<std::string_view>& fields) {
  fields.clear();
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      fields.push_back(line.substr(start));
      return;
    }
    fields.push_back(line.substr(start, comma - start));
    start = comma + 1;
  }
}

std::string_view trim(std::string_view f) {
  while (!f.empty() && (f.front() == ' ' || f.front() == '\t')) f.remove_prefix(1);
  while (!f.empty() && (f.back() == ' ' || f.back() == '\t')) f.remove_suffix(1);
  return f;
}

bool is_missing(std::string_view f) {
  return f.empty() || f == "nan" || f == "NaN" || f == "NAN" || f == "-nan";
}

bool parse_double(std::string_view f, double* v) {
  if (!f.empty() && f.front() == '+') f.remove_prefix(1);
  const auto r = std::from_chars(f.data(), f.data() + f.size(), *v);
  return r.ec == std::errc() && r.ptr == f.data() + f.size() && std::isfinite(*v);
}

template <typename T>
bool parse_int(std::string_view f, T* v) {
  if (!f.empty() && f.front() == '+') f.remove_prefix(1);
  const auto r = std::from_chars(f.data(), f.data() + f.size(), *v);
  return r.ec == std::errc() && r.ptr == f.data() + f.size();
}

bool set_error(std::string* error, std::string text) {
  if (error != nullptr) *error = std::move(text);
  return false;
}

}  // namespace

bool read_heights_csv(const std::string& path, HeightsTable& out, std::string* error) {
  std::ifstream in(path);
  if (!in) return set_error(error, path + ": cannot open for reading");
  out = HeightsTable{};
  std::string line;
  std::vector<std::string_view> fields;
  std::size_t line_no = 0;
  if (!std::getline(in, line)) return set_error(error, where(path, 1, 1) + "empty file, expected header stamp_ns,speed_mps,h_0,...");
  ++line_no;
  split(line, fields);
  if (fields.size() < 3 || trim(fields[0]) != "stamp_ns" || trim(fields[1]) != "speed_mps")
    return set_error(error, where(path, 1, 1) + "expected header stamp_ns,speed_mps,h_0,h_1,...");
  for (std::size_t c = 2; c < fields.size(); ++c) {
    if (trim(fields[c]) != "h_" + std::to_string(c - 2))
      return set_error(error, where(path, 1, c + 1) + "expected column name h_" + std::to_string(c - 2) +
                                  ", found '" + std::string(fields[c]) + "'");
  }
  const std::size_t n = fields.size() - 2;
  if (n > 1024) return set_error(error, where(path, 1, 1027) + "more than 1024 fibres");
  out.fibre_count = static_cast<int>(n);
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    split(line, fields);
    if (fields.size() != n + 2)
      return set_error(error, where(path, line_no, std::min(fields.size(), n + 2) + 1) + "expected " +
                                  std::to_string(n + 2) + " fields, found " + std::to_string(fields.size()));
    HeightsRow row;
    if (!parse_int(trim(fields[0]), &row.stamp_ns))
      return set_error(error, where(path, line_no, 1) + "stamp_ns: expected an integer (ns), found '" +
                                  std::string(fields[0]) + "'");
    const std::string_view sp = trim(fields[1]);
    if (is_missing(sp)) {
      row.speed_mps = std::numeric_limits<double>::quiet_NaN();
    } else if (!parse_double(sp, &row.speed_mps)) {
      return set_error(error, where(path, line_no, 2) + "speed_mps: expected a number (m/s), found '" +
                                  std::string(fields[1]) + "'");
    }
    row.heights_mm.assign(n, 0.0);
    row.valid.assign(n, 0);
    for (std::size_t j = 0; j < n; ++j) {
      const std::string_view hf = trim(fields[j + 2]);
      if (is_missing(hf)) continue;
      double h = 0.0;
      if (!parse_double(hf, &h))
        return set_error(error, where(path, line_no, j + 3) + "h_" + std::to_string(j) +
                                    ": expected a number (mm), found '" + std::string(fields[j + 2]) + "'");
      row.heights_mm[j] = h;
      row.valid[j] = 1;
    }
    out.rows.push_back(std::move(row));
  }
  if (in.bad()) return set_error(error, path + ": read error");
  return true;
}

void write_profiles_csv_header(std::ostream& os) {
  os << "interval,start_m,end_m,fibre,iunits,steepness_pct\n";
}

void write_profiles_csv_rows(std::ostream& os, const FlatnessProfile& p) {
  char buf[160];
  for (std::size_t j = 0; j < p.iunits.size(); ++j) {
    int len;
    if (j < p.fibre_valid.size() && p.fibre_valid[j] != 0) {
      len = std::snprintf(buf, sizeof buf, "%u,%.9g,%.9g,%zu,%.9g,%.9g\n", p.interval, p.start_m, p.end_m, j,
                          p.iunits[j], p.steepness_pct[j]);
    } else {
      len = std::snprintf(buf, sizeof buf, "%u,%.9g,%.9g,%zu,,\n", p.interval, p.start_m, p.end_m, j);
    }
    os.write(buf, len);
  }
}

bool append_to_map(const FlatnessProfile& p, FlatnessMap& map) {
  const int n = static_cast<int>(p.iunits.size());
  if (map.rows() == 0 && map.fibre_count == 0) {
    map.fibre_count = n;
    if (map.strip_id.empty()) map.strip_id = p.strip_id;
  }
  if (n != map.fibre_count || n == 0) return false;
  map.interval.push_back(p.interval);
  map.start_m.push_back(p.start_m);
  map.end_m.push_back(p.end_m);
  for (int j = 0; j < n; ++j) {
    const bool ok = static_cast<std::size_t>(j) < p.fibre_valid.size() && p.fibre_valid[static_cast<std::size_t>(j)] != 0;
    map.iunits.push_back(ok ? p.iunits[static_cast<std::size_t>(j)] : 0.0);
    map.valid.push_back(ok ? 1 : 0);
  }
  return true;
}

bool read_profiles_csv(const std::string& path, FlatnessMap& out, std::string* error) {
  std::ifstream in(path);
  if (!in) return set_error(error, path + ": cannot open for reading");
  out = FlatnessMap{};
  std::string line;
  std::vector<std::string_view> fields;
  if (!std::getline(in, line)) return set_error(error, where(path, 1, 1) + "empty file");
  split(line, fields);
  static const char* kNames[] = {"interval", "start_m", "end_m", "fibre", "iunits", "steepness_pct"};
  if (fields.size() != 6) return set_error(error, where(path, 1, 1) + "expected header interval,start_m,end_m,fibre,iunits,steepness_pct");
  for (std::size_t c = 0; c < 6; ++c)
    if (trim(fields[c]) != kNames[c])
      return set_error(error, where(path, 1, c + 1) + "expected column name " + kNames[c]);
  std::size_t line_no = 1;
  bool in_row = false;
  std::uint32_t cur = 0;
  int next_fibre = 0;
  int n = -1;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    split(line, fields);
    if (fields.size() != 6)
      return set_error(error, where(path, line_no, std::min<std::size_t>(fields.size(), 6) + 1) +
                                  "expected 6 fields, found " + std::to_string(fields.size()));
    std::uint32_t interval = 0;
    int fibre = 0;
    double start = 0.0, end = 0.0, iu = 0.0;
    if (!parse_int(trim(fields[0]), &interval))
      return set_error(error, where(path, line_no, 1) + "interval: expected an integer, found '" + std::string(fields[0]) + "'");
    if (!parse_double(trim(fields[1]), &start))
      return set_error(error, where(path, line_no, 2) + "start_m: expected a number, found '" + std::string(fields[1]) + "'");
    if (!parse_double(trim(fields[2]), &end))
      return set_error(error, where(path, line_no, 3) + "end_m: expected a number, found '" + std::string(fields[2]) + "'");
    if (!parse_int(trim(fields[3]), &fibre))
      return set_error(error, where(path, line_no, 4) + "fibre: expected an integer, found '" + std::string(fields[3]) + "'");
    const std::string_view iuf = trim(fields[4]);
    const bool ok = !is_missing(iuf);
    if (ok && !parse_double(iuf, &iu))
      return set_error(error, where(path, line_no, 5) + "iunits: expected a number or empty, found '" + std::string(fields[4]) + "'");
    if (!in_row || interval != cur) {
      if (in_row) {
        if (n < 0) n = next_fibre;
        if (next_fibre != n)
          return set_error(error, where(path, line_no - 1, 4) + "interval " + std::to_string(cur) + " has " +
                                      std::to_string(next_fibre) + " fibres, expected " + std::to_string(n));
      }
      in_row = true;
      cur = interval;
      next_fibre = 0;
      out.interval.push_back(interval);
      out.start_m.push_back(start);
      out.end_m.push_back(end);
    }
    if (fibre != next_fibre)
      return set_error(error, where(path, line_no, 4) + "fibre: expected " + std::to_string(next_fibre) +
                                  ", found " + std::to_string(fibre));
    if (n >= 0 && fibre >= n)
      return set_error(error, where(path, line_no, 4) + "fibre: more than " + std::to_string(n) + " fibres");
    out.iunits.push_back(ok ? iu : 0.0);
    out.valid.push_back(ok ? 1 : 0);
    ++next_fibre;
  }
  if (!in_row) return set_error(error, where(path, line_no, 1) + "no profiles");
  if (n < 0) n = next_fibre;
  if (next_fibre != n)
    return set_error(error, where(path, line_no, 4) + "interval " + std::to_string(cur) + " has " +
                                std::to_string(next_fibre) + " fibres, expected " + std::to_string(n));
  out.fibre_count = n;
  return true;
}

bool MapRenderParams::validate(std::string* error) const {
  if (!(width_mm > 0.0) || !std::isfinite(width_mm)) return set_error(error, "width_mm: expected a finite value > 0");
  if (plot_width_px < 100 || plot_width_px > 8000 || plot_height_px < 100 || plot_height_px > 8000)
    return set_error(error, "plot_width_px/plot_height_px: expected 100..8000");
  if (!(limit_iu >= 0.0) || !std::isfinite(limit_iu)) return set_error(error, "limit_iu: expected a finite value >= 0");
  return true;
}

namespace {

// 1, 1.5, 2, 2.5, 3, 4, 5, 6, 7.5 x 10^k at or above v.
double nice_ceil(double v) {
  if (!(v > 0.0)) return 1.0;
  const double e = std::pow(10.0, std::floor(std::log10(v)));
  for (double m : {1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.5, 10.0})
    if (m * e >= v * (1.0 - 1e-12)) return m * e;
  return 10.0 * e;
}

double nice_step(double range, int target) {
  const double raw = range / std::max(1, target);
  const double e = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * e >= raw) return m * e;
  return 10.0 * e;
}

// Blue (negative) - white (0) - red (positive); t in [-1, 1]. BGR.
cv::Vec3b diverging(double t) {
  t = std::clamp(t, -1.0, 1.0);
  const double a = std::fabs(t);
  if (t >= 0.0) {
    // white -> red -> dark red
    const double r = a < 0.75 ? 255.0 : 255.0 - (a - 0.75) / 0.25 * 105.0;
    const double g = a < 0.75 ? 255.0 * (1.0 - a / 0.75) : 0.0;
    return cv::Vec3b(static_cast<uchar>(g), static_cast<uchar>(g), static_cast<uchar>(r));
  }
  const double b = a < 0.75 ? 255.0 : 255.0 - (a - 0.75) / 0.25 * 105.0;
  const double g = a < 0.75 ? 255.0 * (1.0 - a / 0.75) : 0.0;
  return cv::Vec3b(static_cast<uchar>(b), static_cast<uchar>(g), static_cast<uchar>(g));
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", std::fabs(v) < 1e-12 ? 0.0 : v);
  return buf;
}

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.45, int align = 0) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base);
  if (align == 1) at.x -= sz.width / 2;  // centred
  if (align == 2) at.x -= sz.width;      // right-aligned
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
}

/// The colour scale of a map: the valid values' range, and the limit the colours reach.
struct ColourScale {
  double lo = 0.0, hi = 0.0;
  bool signed_scale = false;  ///< blue - white - red from -limit to limit; else white - red from 0
  double limit = 0.0, cmin = 0.0;
  bool clipped = false;       ///< values beyond the limit (they show the end colour)
  cv::Vec3b colour(double v) const { return signed_scale ? diverging(v / limit) : diverging((v - cmin) / limit); }
};

ColourScale colour_scale(const FlatnessMap& map, const MapRenderParams& params) {
  ColourScale sc;
  for (std::size_t k = 0; k < map.iunits.size(); ++k) {
    if (map.valid[k] == 0) continue;
    sc.lo = std::min(sc.lo, map.iunits[k]);
    sc.hi = std::max(sc.hi, map.iunits[k]);
  }
  sc.signed_scale = sc.lo < 0.0;
  // Automatic scale: the 99th percentile of |I|, so that a few false points do not wash out the
  // map; cells beyond it show the end colour, and the title says the scale is clipped.
  std::vector<double> magnitudes;
  magnitudes.reserve(map.iunits.size());
  for (std::size_t k = 0; k < map.iunits.size(); ++k) {
    if (map.valid[k] != 0) magnitudes.push_back(std::fabs(map.iunits[k]));
  }
  double p99 = 0.0;
  if (!magnitudes.empty()) {
    auto nth = magnitudes.begin() + static_cast<std::ptrdiff_t>((magnitudes.size() - 1) * 99 / 100);
    std::nth_element(magnitudes.begin(), nth, magnitudes.end());
    p99 = *nth;
  }
  const double largest = std::max(std::fabs(sc.lo), std::fabs(sc.hi));
  sc.limit = params.limit_iu > 0.0 ? params.limit_iu : nice_ceil(std::max(p99, 1e-3));
  sc.clipped = largest > sc.limit;
  sc.cmin = sc.signed_scale ? -sc.limit : 0.0;
  return sc;
}

/// Where the plot sits in the image (margins left, right, top, bottom) and its length axis (m).
struct MapLayout {
  int pw = 0, ph = 0;
  int ml = 80, mr = 130, mt = 50, mb = 60;
  double y0 = 0.0, y1 = 0.0;
};

/// The cells: each pixel row shows the profile whose interval centre is nearest (overlapping
/// intervals tile without gaps); invalid fibres grey.
void draw_cells(cv::Mat& img, const FlatnessMap& map, const ColourScale& sc, const MapLayout& l) {
  const std::size_t rows = map.rows();
  const int n = map.fibre_count;
  std::vector<double> centre(rows);
  for (std::size_t r = 0; r < rows; ++r) centre[r] = 0.5 * (map.start_m[r] + map.end_m[r]);
  std::vector<std::size_t> order(rows);
  for (std::size_t r = 0; r < rows; ++r) order[r] = r;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return centre[a] < centre[b]; });
  std::size_t k = 0;
  for (int py = 0; py < l.ph; ++py) {
    const double y = l.y0 + (py + 0.5) / l.ph * (l.y1 - l.y0);
    while (k + 1 < rows && std::fabs(centre[order[k + 1]] - y) <= std::fabs(centre[order[k]] - y)) ++k;
    const std::size_t r = order[k];
    cv::Vec3b* dst = img.ptr<cv::Vec3b>(l.mt + py) + l.ml;
    for (int px = 0; px < l.pw; ++px) {
      const int j = std::min(n - 1, static_cast<int>((px + 0.5) / l.pw * n));
      const std::size_t idx = r * static_cast<std::size_t>(n) + static_cast<std::size_t>(j);
      dst[px] = map.valid[idx] == 0 ? cv::Vec3b(160, 160, 160) : sc.colour(map.iunits[idx]);
    }
  }
  cv::rectangle(img, cv::Rect(l.ml - 1, l.mt - 1, l.pw + 2, l.ph + 2), cv::Scalar(0, 0, 0), 1);
}

/// Axes: width (mm from the left edge) along x, length (m from the head) down y.
void draw_axes(cv::Mat& img, const MapLayout& l, double width_mm) {
  const double xstep = nice_step(width_mm, 8);
  for (double x = 0.0; x <= width_mm + 1e-9; x += xstep) {
    const int px = l.ml + static_cast<int>(std::lround(x / width_mm * l.pw));
    cv::line(img, cv::Point(px, l.mt + l.ph), cv::Point(px, l.mt + l.ph + 5), cv::Scalar(0, 0, 0));
    text(img, fmt(x), cv::Point(px, l.mt + l.ph + 20), 0.45, 1);
  }
  text(img, "width (mm from left edge)", cv::Point(l.ml + l.pw / 2, l.mt + l.ph + 45), 0.5, 1);
  const double ystep = nice_step(l.y1 - l.y0, 10);
  for (double y = std::ceil(l.y0 / ystep) * ystep; y <= l.y1 + 1e-9; y += ystep) {
    const int py = l.mt + static_cast<int>(std::lround((y - l.y0) / (l.y1 - l.y0) * l.ph));
    cv::line(img, cv::Point(l.ml - 5, py), cv::Point(l.ml, py), cv::Scalar(0, 0, 0));
    text(img, fmt(y), cv::Point(l.ml - 8, py + 5), 0.45, 2);
  }
  cv::Mat ylabel(24, 220, CV_8UC3, cv::Scalar(255, 255, 255));
  text(ylabel, "length (m from head)", cv::Point(110, 17), 0.5, 1);
  cv::Mat yl_rot;
  cv::rotate(ylabel, yl_rot, cv::ROTATE_90_COUNTERCLOCKWISE);
  const int yl_top = std::max(0, l.mt + l.ph / 2 - yl_rot.rows / 2);
  if (yl_top + yl_rot.rows <= img.rows) yl_rot.copyTo(img(cv::Rect(4, yl_top, yl_rot.cols, yl_rot.rows)));
}

/// The colour bar in I-units, right of the plot.
void draw_colour_bar(cv::Mat& img, const MapLayout& l, const ColourScale& sc) {
  const int bx = l.ml + l.pw + 30, bw = 22;
  for (int py = 0; py < l.ph; ++py) {
    const double v = sc.limit - (py + 0.5) / l.ph * (sc.limit - sc.cmin);
    const cv::Vec3b c = sc.colour(v);
    cv::line(img, cv::Point(bx, l.mt + py), cv::Point(bx + bw - 1, l.mt + py), cv::Scalar(c[0], c[1], c[2]));
  }
  cv::rectangle(img, cv::Rect(bx - 1, l.mt - 1, bw + 2, l.ph + 2), cv::Scalar(0, 0, 0), 1);
  const double cstep = nice_step(sc.limit - sc.cmin, 8);
  for (double v = sc.cmin; v <= sc.limit + 1e-9; v += cstep) {
    const int py = l.mt + static_cast<int>(std::lround((sc.limit - v) / (sc.limit - sc.cmin) * l.ph));
    cv::line(img, cv::Point(bx + bw, py), cv::Point(bx + bw + 4, py), cv::Scalar(0, 0, 0));
    text(img, fmt(v), cv::Point(bx + bw + 7, py + 5), 0.45);
  }
  text(img, "I-units", cv::Point(bx + bw / 2, l.mt - 10), 0.5, 1);
}

}  // namespace

bool render_map_png(const FlatnessMap& map, const MapRenderParams& params, const std::string& path,
                    std::string* error) {
  std::string perr;
  if (!params.validate(&perr)) return set_error(error, "map rendering: " + perr);
  const std::size_t rows = map.rows();
  const int n = map.fibre_count;
  if (rows == 0 || n <= 0 || map.iunits.size() != rows * static_cast<std::size_t>(n))
    return set_error(error, path + ": the map is empty");
  try {
    const ColourScale sc = colour_scale(map, params);
    // Length axis: from the first start to the last end.
    MapLayout l;
    l.pw = params.plot_width_px;
    l.ph = params.plot_height_px;
    l.y0 = map.start_m[0];
    l.y1 = map.end_m[0];
    for (std::size_t r = 0; r < rows; ++r) {
      l.y0 = std::min(l.y0, map.start_m[r]);
      l.y1 = std::max(l.y1, map.end_m[r]);
    }
    if (!(l.y1 > l.y0)) l.y1 = l.y0 + 1.0;
    cv::Mat img(l.mt + l.ph + l.mb, l.ml + l.pw + l.mr, CV_8UC3, cv::Scalar(255, 255, 255));
    draw_cells(img, map, sc, l);
    draw_axes(img, l, params.width_mm);
    draw_colour_bar(img, l, sc);
    const std::string title = "Strip " + (map.strip_id.empty() ? std::string("(no id)") : map.strip_id) +
                              ": flatness map, " + std::to_string(rows) + " profiles, " + std::to_string(n) +
                              " fibres, max " + fmt(std::round(sc.hi * 10.0) / 10.0) + " I-units" +
                              (sc.clipped ? " (colour scale clipped)" : "");
    text(img, title, cv::Point(l.ml, 30), 0.6);
    if (!cv::imwrite(path, img)) return set_error(error, path + ": cannot write the PNG");
  } catch (const cv::Exception& e) {
    return set_error(error, path + ": OpenCV: " + e.what());
  }
  return true;
}

}  // namespace flatsight::flatness
