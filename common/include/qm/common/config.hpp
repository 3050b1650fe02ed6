#pragma once
// Typed access to a TOML configuration file. Every error names the file and the key, so that
// a bad value is refused at start with a message a user can act on.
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
  static Config load(const std::string& path);
  static Config parse(std::string_view text, const std::string& origin = "<string>");

  const std::string& origin() const { return origin_; }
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
  std::vector<Config> get_tables(std::string_view key) const;

  template <std::size_t N>
  std::array<double, N> get_array(std::string_view key) const {
    auto v = get_doubles(key, N);
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) out[i] = v[i];
    return out;
  }

  // "<origin>: <key>: <what>" — the form of every error this class throws.
  [[noreturn]] void fail(std::string_view key, const std::string& what) const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
  std::string origin_;
};

}  // namespace qm
