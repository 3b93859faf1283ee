#include "web_server.hpp"

#include <httplib.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

namespace flatsight::bridge {

using nlohmann::json;

namespace {

/// Compares without an early exit, so that the answer's time does not tell how much matched.
bool same_token(const std::string& given, const std::string& token) {
  if (token.empty()) return false;
  unsigned char diff = given.size() == token.size() ? 0 : 1;
  for (std::size_t i = 0; i < token.size(); ++i) {
    diff |= static_cast<unsigned char>((i < given.size() ? given[i] : 0) ^ token[i]);
  }
  return diff == 0;
}

json strip_json(const ArchivedStrip& s) {
  json defects = json::array();
  for (const auto& [d, n] : s.defects) defects.push_back({{"defect", d}, {"profiles", n}});
  return {{"id", s.id},
          {"strip_id", s.strip_id},
          {"head_unix_ms", s.head_unix_ms},
          {"tail_unix_ms", s.complete ? json(s.tail_unix_ms) : json(nullptr)},
          {"complete", s.complete},
          {"length_m", s.length_m},
          {"width_mm", s.width_mm},
          {"intervals", s.intervals},
          {"mean_abs_iunits", s.mean_abs_iunits},
          {"max_iunits", s.max_iunits},
          {"fibres", s.fibres},
          {"defects", defects}};
}

void text(httplib::Response& res, int status, const std::string& body) {
  res.status = status;
  res.set_content(body + "\n", "text/plain; charset=utf-8");
}

/// The archive id in the path, or -1 (only digits are accepted: nothing else reaches SQL).
std::int64_t strip_number(const httplib::Request& req) {
  const std::string s = req.matches.size() > 1 ? std::string(req.matches[1]) : "";
  if (s.empty() || s.size() > 15) return -1;
  return std::strtoll(s.c_str(), nullptr, 10);
}

}  // namespace

WebServer::WebServer(const WebOptions& options, std::string token, LiveHub& hub, const Archive* archive)
    : options_(options), token_(std::move(token)), hub_(hub), archive_(archive),
      server_(std::make_unique<httplib::Server>()) {}

WebServer::~WebServer() { stop(); }

std::string WebServer::endpoint() const {
  const std::string host = options_.bind.find(':') != std::string::npos ? "[" + options_.bind + "]" : options_.bind;
  return "http://" + host + ":" + std::to_string(port_) + "/";
}

bool WebServer::start(std::string* error) {
  // One thread per open event stream, plus some for the other requests.
  const int threads = options_.max_clients + 8;
  server_->new_task_queue = [threads] { return new httplib::ThreadPool(static_cast<std::size_t>(threads)); };
  server_->set_payload_max_length(64 * 1024);
  server_->set_read_timeout(5, 0);
  server_->set_write_timeout(5, 0);
  server_->set_keep_alive_timeout(5);
  routes();
  if (options_.port == 0) {
    port_ = server_->bind_to_any_port(options_.bind);
  } else {
    port_ = server_->bind_to_port(options_.bind, options_.port) ? options_.port : -1;
  }
  if (port_ <= 0) {
    if (error != nullptr) {
      *error = "web: cannot listen on " + options_.bind + ":" + std::to_string(options_.port) +
               " (address in use, or not an address of this machine)";
    }
    return false;
  }
  thread_ = std::thread([this] { server_->listen_after_bind(); });
  return true;
}

void WebServer::stop() {
  hub_.close();
  if (server_) server_->stop();
  if (thread_.joinable()) thread_.join();
}

std::vector<WebAction> WebServer::take_actions() {
  std::lock_guard<std::mutex> lock(actions_mutex_);
  std::vector<WebAction> out;
  out.swap(actions_);
  return out;
}

void WebServer::routes() {
  auto& s = *server_;
  s.set_logger([this](const httplib::Request&, const httplib::Response& res) {
    ++counters_.requests;
    if (res.status == 404) ++counters_.not_found;
  });
  s.set_exception_handler([this](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
    ++counters_.errors;
    text(res, 500, "internal error");
  });
  s.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.body.empty()) text(res, res.status, res.status == 404 ? "not found" : "error " + std::to_string(res.status));
  });
  s.set_post_routing_handler([](const httplib::Request&, httplib::Response& res) {
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Cache-Control", "no-store");
  });

  for (const WebAsset* a = kWebAssets; a->path != nullptr; ++a) {
    const std::string path = a->path;
    auto serve = [a](const httplib::Request&, httplib::Response& res) {
      res.set_content(reinterpret_cast<const char*>(a->data), a->size, a->content_type);
      res.set_header("Content-Security-Policy",
                     "default-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'");
    };
    s.Get(path, serve);
    if (path == "/index.html") s.Get("/", serve);
  }

  s.Get("/favicon.ico", [](const httplib::Request&, httplib::Response& res) { res.status = 204; });

  s.Get("/api/snapshot", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(hub_.snapshot_json(), "application/json");
  });

  s.Get("/api/events", [this](const httplib::Request& req, httplib::Response& res) {
    if (counters_.live_clients.load() >= static_cast<std::uint64_t>(options_.max_clients)) {
      ++counters_.live_refused;
      text(res, 503, "too many live pages open (web.max_clients)");
      return;
    }
    // This httplib compresses every text/* answer the browser accepts compressed, buffering a
    // stream's events in the compressor; an event stream must go out as each event is queued.
    const_cast<httplib::Request&>(req).headers.erase("Accept-Encoding");
    ++counters_.live_clients;
    // Subscribed before the snapshot: an event in between comes twice, never not at all (the page
    // ignores a profile it already has).
    auto cursor = std::make_shared<LiveHub::Cursor>(hub_.subscribe());
    auto first = std::make_shared<std::string>("retry: 2000\nevent: snapshot\ndata: " + hub_.snapshot_json() + "\n\n");
    res.set_header("X-Accel-Buffering", "no");
    res.set_chunked_content_provider(
        "text/event-stream",
        [this, cursor, first](std::size_t, httplib::DataSink& sink) {
          std::string out;
          out.swap(*first);
          const auto w = hub_.wait(*cursor, out.empty() ? 1000 : 0, out);
          if (w == LiveHub::Wait::kClosed || w == LiveHub::Wait::kOverrun) return false;
          if (out.empty()) out = ": keep-alive\n\n";  // finds a closed connection within a second
          return sink.write(out.data(), out.size());
        },
        [this](bool) { --counters_.live_clients; });
  });

  s.Get("/api/strips", [this](const httplib::Request& req, httplib::Response& res) {
    int limit = options_.history;
    if (req.has_param("limit")) {
      const std::string l = req.get_param_value("limit");
      limit = std::clamp(std::atoi(l.c_str()), 1, 1000);
    }
    json list = json::array();
    if (archive_ != nullptr) {
      std::string error;
      for (const auto& a : archive_->list(limit, &error)) list.push_back(strip_json(a));
      if (!error.empty()) {
        ++counters_.errors;
        text(res, 500, "archive: " + error);
        return;
      }
    }
    res.set_content(json{{"archive", archive_ != nullptr}, {"strips", list}}.dump(-1, ' ', false, json::error_handler_t::replace), "application/json");
  });

  auto find = [this](const httplib::Request& req, httplib::Response& res, ArchivedStrip& strip,
                     std::vector<flatness::FlatnessProfile>& profiles) {
    const std::int64_t id = strip_number(req);
    std::string error;
    const auto a = archive_ != nullptr && id > 0 ? archive_->strip(id, &error) : std::nullopt;
    if (!a) {
      text(res, 404, "no strip " + std::to_string(id) + " in the archive");
      return false;
    }
    strip = *a;
    if (!archive_->profiles(id, profiles, &error)) {
      ++counters_.errors;
      text(res, 500, "archive: " + error);
      return false;
    }
    return true;
  };

  s.Get(R"(/api/strips/(\d+))", [find](const httplib::Request& req, httplib::Response& res) {
    ArchivedStrip strip;
    std::vector<flatness::FlatnessProfile> profiles;
    if (!find(req, res, strip, profiles)) return;
    json rows = json::array();
    for (const auto& p : profiles) {
      json iu = json::array();
      for (std::size_t j = 0; j < p.iunits.size(); ++j) {
        iu.push_back(p.fibre_valid[j] != 0 ? json(std::round(p.iunits[j] * 100.0) / 100.0) : json(nullptr));
      }
      rows.push_back({{"interval", p.interval}, {"start_m", p.start_m}, {"end_m", p.end_m},
                      {"defect", flatness::to_string(p.defect)}, {"iunits", iu}});
    }
    res.set_content(json{{"strip", strip_json(strip)}, {"rows", rows}}.dump(-1, ' ', false, json::error_handler_t::replace), "application/json");
  });

  s.Get(R"(/api/strips/(\d+)/profiles\.csv)", [find](const httplib::Request& req, httplib::Response& res) {
    ArchivedStrip strip;
    std::vector<flatness::FlatnessProfile> profiles;
    if (!find(req, res, strip, profiles)) return;
    res.set_content(profiles_csv(profiles), "text/csv");
    res.set_header("Content-Disposition", "attachment; filename=\"" + strip.strip_id + "-profiles.csv\"");
  });

  s.Get(R"(/api/strips/(\d+)/map\.png)", [this, find](const httplib::Request& req, httplib::Response& res) {
    ArchivedStrip strip;
    std::vector<flatness::FlatnessProfile> profiles;
    if (!find(req, res, strip, profiles)) return;
    // OpenCV writes PNGs to files: a private temporary one, removed at once.
    char name[] = "/tmp/flatsight-map-XXXXXX.png";
    const int fd = mkstemps(name, 4);
    if (fd < 0) {
      ++counters_.errors;
      text(res, 500, "cannot create a temporary file");
      return;
    }
    close(fd);
    std::string error;
    if (!render_strip_png(strip, profiles, name, &error)) {
      std::remove(name);
      text(res, profiles.empty() ? 404 : 500, "map of " + strip.strip_id + ": " + error);
      return;
    }
    std::ifstream in(name, std::ios::binary);
    std::ostringstream png;
    png << in.rdbuf();
    std::remove(name);
    res.set_content(png.str(), "image/png");
    res.set_header("Content-Disposition", "inline; filename=\"" + strip.strip_id + "-map.png\"");
  });

  s.Post(R"(/api/recorder/(start|stop))", [this](const httplib::Request& req, httplib::Response& res) {
    std::string given;
    const std::string auth = req.get_header_value("Authorization");
    if (auth.rfind("Bearer ", 0) == 0) given = auth.substr(7);
    if (token_.empty()) {
      ++counters_.forbidden;
      text(res, 403, "read only: no token configured on the bridge (web.token_file)");
      return;
    }
    if (!same_token(given, token_)) {
      ++counters_.forbidden;
      text(res, 403, "wrong or missing token");
      return;
    }
    WebAction a;
    a.start = req.matches[1] == "start";
    a.client = req.remote_addr + ":" + std::to_string(req.remote_port);
    {
      std::lock_guard<std::mutex> lock(actions_mutex_);
      if (actions_.size() >= 16) {
        text(res, 503, "too many actions waiting");
        return;
      }
      actions_.push_back(a);
    }
    ++counters_.actions;
    res.status = 202;
    res.set_content(json{{"accepted", a.start ? "start" : "stop"}}.dump(-1, ' ', false, json::error_handler_t::replace), "application/json");
  });
}

}  // namespace flatsight::bridge
