#include "qm/common/config.hpp"
#include "qm/common/robot_config.hpp"

#include <cstdio>
#include <fstream>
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

// Writes `text` to a file named `name` in the test's temporary directory; returns its path.
std::string write_file(const std::string& name, const std::string& text) {
  std::string path = ::testing::TempDir() + "qm_config_test_" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(Config, ReadsTypedValuesByDottedPath) {
  Config c = Config::parse(
      "[loop]\nmode = 'lockstep'\nperiod = 0.001\nticks = 5\n"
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
  EXPECT_NE(error_of([] { Config::parse("x = = 1", "bad.toml"); }).find("bad.toml:1:"), std::string::npos);
  EXPECT_NE(error_of([] { Config::load("/nonexistent/qm.toml"); }).find("/nonexistent/qm.toml"), std::string::npos);
}

TEST(Config, ArraysOfTablesKeepTheirIndexInErrors) {
  Config c = Config::parse("[[d]]\nx = 1\n[[d]]\nx = 'no'\n", "s.toml");
  std::vector<Config> d = c.get_tables("d");
  ASSERT_EQ(d.size(), 2u);
  EXPECT_DOUBLE_EQ(d[0].get_double("x"), 1.0);
  EXPECT_EQ(error_of([&] { d[1].get_double("x"); }), "s.toml [[d]] #2: x: expected a number");
  EXPECT_TRUE(c.get_tables("none").empty());
}

TEST(ConfigLayers, LaterFilesOverrideKeyByKeyAndTablesMerge) {
  std::string base = write_file("base.toml",
                                "[hal]\nmode = 'lockstep'\nperiod = 0.001\n[hal.nested]\na = 1\nb = 2\n"
                                "[gains]\nkp = [1, 2, 3]\n[other]\nx = 'base'\n");
  std::string over = write_file("over.toml",
                                "[hal]\nperiod = 0.002\n[hal.nested]\nb = 20\nc = 30\n"
                                "[gains]\nkp = [9]\n[extra]\ny = true\n");
  Config c = Config::load_layers({base, over});
  EXPECT_EQ(c.origin(), base + " + " + over);
  EXPECT_EQ(c.get_string("hal.mode"), "lockstep");      // kept from the base
  EXPECT_DOUBLE_EQ(c.get_double("hal.period"), 0.002);  // overridden
  EXPECT_EQ(c.get_int("hal.nested.a"), 1);              // nested table merged, not replaced
  EXPECT_EQ(c.get_int("hal.nested.b"), 20);
  EXPECT_EQ(c.get_int("hal.nested.c"), 30);
  EXPECT_EQ(c.get_doubles("gains.kp"), (std::vector<double>{9}));  // arrays replaced whole
  EXPECT_EQ(c.get_string("other.x"), "base");
  EXPECT_TRUE(c.get_bool("extra.y", false));

  EXPECT_EQ(c.origin_of("hal.mode"), base);
  EXPECT_EQ(c.origin_of("hal.period"), over);
  EXPECT_EQ(c.origin_of("hal.nested.a"), base);
  EXPECT_EQ(c.origin_of("hal.nested.c"), over);
  EXPECT_EQ(c.origin_of("gains.kp"), over);
  EXPECT_EQ(c.origin_of("gains.kp[0]"), over);
  EXPECT_EQ(c.origin_of("extra.y"), over);
  EXPECT_EQ(c.origin_of("absent.key"), c.origin());
}

TEST(ConfigLayers, AValueReplacesATableAndATableAValue) {
  std::string base = write_file("replace_base.toml", "[a]\nx = 1\nb = 5\n");
  std::string over = write_file("replace_over.toml", "a = 3\n[b]\ny = 2\n");
  Config c = Config::load_layers({base, over});
  EXPECT_EQ(c.get_int("a"), 3);
  EXPECT_FALSE(c.has("a.x"));
  EXPECT_EQ(c.get_int("b.y"), 2);
  EXPECT_EQ(c.origin_of("a"), over);
  EXPECT_EQ(c.origin_of("a.x"), c.origin());  // gone: no file holds it
}

TEST(ConfigLayers, ArraysOfTablesAreReplacedWhole) {
  std::string base = write_file("aot_base.toml", "[[d]]\nx = 1\n[[d]]\nx = 2\n");
  std::string over = write_file("aot_over.toml", "[[d]]\nx = 'bad'\n");
  Config c = Config::load_layers({base, over});
  std::vector<Config> d = c.get_tables("d");
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(error_of([&] { d[0].get_double("x"); }), over + " [[d]] #1: x: expected a number");
}

TEST(ConfigLayers, ErrorsNameTheFileTheKeyCameFrom) {
  std::string base = write_file("err_base.toml", "[w]\nstale_ms = 20\nperiod = 'slow'\n");
  std::string over = write_file("err_over.toml", "[w]\nstale_ms = 'soon'\n");
  Config c = Config::load_layers({base, over});
  EXPECT_EQ(error_of([&] { c.get_int("w.stale_ms"); }), over + ": w.stale_ms: expected an integer");
  EXPECT_EQ(error_of([&] { c.get_double("w.period"); }), base + ": w.period: expected a number");
  EXPECT_EQ(error_of([&] { c.get_double("w.missing"); }),
            base + " + " + over + ": w.missing: missing (a number is required)");
}

TEST(ConfigLayers, MissingFileSyntaxErrorAndEmptyListAreConfigErrors) {
  std::string base = write_file("ok.toml", "x = 1\n");
  std::string bad = write_file("bad.toml", "x = = 1\n");
  EXPECT_NE(error_of([&] { Config::load_layers({base, bad}); }).find(bad + ":1:"), std::string::npos);
  EXPECT_NE(error_of([&] {
              Config::load_layers({base, "/nonexistent/over.toml"});
            }).find("/nonexistent/over.toml"),
            std::string::npos);
  EXPECT_FALSE(error_of([] { Config::load_layers({}); }).empty());
  EXPECT_EQ(Config::load(base).origin(), base);
  EXPECT_EQ(Config::load_layers({base}).origin_of("x"), base);
}

TEST(ConfigUnknownKeys, KeysNoGetterLookedAtAreRefusedWithFileAndKey) {
  Config c = Config::parse("[watchdog]\nstlae_ms = 5\n", "hal.toml");
  EXPECT_EQ(c.get_int("watchdog.stale_ms", 20), 20);
  EXPECT_EQ(error_of([&] { c.reject_unknown_keys(); }),
            "hal.toml: watchdog.stlae_ms: unknown key (did you mean 'watchdog.stale_ms'?)");
}

TEST(ConfigUnknownKeys, AnUnknownTableIsNamedAsAWhole) {
  Config c = Config::parse("[watchdgo]\nstale_ms = 5\n", "hal.toml");
  EXPECT_EQ(c.get_int("watchdog.stale_ms", 20), 20);
  EXPECT_EQ(error_of([&] { c.reject_unknown_keys(); }), "hal.toml: watchdgo: unknown key (did you mean 'watchdog'?)");
  Config e = Config::parse("[empty]\n", "e.toml");
  EXPECT_EQ(error_of([&] { e.reject_unknown_keys(); }), "e.toml: empty: unknown key");
}

TEST(ConfigUnknownKeys, NoSuggestionWhenNothingIsClose) {
  Config c = Config::parse("[failure]\ncompletely_different = 1\n", "f.toml");
  c.has("failure.max_in_a_row");
  EXPECT_EQ(error_of([&] { c.reject_unknown_keys(); }), "f.toml: failure.completely_different: unknown key");
}

TEST(ConfigUnknownKeys, AllKeysReadOrToleratedPass) {
  Config c = Config::parse(
      "a = 1\n[t]\nx = [1, 2]\ns = 'q'\n[t.sub]\nb = true\n[other]\nz = 3\n"
      "[[d]]\nk = 1\n[[d]]\nk = 2\n",
      "ok.toml");
  c.get_int("a");
  c.get_doubles("t.x");
  c.get_string("t.s", "");
  c.get_bool("t.sub.b", false);
  c.tolerate("other");  // read by another process
  for (const Config& d : c.get_tables("d")) d.get_int("k");
  EXPECT_NO_THROW(c.reject_unknown_keys());
  EXPECT_EQ(c.keys(), (std::vector<std::string>{"a", "d", "other", "t"}));
  EXPECT_EQ(c.keys("t"), (std::vector<std::string>{"s", "sub", "x"}));
}

TEST(ConfigUnknownKeys, ElementsOfArraysOfTablesAreCheckedOneByOne) {
  Config c = Config::parse("[[d]]\nkind = 'a'\n[[d]]\nkind = 'b'\nknid = 'c'\n", "s.toml");
  for (const Config& d : c.get_tables("d")) d.get_string("kind");
  EXPECT_EQ(error_of([&] { c.reject_unknown_keys(); }), "s.toml [[d]] #2: knid: unknown key (did you mean 'kind'?)");
  Config never = Config::parse("[[d]]\nkind = 'a'\n", "n.toml");
  EXPECT_EQ(error_of([&] { never.reject_unknown_keys(); }), "n.toml: d: unknown key");
}

TEST(ConfigUnknownKeys, UnknownKeyOfAnOverlayNamesTheOverlay) {
  std::string base = write_file("unk_base.toml", "[w]\nstale_ms = 20\n");
  std::string over = write_file("unk_over.toml", "[w]\nstale_mss = 10\n");
  Config c = Config::load_layers({base, over});
  c.get_int("w.stale_ms");
  EXPECT_EQ(error_of([&] { c.reject_unknown_keys(); }),
            over + ": w.stale_mss: unknown key (did you mean 'w.stale_ms'?)");
}

TEST(RobotConfig, NominalPoseRefusesUnknownKeys) {
  const std::string pose =
      "[nominal]\nbase_position=[0,0,0.4]\nbase_orientation_wxyz=[1,0,0,0]\n"
      "joint_positions=[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0]\n";
  EXPECT_EQ(load_nominal_pose(Config::parse(pose, "robot.toml")).base_position[2], 0.4);
  EXPECT_EQ(error_of([&] { load_nominal_pose(Config::parse(pose + "joint_position = [0]\n", "robot.toml")); }),
            "robot.toml: nominal.joint_position: unknown key (did you mean 'nominal.joint_positions'?)");
  EXPECT_EQ(error_of([&] { load_nominal_pose(Config::parse(pose + "[nominl]\nx = 1\n", "robot.toml")); }),
            "robot.toml: nominl: unknown key (did you mean 'nominal'?)");
  // The shipped file.
  EXPECT_NO_THROW(load_nominal_pose(Config::load(std::string(QM_SOURCE_DIR) + "/config/robot.toml")));
}

}  // namespace
}  // namespace qm
