#include "qm/common/config.hpp"

#include <functional>

#include <gtest/gtest.h>

namespace qm {
namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Config, ReadsTypedValuesByDottedPath) {
  Config c = Config::parse("[loop]\nmode = 'lockstep'\nperiod = 0.001\nticks = 5\n"
                           "gains = [1, 2.5, 3]\n",
                           "t.toml");
  EXPECT_EQ(c.get_string("loop.mode"), "lockstep");
  EXPECT_DOUBLE_EQ(c.get_double("loop.period"), 0.001);
  EXPECT_DOUBLE_EQ(c.get_double("loop.ticks"), 5.0);  // integers are numbers too
  EXPECT_EQ(c.get_int("loop.ticks"), 5);
  EXPECT_EQ(c.get_doubles("loop.gains", 3), (std::vector<double>{1, 2.5, 3}));
  EXPECT_DOUBLE_EQ(c.get_double("loop.missing", 7.0), 7.0);
}

TEST(Config, ErrorsNameTheFileAndTheKey) {
  Config c = Config::parse("[a]\nx = 'text'\nv = [1, 2]\n", "f.toml");
  EXPECT_EQ(error_of([&] { c.get_double("a.x"); }), "f.toml: a.x: expected a number");
  EXPECT_EQ(error_of([&] { c.get_double("a.y"); }), "f.toml: a.y: missing (a number is required)");
  EXPECT_EQ(error_of([&] { c.get_doubles("a.v", 3); }), "f.toml: a.v: expected 3 numbers, got 2");
  EXPECT_EQ(error_of([&] { c.get_int("a.x"); }), "f.toml: a.x: expected an integer");
}

TEST(Config, RejectsNonFiniteNumbers) {
  Config c = Config::parse("x = nan\nv = [1.0, inf]\n", "f.toml");
  EXPECT_NE(error_of([&] { c.get_double("x"); }).find("must be finite"), std::string::npos);
  EXPECT_NE(error_of([&] { c.get_doubles("v"); }).find("v[1]"), std::string::npos);
}

TEST(Config, SyntaxErrorAndMissingFileAreConfigErrors) {
  EXPECT_NE(error_of([] { Config::parse("x = = 1", "bad.toml"); }).find("bad.toml:1:"),
            std::string::npos);
  EXPECT_NE(error_of([] { Config::load("/nonexistent/qm.toml"); }).find("/nonexistent/qm.toml"),
            std::string::npos);
}

TEST(Config, ArraysOfTablesKeepTheirIndexInErrors) {
  Config c = Config::parse("[[d]]\nx = 1\n[[d]]\nx = 'no'\n", "s.toml");
  std::vector<Config> d = c.get_tables("d");
  ASSERT_EQ(d.size(), 2u);
  EXPECT_DOUBLE_EQ(d[0].get_double("x"), 1.0);
  EXPECT_EQ(error_of([&] { d[1].get_double("x"); }), "s.toml [[d]] #2: x: expected a number");
  EXPECT_TRUE(c.get_tables("none").empty());
}

}  // namespace
}  // namespace qm
