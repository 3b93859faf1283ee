// flatsight: the offline and operator command line. Each verb lives in its own verb_*.cpp.
#include <cstdio>
#include <exception>

#include "verbs.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "flatsight: on-line flatness inspection of rolled products by laser triangulation.\n"
      "Offline tools (simulate, calibrate, extract, flatness, map) and operator tools for the "
      "live DDS system (topics, echo, health)."};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Show the help of every verb");
  app.set_version_flag("--version", "flatsight " FLATSIGHT_VERSION);
  int exit_code = 0;
  using namespace flatsight::tools;
  add_topics_verb(app, exit_code);
  add_echo_verb(app, exit_code);
  add_health_verb(app, exit_code);
  // Verbs of the measurement libraries are registered below.
  add_flatness_verb(app, exit_code);
  add_integrate_verb(app, exit_code);
  add_map_verb(app, exit_code);
  add_extract_verb(app, exit_code);
  add_simulate_verb(app, exit_code);
  add_calibrate_verb(app, exit_code);
  add_record_verb(app, exit_code);
  add_chain_verb(app, exit_code);
  add_recording_verb(app, exit_code);
  add_replay_verb(app, exit_code);
  add_diff_verb(app, exit_code);
  add_archive_verb(app, exit_code);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flatsight: %s\n", e.what());
    return 1;
  }
  return exit_code;
}
