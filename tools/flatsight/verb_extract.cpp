// flatsight extract: the laser stripe of still images, as CSV (the library code of the service).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/geometry/laser_lut.hpp"
#include "flatsight/stripe/config.hpp"
#include "flatsight/stripe/extractor.hpp"
#include "flatsight/stripe/overlay.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {

struct ExtractOptions {
  std::string config;
  std::string calibration;
  std::string channel = "gray";
  bool transpose = false;
  std::string overlay;
  bool fit_roll_path = false;
  std::vector<std::string> images;
};

// Reads an image as CV_8UC1/CV_16UC1 in the requested channel; nullopt + message on failure.
std::optional<cv::Mat> load_image(const std::string& path, const std::string& channel, bool transpose,
                                  std::string& error) {
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    error = path + ": cannot read the image (" + e.msg + ")";
    return std::nullopt;
  }
  if (img.empty()) {
    error = path + ": cannot read the image (missing file or unknown format)";
    return std::nullopt;
  }
  if (img.depth() != CV_8U && img.depth() != CV_16U) {
    error = path + ": expected 8- or 16-bit pixels";
    return std::nullopt;
  }
  cv::Mat gray;
  if (img.channels() == 1) {
    if (channel != "gray") {
      error = path + ": --channel " + channel + " needs a colour image, this one is single-channel";
      return std::nullopt;
    }
    gray = img;
  } else if (img.channels() == 3 || img.channels() == 4) {
    if (channel == "gray") {
      cv::cvtColor(img, gray, img.channels() == 3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
    } else {
      const int index = channel == "blue" ? 0 : (channel == "green" ? 1 : 2);  // OpenCV is BGR
      cv::extractChannel(img, gray, index);
    }
  } else {
    error = path + ": expected a grey or colour image, got " + std::to_string(img.channels()) + " channels";
    return std::nullopt;
  }
  if (transpose) {
    cv::Mat t;
    cv::transpose(gray, t);
    gray = t;
  }
  return gray;
}

// The overlay file of one image: OUT itself for one image, OUT_<image>.ext for several; a name
// without an extension gets ".png" (the image writer needs one to choose the format).
std::string overlay_path(const std::string& overlay, const std::string& image, std::size_t count) {
  const std::filesystem::path o(overlay);
  const std::string ext = o.has_extension() ? o.extension().string() : ".png";
  if (count <= 1) return (o.parent_path() / (o.stem().string() + ext)).string();
  const std::string stem = std::filesystem::path(image).stem().string();
  return (o.parent_path() / (o.stem().string() + "_" + stem + ext)).string();
}

