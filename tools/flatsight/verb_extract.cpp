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

#include <flatsight/idl/FramePubSubTypes.h>

#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/topics.hpp"
#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/recording/frame_codec.hpp"
#include "flatsight/recording/mcap_reader.hpp"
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
  std::string recording;
  std::string frames;  // FIRST:END, positions of frames in the recording (END excluded)
};

// One image to extract: its name (a path, or "<recording>#<seq>") and the image once loaded.
struct Input {
  std::string name;
  std::optional<cv::Mat> image;
  std::uint64_t seq = 0;
  bool rows_of_interest = false;  ///< a recorded frame of only some rows (row_offset, fewer rows)
};

// Frames FIRST..END-1 (positions from 0 among the recording's frames) decoded as the extraction
// service decodes them (RAW or the zlib stream inflated), as 8- or 16-bit images.
bool load_recorded_frames(const std::string& file, const std::string& range, std::vector<Input>& out,
                          std::string& error) {
  std::uint64_t first = 0, end = 0;
  {
    const auto colon = range.find(':');
    try {
      if (colon == std::string::npos) throw std::invalid_argument("no colon");
      std::size_t used = 0;
      first = std::stoull(range.substr(0, colon), &used);
      if (used != colon) throw std::invalid_argument("first");
      end = std::stoull(range.substr(colon + 1), &used);
      if (used != range.size() - colon - 1) throw std::invalid_argument("end");
    } catch (const std::exception&) {
      error = "--frames " + range + ": expected FIRST:END (frame positions, END excluded), e.g. 100:120";
      return false;
    }
    if (end <= first) {
      error = "--frames " + range + ": END must be above FIRST";
      return false;
    }
  }
  recording::McapReader reader;
  const recording::McapStatus st = reader.open(file);
  if (!reader.has_header()) {
    error = st.message;
    return false;
  }
  if (!st.ok()) std::fprintf(stderr, "flatsight extract: WARNING: %s: reading the frames before the damage\n", st.message.c_str());
  std::uint16_t frames_channel = 0;
  for (const auto& [id, c] : reader.channels()) {
    if (c.topic == dds::kFramesTopic && c.message_encoding == "cdr") frames_channel = id;
  }
  if (frames_channel == 0) {
    error = file + ": no " + std::string(dds::kFramesTopic) + " channel";
    return false;
  }
  std::uint64_t position = 0;
  idl::Frame frame;
  std::vector<std::uint8_t> pixels;
  const recording::McapStatus reread = reader.for_each_message([&](const recording::McapMessageView& m) {
    if (m.channel_id != frames_channel) return;
    const std::uint64_t at = position++;
    if (at < first || at >= end) return;
    Input in;
    in.name = file + "#" + std::to_string(at);
    if (!dds::from_cdr<idl::FramePubSubType>(m.data, frame)) {
      std::fprintf(stderr, "flatsight extract: %s: not a CDR Frame sample\n", in.name.c_str());
      out.push_back(std::move(in));
      return;
    }
    in.seq = frame.seq();
    in.name = file + "#" + std::to_string(frame.seq());
    const int bpp = frame.pixel_format() == idl::PixelFormat::MONO16 ? 2 : 1;
    const std::size_t size = static_cast<std::size_t>(frame.step()) * frame.height();
    std::string why;
    if (frame.step() < frame.width() * static_cast<std::uint32_t>(bpp) || frame.width() == 0 || frame.height() == 0) {
      why = "bad frame geometry";
    } else if (frame.encoding() == idl::FrameEncoding::ZLIB) {
      if (!recording::decode_zlib(frame.pixels(), size, pixels, &why)) why = "zlib pixels: " + why;
    } else if (frame.pixels().size() != size) {
      why = "RAW pixels of " + std::to_string(frame.pixels().size()) + " bytes, expected " + std::to_string(size);
    } else {
      pixels.assign(frame.pixels().begin(), frame.pixels().end());
    }
    if (!why.empty()) {
      std::fprintf(stderr, "flatsight extract: %s: %s\n", in.name.c_str(), why.c_str());
    } else {
      const int type = bpp == 2 ? CV_16UC1 : CV_8UC1;
      cv::Mat wrapped(static_cast<int>(frame.height()), static_cast<int>(frame.width()), type, pixels.data(),
                      frame.step());
      if (frame.row_offset() == 0) {
        in.image = wrapped.clone();
      } else {
        // Rows of interest (frames.roi_top): placed at their sensor rows, the rows above them
        // black, so that the stripe's rows are those of a full frame (and of the calibration).
        const int top = static_cast<int>(frame.row_offset());
        in.image = cv::Mat::zeros(top + wrapped.rows, wrapped.cols, type);
        wrapped.copyTo(in.image->rowRange(top, top + wrapped.rows));
        in.rows_of_interest = true;
      }
    }
    out.push_back(std::move(in));
  });
  if (!reread.ok()) {
    error = reread.message;
    return false;
  }
  if (out.empty()) {
    error = file + ": no frame in " + range + " (the recording has " + std::to_string(position) + " frames)";
    return false;
  }
  return true;
}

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

  std::vector<Input> inputs;
  if (!o.recording.empty()) {
    if (!load_recorded_frames(o.recording, o.frames, inputs, error)) {
      std::fprintf(stderr, "flatsight extract: %s\n", error.c_str());
      return 2;
    }
    if (!o.overlay.empty()) {
      std::error_code ec;
      std::filesystem::create_directories(o.overlay, ec);
      if (ec) {
        std::fprintf(stderr, "flatsight extract: %s: cannot create the directory (%s)\n", o.overlay.c_str(),
                     ec.message().c_str());
        return 2;
      }
    }
  } else {
    for (const std::string& path : o.images) inputs.push_back({path, std::nullopt, 0});
  }
  const std::size_t count = inputs.size();

  stripe::StripeExtractor extractor(params);
  stripe::ExtractionResult result;
  std::printf(lut ? "image,column,row,x_mm,z_mm\n" : "image,column,row\n");
  int failures = 0;
  std::size_t index = 0;
  for (Input& input : inputs) {
    ++index;
    const std::string& path = input.name;
    auto img = o.recording.empty() ? load_image(path, o.channel, o.transpose, error) : std::move(input.image);
    if (!img) {
      if (o.recording.empty()) std::fprintf(stderr, "flatsight extract: %s\n", error.c_str());
      ++failures;
      continue;
    }
    if (lut && input.rows_of_interest && img->cols == lut->width() && img->rows < lut->height()) {
      // The rows below a region of interest are black too: the image is the calibrated sensor's.
      cv::Mat full = cv::Mat::zeros(lut->height(), lut->width(), img->type());
      img->copyTo(full.rowRange(0, img->rows));
      img = std::move(full);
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
                 index, count, path.c_str(), stripe::to_string(result.status),
                 result.columns_reported(), d.columns_measured, d.columns_filled, d.gaps_filled,
                 d.splines_kept, d.splines_removed, d.residual_rms_px);
    if (!o.overlay.empty()) {
      char name[48];
      std::snprintf(name, sizeof(name), "frame_%06llu.png", static_cast<unsigned long long>(input.seq));
      const std::string out = o.recording.empty() ? overlay_path(o.overlay, path, count)
                                                  : (std::filesystem::path(o.overlay) / name).string();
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
  auto* images = verb->add_option("IMAGE", o->images, "images (PNG, TIFF, ...; 8/16-bit, grey or colour)")
                     ->check(CLI::ExistingFile);
  auto* recording = verb->add_option(
      "--recording", o->recording,
      "instead of IMAGEs: frames of this recording (MCAP), as the extraction service decodes them; with\n"
      "--overlay DIR, one DIR/frame_<seq>.png per frame");
  recording->excludes(images)->check(CLI::ExistingFile);
  auto* frames = verb->add_option("--frames", o->frames,
                                  "with --recording: FIRST:END, the frames at positions FIRST to END-1 (from 0)");
  frames->needs(recording);
  recording->needs(frames);
  verb->callback([o, &exit_code] {
    if (o->images.empty() && o->recording.empty()) {
      std::fprintf(stderr, "flatsight extract: give IMAGEs or --recording FILE --frames FIRST:END\n");
      exit_code = 2;
      return;
    }
    if (!o->recording.empty() && o->fit_roll_path) {
      std::fprintf(stderr, "flatsight extract: --fit-roll-path takes IMAGEs, not --recording\n");
      exit_code = 2;
      return;
    }
    exit_code = run_extract(*o);
  });
}

}  // namespace flatsight::tools
