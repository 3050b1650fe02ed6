#include "qm/common/config.hpp"

#include <cmath>
#include <sstream>
#include <toml++/toml.h>

namespace qm {

struct Config::Impl {
  toml::table table;
};

Config Config::load(const std::string& path) {
  try {
    Config c;
    auto impl = std::make_shared<Impl>();
    impl->table = toml::parse_file(path);
    c.impl_ = impl;
    c.origin_ = path;
    return c;
  } catch (const toml::parse_error& e) {
    std::ostringstream os;
    os << path;
    if (e.source().begin.line > 0) os << ":" << e.source().begin.line << ":" << e.source().begin.column;
    os << ": " << e.description();
    throw ConfigError(os.str());
  }
}

Config Config::parse(std::string_view text, const std::string& origin) {
  try {
    Config c;
    auto impl = std::make_shared<Impl>();
    impl->table = toml::parse(text, origin);
    c.impl_ = impl;
    c.origin_ = origin;
    return c;
  } catch (const toml::parse_error& e) {
    std::ostringstream os;
    os << origin << ":" << e.source().begin.line << ":" << e.source().begin.column << ": "
       << e.description();
    throw ConfigError(os.str());
  }
}

void Config::fail(std::string_view key, const std::string& what) const {
  std::ostringstream os;
  os << origin_ << ": " << key << ": " << what;
  throw ConfigError(os.str());
}

namespace {
const toml::node* find(const toml::table& t, std::string_view key) {
  return t.at_path(key).node();
}

double as_number(const Config& c, std::string_view key, const toml::node& n) {
  if (auto f = n.value_exact<double>()) {
    return *f;
  }
  if (auto i = n.value_exact<int64_t>()) return double(*i);
  c.fail(key, "expected a number");
}
}  // namespace

bool Config::has(std::string_view key) const { return find(impl_->table, key) != nullptr; }

double Config::get_double(std::string_view key) const {
  const toml::node* n = find(impl_->table, key);
  if (!n) fail(key, "missing (a number is required)");
  double v = as_number(*this, key, *n);
  if (!std::isfinite(v)) fail(key, "must be finite");
  return v;
}

double Config::get_double(std::string_view key, double fallback) const {
  return has(key) ? get_double(key) : fallback;
}

int64_t Config::get_int(std::string_view key) const {
  const toml::node* n = find(impl_->table, key);
  if (!n) fail(key, "missing (an integer is required)");
  auto i = n->value_exact<int64_t>();
  if (!i) fail(key, "expected an integer");
  return *i;
}

int64_t Config::get_int(std::string_view key, int64_t fallback) const {
  return has(key) ? get_int(key) : fallback;
}

bool Config::get_bool(std::string_view key, bool fallback) const {
  const toml::node* n = find(impl_->table, key);
  if (!n) return fallback;
  auto b = n->value_exact<bool>();
  if (!b) fail(key, "expected true or false");
  return *b;
}

std::string Config::get_string(std::string_view key) const {
  const toml::node* n = find(impl_->table, key);
  if (!n) fail(key, "missing (a string is required)");
  auto s = n->value_exact<std::string>();
  if (!s) fail(key, "expected a string");
  return *s;
}

std::string Config::get_string(std::string_view key, const std::string& fallback) const {
  return has(key) ? get_string(key) : fallback;
}

std::vector<double> Config::get_doubles(std::string_view key, std::size_t size) const {
  const toml::node* n = find(impl_->table, key);
  if (!n) fail(key, "missing (an array of numbers is required)");
  const toml::array* a = n->as_array();
  if (!a) fail(key, "expected an array of numbers");
  if (size != 0 && a->size() != size) {
    fail(key, "expected " + std::to_string(size) + " numbers, got " + std::to_string(a->size()));
  }
  std::vector<double> out;
  out.reserve(a->size());
  for (std::size_t i = 0; i < a->size(); ++i) {
    std::string k = std::string(key) + "[" + std::to_string(i) + "]";
    double v = as_number(*this, k, *a->get(i));
    if (!std::isfinite(v)) fail(k, "must be finite");
    out.push_back(v);
  }
  return out;
}

std::vector<std::string> Config::get_strings(std::string_view key) const {
  const toml::node* n = find(impl_->table, key);
  if (!n) fail(key, "missing (an array of strings is required)");
  const toml::array* a = n->as_array();
  if (!a) fail(key, "expected an array of strings");
  std::vector<std::string> out;
  for (std::size_t i = 0; i < a->size(); ++i) {
    auto s = a->get(i)->value_exact<std::string>();
    if (!s) fail(std::string(key) + "[" + std::to_string(i) + "]", "expected a string");
    out.push_back(*s);
  }
  return out;
}

}  // namespace qm

namespace qm {

std::vector<Config> Config::get_tables(std::string_view key) const {
  std::vector<Config> out;
  const toml::node* n = find(impl_->table, key);
  if (!n) return out;
  const toml::array* a = n->as_array();
  if (!a) fail(key, "expected an array of tables ([[" + std::string(key) + "]])");
  for (std::size_t i = 0; i < a->size(); ++i) {
    const toml::table* t = a->get(i)->as_table();
    if (!t) fail(std::string(key) + "[" + std::to_string(i) + "]", "expected a table");
    Config c;
    auto impl = std::make_shared<Impl>();
    impl->table = *t;
    c.impl_ = impl;
    c.origin_ = origin_ + " [[" + std::string(key) + "]] #" + std::to_string(i + 1);
    out.push_back(std::move(c));
  }
  return out;
}

}  // namespace qm
