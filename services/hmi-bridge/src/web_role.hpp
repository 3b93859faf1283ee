#pragma once
/// The bridge's second role: the operators' web page and the coil archive (configuration sections
/// `web` and `archive`). Where the IDL samples meet the web library's plain types; everything else
/// is in the DDS-free library flatsight_hmi_bridge_web.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <flatsight/idl/FlatnessProfile.h>
#include <flatsight/idl/Health.h>
#include <flatsight/idl/Recorder.h>
#include <flatsight/idl/StripEvent.h>

#include "config.hpp"
#include "flatsight/dds/health.hpp"
#include "web/archive.hpp"
#include "web/live_hub.hpp"
#include "web/web_server.hpp"

namespace flatsight::bridge {

class WebRole {
 public:
  /// Opens the archive (if archive.path is set) and starts the web server (if web.enabled).
  /// Null with the reason in `error`.
  static std::unique_ptr<WebRole> start(const BridgeConfig& config, std::string* error);
  ~WebRole();

  void profile(const idl::FlatnessProfile& p, std::int64_t received_ns);
  void event(const idl::StripEvent& e);
  void speed(double speed_mps, bool valid, std::int64_t now_ns);
  void health(const idl::Health& h, std::int64_t now_ns);
  void recorder(const idl::RecorderStatus& r);
  /// The page's state once a second, the archive's retention once an hour.
  void tick(std::int64_t now_ns);
  /// Recorder actions asked for on the page (with the token), oldest first.
  std::vector<WebAction> take_actions();
  /// The role's counters in the bridge's health report.
  void report(dds::HealthPublisher& h) const;
  /// "http://127.0.0.1:8080/" (empty when the page is off).
  std::string endpoint() const;
  bool page() const { return server_ != nullptr; }
  bool archive() const { return archive_ != nullptr; }
  void stop();

 private:
  WebRole() = default;
  BridgeConfig config_;
  std::unique_ptr<Archive> archive_;
  std::unique_ptr<LiveHub> hub_;
  std::unique_ptr<WebServer> server_;
  std::int64_t last_state_ns_ = 0;
  std::int64_t last_prune_ns_ = 0;
};

}  // namespace flatsight::bridge