int run_extract(const ExtractOptions& o) {
  stripe::ExtractionParams params;
  std::string error;
  if (!o.config.empty() && !stripe::load_extraction_params(o.config, params, &error)) {
    std::fprintf(stderr, "flatsight extract: %s\n", error.c_str());
    return 2;
  }
  if (o.fit_roll_path) {
    std::vector<cv::Mat> frames;
    for (const std::string& path : o.images) {
      auto img = load_image(path, o.channel, o.transpose, error);
      if (!img) {
        std::fprintf(stderr, "flatsight extract: %s\n", error.c_str());
        return 1;
      }
      frames.push_back(*img);
    }
    const stripe::RollPathFit fit = stripe::fit_roll_path(frames, params);
    if (!fit.ok) {
      std::fprintf(stderr, "flatsight extract: roll-path fit failed: %s\n", fit.message.c_str());
      return 1;
    }
    std::printf("%s", stripe::roll_path_to_yaml(fit.roll_path).c_str());
    std::fprintf(stderr, "flatsight extract: roll path from %d columns, rms %.3f px, max %.3f px\n",
                 fit.columns_used, fit.rms_px, fit.max_abs_px);
    return 0;
  }

  std::optional<geometry::LaserPlaneLut> lut;
  if (!o.calibration.empty()) {
    try {
      const geometry::CalibrationData cal = geometry::read_calibration(o.calibration);
      if (!cal.has_laser_plane) {
        std::fprintf(stderr, "flatsight extract: %s: key 'has_laser_plane': the file holds intrinsics only; "
                     "x_mm,z_mm need a laser-plane calibration\n", o.calibration.c_str());
        return 2;
      }
      std::fprintf(stderr, "flatsight extract: building the look-up table of %s\n", o.calibration.c_str());
      lut = geometry::LaserPlaneLut::build(cal.model);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "flatsight extract: %s\n", e.what());
      return 2;
    }
  }

  stripe::StripeExtractor extractor(params);
  stripe::ExtractionResult result;
  std::printf(lut ? "image,column,row,x_mm,z_mm\n" : "image,column,row\n");
  int failures = 0;
  std::size_t index = 0;
  for (const std::string& path : o.images) {
    ++index;
    auto img = load_image(path, o.channel, o.transpose, error);
    if (!img) {
      std::fprintf(stderr, "flatsight extract: %s\n", error.c_str());
      ++failures;
      continue;
    }
    if (lut && (img->cols != lut->width() || img->rows != lut->height())) {
      std::fprintf(stderr, "flatsight extract: %s: image is %dx%d but %s is for %dx%d\n", path.c_str(),
                   img->cols, img->rows, o.calibration.c_str(), lut->width(), lut->height());
      ++failures;
      continue;
    }
    extractor.extract(*img, result);
    if (result.status == stripe::ExtractionStatus::kBadImage ||
        result.status == stripe::ExtractionStatus::kInternalError) {
      std::fprintf(stderr, "flatsight extract: %s: %s\n", path.c_str(), result.message.c_str());
      ++failures;
      continue;
    }
    for (int c = 0; c < result.width; ++c) {
      const stripe::StripePoint& p = result.points[c];
      if (p.state == stripe::PointState::kNone) continue;
      if (lut) {
        const auto q = lut->lookup(c, p.row);
        if (q) {
          std::printf("%s,%d,%.3f,%.3f,%.3f\n", path.c_str(), c, p.row, q->x_mm, q->z_mm);
        } else {
          std::printf("%s,%d,%.3f,,\n", path.c_str(), c, p.row);
        }
      } else {
        std::printf("%s,%d,%.3f\n", path.c_str(), c, p.row);
      }
    }
    const auto& d = result.diagnostics;
    std::fprintf(stderr,
                 "flatsight extract: [%zu/%zu] %s: %s, %d columns (%d measured, %d filled, %d gaps), "
                 "splines %d kept %d removed, residual %.3f px\n",
                 index, o.images.size(), path.c_str(), stripe::to_string(result.status),
                 result.columns_reported(), d.columns_measured, d.columns_filled, d.gaps_filled,
                 d.splines_kept, d.splines_removed, d.residual_rms_px);
    if (!o.overlay.empty()) {
      const std::string out = overlay_path(o.overlay, path, o.images.size());
      bool written = false;
      try {
        written = cv::imwrite(out, stripe::draw_overlay(*img, result));
      } catch (const cv::Exception&) {
        written = false;
      }
      if (!written) {
        std::fprintf(stderr, "flatsight extract: %s: cannot write the overlay\n", out.c_str());
        ++failures;
      }
    }
  }
  std::fflush(stdout);
  return failures == 0 ? 0 : 1;
}

}  // namespace

void add_extract_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand(
      "extract",
      "Extract the laser stripe of images (the extraction service's library code) and print CSV\n"
      "'image,column,row' (and x_mm,z_mm with --calibration): one line per column where the\n"
      "stripe is found, row sub-pixel (pixel centres at integers), in the image as processed.\n"
      "Without a roll-path characterisation in --config the whole image is searched.");
  auto o = std::make_shared<ExtractOptions>();
  verb->add_option("--config", o->config,
                   "YAML file of extraction parameters (keys of ExtractionParams, under 'extraction:' "
                   "or at top level; see docs/extraction.md)")
      ->check(CLI::ExistingFile);
  verb->add_option("--calibration", o->calibration,
                   "calibration.yaml with a laser plane: adds x_mm,z_mm (laser-plane coordinates)")
      ->check(CLI::ExistingFile);
  verb->add_option("--channel", o->channel,
                   "channel of a colour image to use: gray (luminance), red, green or blue")
      ->check(CLI::IsMember({"gray", "red", "green", "blue"}))
      ->capture_default_str();
  verb->add_flag("--transpose", o->transpose,
                 "swap rows and columns before extracting (for a near-vertical stripe)");
  verb->add_option("--overlay", o->overlay,
                   "write a PNG with the points (green; roll path cyan), filled gaps (magenta) and "
                   "search areas (yellow global, blue local); with several images, the image name "
                   "is appended: OUT_<name>.png; a name without extension gets .png");
  verb->add_flag("--fit-roll-path", o->fit_roll_path,
                 "instead of CSV, fit the roll-path quadratic to IMAGEs showing the stripe on the "
                 "empty roll path and print the 'roll_path:' line for the config file");
  verb->add_option("IMAGE", o->images, "images (PNG, TIFF, ...; 8/16-bit, grey or colour)")
      ->required()
      ->check(CLI::ExistingFile);
  verb->callback([o, &exit_code] { exit_code = run_extract(*o); });
}

}  // namespace flatsight::tools
