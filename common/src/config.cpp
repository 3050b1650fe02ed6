#include "qm/common/config.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <toml++/toml.h>

namespace qm {

struct Config::Impl {
  toml::table table;
  // The layers, in order; origins maps the dotted path of every node a layer set (tables included)
  // to that layer's index. Empty for a single file or a parsed text: everything comes from origin.
  std::vector<std::string> files;
  std::map<std::string, std::size_t, std::less<>> origins;
  // What the loaders looked at, for reject_unknown_keys(). Mutable: reading is recording.
  mutable std::set<std::string, std::less<>> seen;
  mutable std::set<std::string, std::less<>> tolerated;
  mutable std::map<std::string, std::vector<Config>, std::less<>> tables;  // get_tables' elements
};

namespace {

ConfigError parse_error(const std::string& origin, const toml::parse_error& e) {
  std::ostringstream os;
  os << origin;
  if (e.source().begin.line > 0) os << ":" << e.source().begin.line << ":" << e.source().begin.column;
  os << ": " << e.description();
  return ConfigError(os.str());
}

std::string join(const std::string& prefix, std::string_view key) {
  return prefix.empty() ? std::string(key) : prefix + "." + std::string(key);
}

bool is_under(std::string_view path, std::string_view prefix) {
  return path.size() > prefix.size() && path.substr(0, prefix.size()) == prefix &&
         (path[prefix.size()] == '.' || path[prefix.size()] == '[');
}

using Origins = std::map<std::string, std::size_t, std::less<>>;

void erase_under(Origins& origins, const std::string& path) {
  // The keys that begin with `path` are contiguous in the map.
  for (auto it = origins.lower_bound(path); it != origins.end() && it->first.compare(0, path.size(), path) == 0;) {
    it = it->first == path || is_under(it->first, path) ? origins.erase(it) : std::next(it);
  }
}

void mark(Origins& origins, const std::string& path, const toml::node& n, std::size_t layer) {
  origins[path] = layer;
  if (const toml::table* t = n.as_table()) {
    for (auto&& [k, v] : *t) mark(origins, join(path, k.str()), v, layer);
  }
}

// Merges `from` (layer `layer`) into `into`: tables key by key, everything else replaced whole.
void merge(toml::table& into, const toml::table& from, const std::string& prefix, std::size_t layer, Origins& origins) {
  for (auto&& [k, v] : from) {
    std::string path = join(prefix, k.str());
    toml::node* existing = into.get(k.str());
    if (existing && existing->is_table() && v.is_table()) {
      origins[path] = layer;
      merge(*existing->as_table(), *v.as_table(), path, layer, origins);
    } else {
      erase_under(origins, path);
      into.insert_or_assign(k, v);
      mark(origins, path, v, layer);
    }
  }
}

const toml::node* find(const toml::table& t, std::string_view key) {
  return t.at_path(key).node();
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

}  // namespace

Config Config::load(const std::string& path) {
  return load_layers({path});
}

Config Config::load_layers(const std::vector<std::string>& paths) {
  if (paths.empty()) throw ConfigError("no configuration file given");
  auto impl = std::make_shared<Impl>();
  Config c;
  for (std::size_t i = 0; i < paths.size(); ++i) {
    toml::table layer;
    try {
      layer = toml::parse_file(paths[i]);
    } catch (const toml::parse_error& e) {
      throw parse_error(paths[i], e);
    }
    if (i == 0) {
      impl->table = std::move(layer);
    } else {
      if (i == 1) {  // from now on, keys need their layer
        for (auto&& [k, v] : impl->table) mark(impl->origins, std::string(k.str()), v, 0);
      }
      merge(impl->table, layer, "", i, impl->origins);
    }
    impl->files.push_back(paths[i]);
    c.origin_ += (i == 0 ? "" : " + ") + paths[i];
  }
  if (paths.size() == 1) impl->files.clear();
  c.impl_ = impl;
  return c;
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
    throw parse_error(origin, e);
  }
}

std::string Config::origin_of(std::string_view key) const {
  if (impl_->files.empty()) return origin_;
  auto it = impl_->origins.find(key);
  if (it == impl_->origins.end()) {
    // "a.v[2]" and "d[0].x" come from the file that set the array a.v or d.
    auto bracket = key.find('[');
    if (bracket != std::string_view::npos) it = impl_->origins.find(key.substr(0, bracket));
  }
  return it == impl_->origins.end() ? origin_ : impl_->files[it->second];
}

void Config::fail(std::string_view key, const std::string& what) const {
  std::ostringstream os;
  os << origin_of(key) << ": " << key << ": " << what;
  throw ConfigError(os.str());
}

namespace {
double as_number(const Config& c, std::string_view key, const toml::node& n) {
  if (auto f = n.value_exact<double>()) {
    return *f;
  }
  if (auto i = n.value_exact<int64_t>()) return double(*i);
  c.fail(key, "expected a number");
}
}  // namespace

bool Config::has(std::string_view key) const {
  impl_->seen.emplace(key);
  return find(impl_->table, key) != nullptr;
}

double Config::get_double(std::string_view key) const {
  impl_->seen.emplace(key);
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
  impl_->seen.emplace(key);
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
  impl_->seen.emplace(key);
  const toml::node* n = find(impl_->table, key);
  if (!n) return fallback;
  auto b = n->value_exact<bool>();
  if (!b) fail(key, "expected true or false");
  return *b;
}

std::string Config::get_string(std::string_view key) const {
  impl_->seen.emplace(key);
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
  impl_->seen.emplace(key);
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
  impl_->seen.emplace(key);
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

std::vector<Config> Config::get_tables(std::string_view key) const {
  impl_->seen.emplace(key);
  auto cached = impl_->tables.find(key);
  if (cached != impl_->tables.end()) return cached->second;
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
    c.origin_ = origin_of(key) + " [[" + std::string(key) + "]] #" + std::to_string(i + 1);
    out.push_back(std::move(c));
  }
  impl_->tables.emplace(std::string(key), out);
  return out;
}

std::vector<std::string> Config::keys(std::string_view table) const {
  std::vector<std::string> out;
  const toml::table* t = table.empty() ? &impl_->table : nullptr;
  if (!t) {
    const toml::node* n = find(impl_->table, table);
    t = n ? n->as_table() : nullptr;
  }
  if (!t) return out;
  for (auto&& [k, v] : *t) out.emplace_back(k.str());
  return out;
}

void Config::tolerate(std::string_view key) const {
  impl_->tolerated.emplace(key);
}

void Config::reject_unknown_keys() const {
  const Impl& m = *impl_;
  auto tolerated = [&](const std::string& path) {
    for (const std::string& t : m.tolerated) {
      if (path == t || is_under(path, t)) return true;
    }
    return false;
  };
  // A table is known when it or a key under it was looked at.
  auto table_known = [&](const std::string& path) {
    auto it = m.seen.lower_bound(path);
    for (; it != m.seen.end() && it->compare(0, path.size(), path) == 0; ++it) {
      if (*it == path || is_under(*it, path)) return true;
    }
    return false;
  };
  auto unknown = [&](const std::string& path) {
    // The closest key looked at (or table holding one), if it is close enough to be the one meant.
    std::set<std::string> candidates(m.seen.begin(), m.seen.end());
    for (const std::string& s : m.seen) {
      for (std::size_t dot = s.find('.'); dot != std::string::npos; dot = s.find('.', dot + 1)) {
        candidates.insert(s.substr(0, dot));
      }
    }
    std::string best;
    std::size_t best_d = std::string::npos;
    for (const std::string& cand : candidates) {
      std::size_t d = edit_distance(path, cand);
      if (d < best_d) best_d = d, best = cand;
    }
    std::string what = "unknown key";
    if (!best.empty() && best_d <= std::max<std::size_t>(2, path.size() / 4)) {
      what += " (did you mean '" + best + "'?)";
    }
    fail(path, what);
  };
  std::function<void(const toml::table&, const std::string&)> walk = [&](const toml::table& t,
                                                                         const std::string& prefix) {
    for (auto&& [k, v] : t) {
      std::string path = join(prefix, k.str());
      if (tolerated(path)) continue;
      if (const toml::table* sub = v.as_table()) {
        if (!table_known(path)) unknown(path);
        walk(*sub, path);
      } else if (auto tables = m.tables.find(path); tables != m.tables.end()) {
        for (const Config& element : tables->second) element.reject_unknown_keys();
      } else if (!m.seen.count(path)) {
        unknown(path);
      }
    }
  };
  walk(m.table, "");
}

}  // namespace qm
