// flatsight archive: the coil archive the hmi-bridge keeps (SQLite, docs/archive.md), read-only.
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <memory>
#include <string>

#include "archive.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {

std::string local_time(std::int64_t unix_ms) {
  if (unix_ms == 0) return "-";
  const std::time_t t = static_cast<std::time_t>(unix_ms / 1000);
  std::tm tm{};
  localtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S", &tm);
  return buf;
}

std::string defects_text(const bridge::ArchivedStrip& s) {
  std::string out;
  for (const auto& [d, n] : s.defects) out += (out.empty() ? "" : ", ") + d + " " + std::to_string(n);
  return out.empty() ? "-" : out;
}

struct Options {
  std::string db;
  int limit = 20;
  std::string strip;
  std::int64_t archive_id = 0;
  std::string csv, png;
};

std::unique_ptr<bridge::Archive> open(const Options& o, const char* verb, int& exit_code) {
  std::string error;
  auto a = bridge::Archive::open_read_only(o.db, &error);
  if (!a) {
    std::fprintf(stderr, "flatsight archive %s: %s\n", verb, error.c_str());
    exit_code = 1;
  }
  return a;
}

/// The strip named on the command line: --archive-id, else the latest strip of that id.
std::optional<bridge::ArchivedStrip> pick(const bridge::Archive& a, const Options& o, const char* verb) {
  std::int64_t id = o.archive_id;
  if (id == 0) {
    const auto found = a.find(o.strip);
    if (!found) {
      std::fprintf(stderr, "flatsight archive %s: %s: no strip '%s'\n", verb, a.path().c_str(), o.strip.c_str());
      return std::nullopt;
    }
    id = *found;
  }
  auto s = a.strip(id);
  if (!s || (!o.strip.empty() && s->strip_id != o.strip)) {
    std::fprintf(stderr, "flatsight archive %s: %s: no strip '%s' with archive id %lld\n", verb, a.path().c_str(),
                 o.strip.c_str(), static_cast<long long>(id));
    return std::nullopt;
  }
  return s;
}

}  // namespace

