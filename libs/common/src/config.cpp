#include "flatsight/common/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <sstream>

namespace flatsight::common {

struct Config::Shared {
  std::string name;
  std::vector<std::string> errors;
  std::set<std::string> read_keys;  // full dotted keys that a reader asked for
  YAML::Node root;
};

namespace {

std::string describe(const YAML::Node& node) {
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list";
  if (node.IsMap()) return "a mapping";
  return "nothing";
}

std::string format_number(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

}  // namespace

Config::Config(std::shared_ptr<Shared> shared, std::string prefix, std::unique_ptr<YAML::Node> node)
    : shared_(std::move(shared)), prefix_(std::move(prefix)), node_(std::move(node)) {}

Config::Config(const Config& other)
    : shared_(other.shared_),
      prefix_(other.prefix_),
      node_(std::make_unique<YAML::Node>(*other.node_)) {}
Config& Config::operator=(const Config& other) {
  if (this != &other) {
    shared_ = other.shared_;
    prefix_ = other.prefix_;
    node_ = std::make_unique<YAML::Node>(*other.node_);
  }
  return *this;
}
Config::Config(Config&&) noexcept = default;
Config& Config::operator=(Config&&) noexcept = default;
Config::~Config() = default;

Config Config::empty(const std::string& name) {
  auto shared = std::make_shared<Shared>();
  shared->name = name;
  shared->root = YAML::Node(YAML::NodeType::Map);
  return Config(shared, "", std::make_unique<YAML::Node>(shared->root));
}

Config Config::load_string(const std::string& text, const std::string& name) {
  Config config = empty(name);
  try {
    YAML::Node root = YAML::Load(text);
    if (root.IsNull()) {
      root = YAML::Node(YAML::NodeType::Map);
    } else if (!root.IsMap()) {
      config.shared_->errors.push_back(name + ": expected a mapping of keys at the top level, got " +
                                       describe(root));
      return config;
    }
    config.shared_->root = root;
    *config.node_ = root;
  } catch (const YAML::Exception& e) {
    config.shared_->errors.push_back(name + ": line " + std::to_string(e.mark.line + 1) +
                                     ", column " + std::to_string(e.mark.column + 1) +
                                     ": not valid YAML (" + e.msg + ")");
  }
  return config;
}

Config Config::load_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    Config config = empty(path);
    config.shared_->errors.push_back(path + ": cannot open the configuration file");
    return config;
  }
  std::stringstream text;
  text << in.rdbuf();
  return load_string(text.str(), path);
}

std::string Config::full_key(const std::string& key) const {
  return prefix_.empty() ? key : prefix_ + "." + key;
}

std::optional<YAML::Node> Config::lookup(const std::string& key) const {
  shared_->read_keys.insert(full_key(key));
  if (!node_->IsMap()) return {};
  YAML::Node child = (*node_)[key];
  if (!child.IsDefined() || child.IsNull()) return {};
  return child;
}

bool Config::has(const std::string& key) const {
  if (!node_->IsMap()) return false;
  YAML::Node child = (*node_)[key];
  return child.IsDefined() && !child.IsNull();
}

void Config::fail(const std::string& key, const std::string& expected,
                  const std::string& got) const {
  shared_->errors.push_back(shared_->name + ": key '" + full_key(key) + "': expected " + expected +
                            ", got " + got);
}

Config Config::section(const std::string& key) const {
  auto child = lookup(key);
  auto node = std::make_unique<YAML::Node>(YAML::NodeType::Map);
  if (child) {
    if (child->IsMap()) {
      *node = *child;
    } else {
      fail(key, "a mapping of keys", describe(*child));
    }
  }
  return Config(shared_, full_key(key), std::move(node));
}

double Config::number(const std::string& key, double fallback, double min, double max) const {
  auto child = lookup(key);
  if (!child) return fallback;
  const std::string expected = "a number in [" + format_number(min) + ", " + format_number(max) + "]";
  double value = 0.0;
  if (!child->IsScalar() || !YAML::convert<double>::decode(*child, value) || !std::isfinite(value)) {
    fail(key, expected, describe(*child));
    return fallback;
  }
  if (value < min || value > max) {
    fail(key, expected, describe(*child));
    return fallback;
  }
  return value;
}

