#pragma once
// Typed access to a TOML configuration, made of one file or of layers (`--config base.toml
// --config override.toml`). Every error names the file the key came from and the key, so that a
// bad value is refused at start with a message a user can act on.
//
// Conventions for the config structs and their loaders (every loader in the repo follows them):
//  * A default is written once, in the config struct's member initializer, with a comment giving
//    its meaning and unit. A loader reads an optional key with the struct's current value as the
//    fallback (`h.control_period = c.get_double("hal.control_period", h.control_period);`), never
//    with a second literal. A key without a sensible default is required (no fallback).
//  * Naming rule: the TOML key `table.key` is the field `key` of the struct (or sub-struct) that
//    stands for [table] (each config struct says which tables are its own, e.g. [hal] for HalConfig),
//    else the field `table_key`. Rename C++ fields, not TOML keys (launch files, scenarios and the
//    Python tools use the keys). A few older fields that the process code uses still differ; their
//    comment names their key.
//  * Unknown keys are errors: every getter and has() records the key it looked at, and each
//    top-level loader ends with reject_unknown_keys(). A loader that reads only part of a file
//    shared with another process must still accept the rest (call the other reader, or tolerate()).
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace qm {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Config {
 public:
  // Parses `path`; throws ConfigError on a missing file or a syntax error (with line and column).
  // Same as load_layers({path}).
  static Config load(const std::string& path);
  // Loads the files in order; a later file's keys override the earlier ones (tables merge key by
  // key, recursively; arrays and values are replaced whole; an array of tables [[x]] is replaced whole).
  // Throws ConfigError naming the file on a missing file or a syntax error. Empty list: ConfigError.
  static Config load_layers(const std::vector<std::string>& paths);
  static Config parse(std::string_view text, const std::string& origin = "<string>");

  // The file, or the layers joined as "base.toml + override.toml".
  const std::string& origin() const { return origin_; }
  // The file a key's value came from (for resolving relative paths: a path given in an overlay is
  // relative to the overlay file). For a key that is absent: origin().
  std::string origin_of(std::string_view key) const;

  bool has(std::string_view key) const;  // key is a dotted path: "loop.mode"

  double get_double(std::string_view key) const;
  double get_double(std::string_view key, double fallback) const;
  int64_t get_int(std::string_view key) const;
  int64_t get_int(std::string_view key, int64_t fallback) const;
  bool get_bool(std::string_view key, bool fallback) const;
  std::string get_string(std::string_view key) const;
  std::string get_string(std::string_view key, const std::string& fallback) const;
  // An array of numbers of exactly `size` elements (size 0: any length).
  std::vector<double> get_doubles(std::string_view key, std::size_t size = 0) const;
  std::vector<std::string> get_strings(std::string_view key) const;
  // An array of tables ([[key]]), each as a Config whose origin names its index; empty if absent.
  // The elements are checked by reject_unknown_keys() of this Config too.
  std::vector<Config> get_tables(std::string_view key) const;

  template <std::size_t N>
  std::array<double, N> get_array(std::string_view key) const {
    auto v = get_doubles(key, N);
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) out[i] = v[i];
    return out;
  }

  // The names of the keys of the table `table` ("": the top level), sorted; not recorded as looked
  // at. Empty if there is no such table.
  std::vector<std::string> keys(std::string_view table = {}) const;
  // Accepts `key` and everything under it without reading it: for the part of a file that another
  // process reads (say so at the call).
  void tolerate(std::string_view key) const;
  // Throws "<file>: <key>: unknown key (did you mean '<known key>'?)" for the first key (by name) present
  // in the configuration that no getter, has() or tolerate() looked at (a table counts as looked
  // at when a key under it was). Every top-level loader calls it at its end.
  void reject_unknown_keys() const;

  // "<file>: <key>: <what>" — the form of every error this class throws; <file> is origin_of(key).
  [[noreturn]] void fail(std::string_view key, const std::string& what) const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
  std::string origin_;
};

}  // namespace qm
