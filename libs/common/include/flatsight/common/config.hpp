#pragma once
/// Validated YAML configuration.
///
/// A service or tool loads its file once at start-up, reads every key through a `Config` with the
/// type, range and default it expects, then asks `error()`: every problem (unreadable file, YAML
/// syntax, wrong type, out of range, not one of the allowed words, unknown key) is reported as one
/// line naming the file, the key and what was expected, for example
///   `deploy/config/extraction.yaml: key 'queue.depth': expected an integer in [1, 1024], got '0'`.
/// Nothing throws out of this interface.

#include <cstdint>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace YAML {
class Node;
}

namespace flatsight::common {

class Config {
 public:
  /// Parses `path`. A missing or malformed file gives a Config whose error() says so.
  static Config load_file(const std::string& path);
  /// Parses YAML text; `name` stands for the file name in messages.
  static Config load_string(const std::string& text, const std::string& name);
  /// An empty configuration: every key takes its default.
  static Config empty(const std::string& name);

  Config(const Config&);
  Config& operator=(const Config&);
  Config(Config&&) noexcept;
  Config& operator=(Config&&) noexcept;
  ~Config();

  /// The section `key` (a mapping) as a Config whose keys are prefixed with it in messages.
  /// An absent section is empty (its keys take their defaults).
  Config section(const std::string& key) const;
  /// True if `key` is present in this section.
  bool has(const std::string& key) const;

  /// A real number in [min, max]; the default when absent.
  double number(const std::string& key, double fallback, double min, double max) const;
  /// An integer in [min, max]; the default when absent.
  std::int64_t integer(const std::string& key, std::int64_t fallback, std::int64_t min,
                       std::int64_t max) const;
  /// true/false; the default when absent.
  bool boolean(const std::string& key, bool fallback) const;
  /// Any string; the default when absent.
  std::string string(const std::string& key, const std::string& fallback) const;
  /// One of `allowed`; the default when absent.
  std::string choice(const std::string& key, const std::string& fallback,
                     const std::vector<std::string>& allowed) const;
  /// A sequence of numbers, each in [min, max]; the default when absent.
  std::vector<double> numbers(const std::string& key, const std::vector<double>& fallback,
                              double min, double max) const;

  /// A sequence of strings; the default when absent.
  std::vector<std::string> strings(const std::string& key, const std::vector<std::string>& fallback) const;
  /// The keys present in this section, in file order (for sections whose keys are names, such as
  /// a table of per-field addresses). Each still has to be read to count as known.
  std::vector<std::string> keys() const;

  /// Records a problem found by the caller's own cross-checks (e.g. min < max) for `key`.
  void fail(const std::string& key, const std::string& expected, const std::string& got) const;

  /// Reports every key of the file that no reader asked for (typos must not be ignored).
  /// Call once, on the root, after reading everything.
  void reject_unknown_keys() const;

  /// All problems found so far, one line each; empty when the configuration is good.
  const std::vector<std::string>& errors() const;
  /// The first problem, or nothing.
  std::optional<std::string> error() const;
  /// The file name used in messages.
  const std::string& name() const;

 private:
  struct Shared;
  Config(std::shared_ptr<Shared> shared, std::string prefix, std::unique_ptr<YAML::Node> node);
  std::string full_key(const std::string& key) const;
  std::optional<YAML::Node> lookup(const std::string& key) const;

  std::shared_ptr<Shared> shared_;
  std::string prefix_;
  std::unique_ptr<YAML::Node> node_;
};

}  // namespace flatsight::common