std::int64_t Config::integer(const std::string& key, std::int64_t fallback, std::int64_t min,
                             std::int64_t max) const {
  auto child = lookup(key);
  if (!child) return fallback;
  const std::string expected =
      "an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "]";
  std::int64_t value = 0;
  if (!child->IsScalar() || !YAML::convert<std::int64_t>::decode(*child, value)) {
    fail(key, expected, describe(*child));
    return fallback;
  }
  if (value < min || value > max) {
    fail(key, expected, describe(*child));
    return fallback;
  }
  return value;
}

bool Config::boolean(const std::string& key, bool fallback) const {
  auto child = lookup(key);
  if (!child) return fallback;
  bool value = false;
  if (!child->IsScalar() || !YAML::convert<bool>::decode(*child, value)) {
    fail(key, "true or false", describe(*child));
    return fallback;
  }
  return value;
}

std::string Config::string(const std::string& key, const std::string& fallback) const {
  auto child = lookup(key);
  if (!child) return fallback;
  if (!child->IsScalar()) {
    fail(key, "a string", describe(*child));
    return fallback;
  }
  return child->Scalar();
}

std::string Config::choice(const std::string& key, const std::string& fallback,
                           const std::vector<std::string>& allowed) const {
  auto child = lookup(key);
  if (!child) return fallback;
  std::string words;
  for (const auto& word : allowed) words += (words.empty() ? "" : ", ") + word;
  if (child->IsScalar()) {
    for (const auto& word : allowed) {
      if (child->Scalar() == word) return word;
    }
  }
  fail(key, "one of " + words, describe(*child));
  return fallback;
}

std::vector<double> Config::numbers(const std::string& key, const std::vector<double>& fallback,
                                    double min, double max) const {
  auto child = lookup(key);
  if (!child) return fallback;
  const std::string expected =
      "a list of numbers in [" + format_number(min) + ", " + format_number(max) + "]";
  if (!child->IsSequence()) {
    fail(key, expected, describe(*child));
    return fallback;
  }
  std::vector<double> values;
  for (std::size_t i = 0; i < child->size(); ++i) {
    double value = 0.0;
    const YAML::Node item = (*child)[i];
    if (!item.IsScalar() || !YAML::convert<double>::decode(item, value) || !std::isfinite(value) ||
        value < min || value > max) {
      fail(key + "[" + std::to_string(i) + "]", "a number in [" + format_number(min) + ", " +
                                                    format_number(max) + "]",
           describe(item));
      return fallback;
    }
    values.push_back(value);
  }
  return values;
}

std::vector<std::string> Config::strings(const std::string& key, const std::vector<std::string>& fallback) const {
  auto child = lookup(key);
  if (!child) return fallback;
  if (!child->IsSequence()) {
    fail(key, "a list of strings", describe(*child));
    return fallback;
  }
  std::vector<std::string> values;
  for (std::size_t i = 0; i < child->size(); ++i) {
    const YAML::Node item = (*child)[i];
    if (!item.IsScalar()) {
      fail(key + "[" + std::to_string(i) + "]", "a string", describe(item));
      return fallback;
    }
    values.push_back(item.Scalar());
  }
  return values;
}

std::vector<std::string> Config::keys() const {
  std::vector<std::string> out;
  if (!node_->IsMap()) return out;
  for (const auto& entry : *node_) out.push_back(entry.first.as<std::string>("?"));
  return out;
}

namespace {
void collect_unknown(const YAML::Node& node, const std::string& prefix,
                     const std::set<std::string>& read, const std::string& name,
                     std::vector<std::string>& errors) {
  if (!node.IsMap()) return;
  for (const auto& entry : node) {
    const std::string key = entry.first.as<std::string>("?");
    const std::string full = prefix.empty() ? key : prefix + "." + key;
    if (read.count(full) == 0) {
      errors.push_back(name + ": key '" + full + "': not a known key (misspelt?)");
      continue;
    }
    collect_unknown(entry.second, full, read, name, errors);
  }
}
}  // namespace

void Config::reject_unknown_keys() const {
  collect_unknown(shared_->root, "", shared_->read_keys, shared_->name, shared_->errors);
}

const std::vector<std::string>& Config::errors() const { return shared_->errors; }

std::optional<std::string> Config::error() const {
  if (shared_->errors.empty()) return {};
  return shared_->errors.front();
}

const std::string& Config::name() const { return shared_->name; }

}  // namespace flatsight::common
