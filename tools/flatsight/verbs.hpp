#pragma once
/// The verbs of the `flatsight` command line. Each `add_*_verb` adds one subcommand to the app;
/// its callback stores the verb's exit status in `exit_code` (0 success, 1 failure, 2 usage).
/// Verbs print results on stdout and errors on stderr as one line naming the file, key or value.

#include <CLI/CLI.hpp>

namespace flatsight::tools {

void add_topics_verb(CLI::App& app, int& exit_code);
void add_echo_verb(CLI::App& app, int& exit_code);
void add_health_verb(CLI::App& app, int& exit_code);
// (more verbs are declared below by the components that add them)
void add_chain_verb(CLI::App& app, int& exit_code);
void add_flatness_verb(CLI::App& app, int& exit_code);
void add_integrate_verb(CLI::App& app, int& exit_code);
void add_map_verb(CLI::App& app, int& exit_code);
void add_extract_verb(CLI::App& app, int& exit_code);
void add_simulate_verb(CLI::App& app, int& exit_code);
void add_calibrate_verb(CLI::App& app, int& exit_code);
void add_record_verb(CLI::App& app, int& exit_code);
void add_recording_verb(CLI::App& app, int& exit_code);
void add_replay_verb(CLI::App& app, int& exit_code);
void add_diff_verb(CLI::App& app, int& exit_code);
void add_archive_verb(CLI::App& app, int& exit_code);

}  // namespace flatsight::tools
