// A GigE Vision camera on loopback that shows the emulated strip: Aravis' own fake GigE Vision
// device (the one arv-fake-gv-camera-0.8 runs), its test pattern replaced by the strip emulator's
// image of the instant each frame is filled. The fault tests kill it and start it again, as a
// camera unplugged and plugged back; with the emulator's time 0 read from the acquisition's
// emulator.clock_file, the strip it shows goes on where it would be by then.
#include <arv.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <thread>

#include <opencv2/core.hpp>

#include "flatsight/common/clock.hpp"
#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/scenario.hpp"

namespace {

struct Scene {
  std::unique_ptr<flatsight::sim::StripEmulator> emulator;
  std::int64_t t0_ns = 0;
  int width = 0, height = 0;
  size_t payload = 0;
  cv::Mat image;
  flatsight::sim::FrameTruth truth;
};

void fill(ArvBuffer* buffer, void* data, guint32, guint32, ArvPixelFormat) {
  auto* scene = static_cast<Scene*>(data);
  const double t = 1e-9 * static_cast<double>(flatsight::common::monotonic_ns() - scene->t0_ns);
  scene->emulator->render_into(t, scene->image, scene->truth);
  size_t size = 0;
  auto* out = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
  // The size set in the device's registers at start (the buffer's own image fields are written
  // by the fake device after the fill).
  const int w = scene->width;
  const int h = scene->height;
  if (getenv("STRIP_GV_CAMERA_DEBUG") != nullptr) {
    std::fprintf(stderr, "fill t=%.3f %dx%d type %d, buffer %zu bytes at %p\n", t, scene->image.cols, scene->image.rows,
                 scene->image.type(), size, static_cast<void*>(out));
  }
  // The buffer is the device's payload (its size field is written after the fill).
  if (out == nullptr || scene->payload < static_cast<size_t>(w) * static_cast<size_t>(h)) return;
  std::memset(out, 0, static_cast<size_t>(w) * static_cast<size_t>(h));
  for (int y = 0; y < h && y < scene->image.rows; ++y) {
    std::memcpy(out + static_cast<size_t>(y) * static_cast<size_t>(w), scene->image.ptr<std::uint8_t>(y),
                static_cast<size_t>(std::min(w, scene->image.cols)));
  }
}

volatile std::sig_atomic_t stop = 0;
void on_signal(int) { stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  const bool help = argc == 2 && std::string(argv[1]) == "--help";
  if (argc != 3 || help) {
    std::fprintf(stderr,
                 "usage: strip_gv_camera SCENARIO.yaml CLOCK_FILE\n"
                 "A fake GigE Vision camera on 127.0.0.1 (Aravis' fake device) whose frames are the strip\n"
                 "emulator's 8-bit images of SCENARIO at the time since the CLOCK_MONOTONIC ns in CLOCK_FILE\n"
                 "(the acquisition's emulator.clock_file; written now when absent). Runs until SIGTERM.\n");
    return help ? 0 : 2;
  }
  auto loaded = flatsight::sim::load_scenario_file(argv[1]);
  if (!loaded.errors.empty()) {
    std::fprintf(stderr, "strip_gv_camera: %s\n", loaded.errors.front().c_str());
    return 2;
  }
  Scene scene;
  scene.emulator = std::make_unique<flatsight::sim::StripEmulator>(loaded.scenario, 2);
  scene.t0_ns = flatsight::common::monotonic_ns();
  {
    std::int64_t kept = 0;
    std::ifstream in(argv[2]);
    if (in >> kept && kept > 0 && kept <= scene.t0_ns) {
      scene.t0_ns = kept;
    } else {
      std::ofstream(argv[2]) << scene.t0_ns << "\n";
    }
  }
  const int width = loaded.scenario.installation.image_width_px;
  const int height = loaded.scenario.installation.image_height_px;
  scene.width = width;
  scene.height = height;
  ArvGvFakeCamera* gv = arv_gv_fake_camera_new("127.0.0.1", "FLATSIGHT01");
  if (gv == nullptr || !arv_gv_fake_camera_is_running(gv)) {
    std::fprintf(stderr, "strip_gv_camera: cannot run the fake GigE Vision device on 127.0.0.1:3956\n");
    return 1;
  }
  ArvFakeCamera* camera = arv_gv_fake_camera_get_fake_camera(gv);
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_WIDTH, static_cast<guint32>(width));
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_HEIGHT, static_cast<guint32>(height));
  scene.payload = arv_fake_camera_get_payload(camera);
  arv_fake_camera_set_fill_pattern(camera, &fill, &scene);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  std::printf("READY %dx%d\n", width, height);
  std::fflush(stdout);
  while (stop == 0) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  g_object_unref(gv);
  return 0;
}