void add_archive_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand(
      "archive",
      "Read the coil archive the hmi-bridge keeps (SQLite; its archive.path, docs/archive.md): list the\n"
      "strips, show one, export its profiles as CSV and its map as PNG, as the integration writes them.");
  verb->require_subcommand(1);
  auto o = std::make_shared<Options>();
  const char* env = std::getenv("FLATSIGHT_ARCHIVE");
  o->db = env != nullptr ? env : "/var/lib/flatsight/archive.db";
  auto db_option = [o](CLI::App* sub) {
    sub->add_option("--db", o->db, "the archive database (default: $FLATSIGHT_ARCHIVE, else /var/lib/flatsight/archive.db)")
        ->capture_default_str();
  };
  auto strip_option = [o](CLI::App* sub) {
    sub->add_option("STRIP", o->strip, "strip id (the latest strip of that id)")->required();
    sub->add_option("--archive-id", o->archive_id,
                    "the strip's archive id (first column of `list`), for an older strip of the same id");
  };

  auto* list = verb->add_subcommand("list", "The last strips, newest first: archive id, strip id, head time, length, "
                                            "profiles, mean and max I-units, defect classes.");
  db_option(list);
  list->add_option("--limit", o->limit, "how many strips")->capture_default_str()->check(CLI::Range(1, 100000));
  list->callback([o, &exit_code] {
    auto a = open(*o, "list", exit_code);
    if (!a) return;
    std::string error;
    const auto strips = a->list(o->limit, &error);
    if (!error.empty()) {
      std::fprintf(stderr, "flatsight archive list: %s\n", error.c_str());
      exit_code = 1;
      return;
    }
    std::printf("%-6s %-24s %-19s %9s %8s %9s %8s  %s\n", "id", "strip", "head", "length_m", "profiles", "mean_|I|",
                "max_I", "defect classes");
    for (const auto& s : strips) {
      std::printf("%-6lld %-24s %-19s %9.1f %8u %9.2f %8.1f  %s%s\n", static_cast<long long>(s.id), s.strip_id.c_str(),
                  local_time(s.head_unix_ms).c_str(), s.length_m, s.intervals, s.mean_abs_iunits, s.max_iunits,
                  defects_text(s).c_str(), s.complete ? "" : " (no tail)");
    }
    exit_code = 0;
  });

  auto* show = verb->add_subcommand("show", "One strip: its summary, then one line per profile (interval, metres, "
                                            "defect class, max I-units, valid fibres, quality flags).");
  db_option(show);
  strip_option(show);
  show->callback([o, &exit_code] {
    auto a = open(*o, "show", exit_code);
    if (!a) return;
    const auto s = pick(*a, *o, "show");
    exit_code = 1;
    if (!s) return;
    std::vector<flatness::FlatnessProfile> profiles;
    std::string error;
    if (!a->profiles(s->id, profiles, &error)) {
      std::fprintf(stderr, "flatsight archive show: %s\n", error.c_str());
      return;
    }
    std::printf("strip %s (archive id %lld)\n  head %s, tail %s\n  length %.1f m, width %.0f mm, %u profiles of %d "
                "fibres\n  mean |I| %.2f, max %.1f I-units\n  defect classes: %s\n",
                s->strip_id.c_str(), static_cast<long long>(s->id), local_time(s->head_unix_ms).c_str(),
                s->complete ? local_time(s->tail_unix_ms).c_str() : "not seen", s->length_m, s->width_mm, s->intervals,
                s->fibres, s->mean_abs_iunits, s->max_iunits, defects_text(*s).c_str());
    std::printf("%8s %9s %9s %-18s %8s %7s %s\n", "interval", "start_m", "end_m", "defect", "max_I", "valid%",
                "quality_flags");
    for (const auto& p : profiles) {
      std::printf("%8u %9.2f %9.2f %-18s %8.2f %7.0f %u\n", p.interval, p.start_m, p.end_m, flatness::to_string(p.defect),
                  p.max_iunits, p.quality.fibre_valid_fraction * 100.0, p.quality.flags);
    }
    exit_code = 0;
  });

  auto* exp = verb->add_subcommand(
      "export", "A strip's profiles as a profiles CSV (interval,start_m,end_m,fibre,iunits,steepness_pct) and/or "
                "its map as a PNG, as the integration's strips/<id>/ files.");
  db_option(exp);
  strip_option(exp);
  exp->add_option("--csv", o->csv, "write the profiles CSV here ('-': standard output)");
  exp->add_option("--png", o->png, "write the map PNG here");
  exp->callback([o, &exit_code] {
    if (o->csv.empty() && o->png.empty()) {
      std::fprintf(stderr, "flatsight archive export: give --csv FILE and/or --png FILE\n");
      exit_code = 2;
      return;
    }
    auto a = open(*o, "export", exit_code);
    if (!a) return;
    const auto s = pick(*a, *o, "export");
    exit_code = 1;
    if (!s) return;
    std::vector<flatness::FlatnessProfile> profiles;
    std::string error;
    if (!a->profiles(s->id, profiles, &error)) {
      std::fprintf(stderr, "flatsight archive export: %s\n", error.c_str());
      return;
    }
    if (!o->csv.empty()) {
      const std::string text = bridge::profiles_csv(profiles);
      if (o->csv == "-") {
        std::fwrite(text.data(), 1, text.size(), stdout);
      } else {
        std::ofstream out(o->csv, std::ios::binary);
        out << text;
        if (!out.flush()) {
          std::fprintf(stderr, "flatsight archive export: %s: cannot write\n", o->csv.c_str());
          return;
        }
        std::fprintf(stderr, "flatsight archive export: %zu profiles of %s -> %s\n", profiles.size(),
                     s->strip_id.c_str(), o->csv.c_str());
      }
    }
    if (!o->png.empty()) {
      if (!bridge::render_strip_png(*s, profiles, o->png, &error)) {
        std::fprintf(stderr, "flatsight archive export: %s\n", error.c_str());
        return;
      }
      std::fprintf(stderr, "flatsight archive export: map of %s -> %s\n", s->strip_id.c_str(), o->png.c_str());
    }
    exit_code = 0;
  });
}

}  // namespace flatsight::tools
