#include "server/config.h"

#include <gtest/gtest.h>

#include <fstream>

namespace mend::server {
namespace {

std::vector<std::string> Endpoints() {
  return {"--ingest", "tcp://127.0.0.1:7001", "--publish", "tcp://127.0.0.1:7002", "--control",
          "tcp://127.0.0.1:7003"};
}

TEST(DaemonConfig, ParsesFlagsBothForms) {
  auto args = Endpoints();
  args.insert(args.end(), {"--lookahead-ms", "25", "--reorder-frames=2", "--log-level", "warn"});
  auto parsed = ParseDaemonArgs(args);
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  EXPECT_EQ(parsed->config.ingest_endpoint, "tcp://127.0.0.1:7001");
  EXPECT_DOUBLE_EQ(parsed->config.lookahead_ms, 25);
  EXPECT_EQ(parsed->config.reorder_frames, 2);
  EXPECT_EQ(parsed->config.log_level, "warn");
  EXPECT_EQ(parsed->config.memory_wait_ms, 2000);  // the default
  args.insert(args.end(), {"--memory-wait-ms", "0"});
  parsed = ParseDaemonArgs(args);
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  EXPECT_EQ(parsed->config.memory_wait_ms, 0);
}

TEST(DaemonConfig, MissingEndpointIsNamed) {
  auto parsed = ParseDaemonArgs({"--ingest", "tcp://127.0.0.1:7001"});
  ASSERT_FALSE(parsed.ok());
  EXPECT_NE(parsed.status().message().find("publish"), std::string::npos);
}

TEST(DaemonConfig, BadValuesNameTheSetting) {
  struct Case {
    std::vector<std::string> extra;
    std::string expect;
  };
  for (const Case& c : std::vector<Case>{{{"--lookahead-ms", "-1"}, "lookahead-ms"},
                                         {{"--lookahead-ms", "soon"}, "lookahead-ms"},
                                         {{"--idle-timeout-ms", "1"}, "idle-timeout-ms"},
                                         {{"--workers", "0"}, "workers"},
                                         {{"--memory-wait-ms", "-1"}, "memory-wait-ms"},
                                         {{"--inline-frames", "2"}, "inline-frames"},
                                         {{"--prepare-fits", "2"}, "prepare-fits"},
                                         {{"--warm-lead-us", "-1"}, "warm-lead-us"},
                                         {{"--warm-lead-us", "100001"}, "warm-lead-us"},
                                         {{"--memory-wait-ms", "60001"}, "memory-wait-ms"},
                                         {{"--max-message-bytes", "10"}, "max-message-bytes"},
                                         {{"--max-memory-mb", "-1"}, "max-memory-mb"},
                                         {{"--method", "magic"}, "method"},
                                         {{"--log-level", "loud"}, "log-level"},
                                         {{"--bogus", "1"}, "bogus"},
                                         {{"--publish", "http://x"}, "publish"}}) {
    auto args = Endpoints();
    args.insert(args.end(), c.extra.begin(), c.extra.end());
    auto parsed = ParseDaemonArgs(args);
    ASSERT_FALSE(parsed.ok()) << c.expect;
    EXPECT_NE(parsed.status().message().find(c.expect), std::string::npos)
        << parsed.status().message();
  }
}

TEST(DaemonConfig, MemoryBudgetInMiBOrHalfThePhysicalMemory) {
  auto args = Endpoints();
  args.insert(args.end(), {"--max-memory-mb", "512"});
  auto parsed = ParseDaemonArgs(args);
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  EXPECT_EQ(parsed->config.MemoryBudgetBytes(), uint64_t{512} << 20);
  DaemonConfig automatic;
  const uint64_t half = automatic.MemoryBudgetBytes();
  EXPECT_GT(half, uint64_t{64} << 20);  // any machine that builds mend has more than 128 MiB
  EXPECT_EQ(half % 2048, 0u);          // pages / 2
}

TEST(DaemonConfig, SameEndpointTwiceIsRefused) {
  auto parsed = ParseDaemonArgs({"--ingest", "tcp://127.0.0.1:7001", "--publish",
                                 "tcp://127.0.0.1:7001", "--control", "tcp://127.0.0.1:7003"});
  EXPECT_FALSE(parsed.ok());
}

TEST(DaemonConfig, ConfigFileWithFlagsOverriding) {
  const std::string path = ::testing::TempDir() + "/mendd_config_test.conf";
  {
    std::ofstream out(path);
    out << "# a comment\n"
           "ingest = tcp://127.0.0.1:7101\n"
           "publish=tcp://127.0.0.1:7102\n"
           "control = tcp://127.0.0.1:7103   # trailing comment\n"
           "lookahead_ms = 40\n"
           "\n"
           "window-ms = 2000\n";
  }
  auto parsed = ParseDaemonArgs({"--config", path, "--lookahead-ms", "10"});
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  EXPECT_EQ(parsed->config.publish_endpoint, "tcp://127.0.0.1:7102");
  EXPECT_DOUBLE_EQ(parsed->config.lookahead_ms, 10);
  EXPECT_DOUBLE_EQ(parsed->config.window_ms, 2000);
}

TEST(DaemonConfig, ConfigFileErrorsNameFileAndLine) {
  DaemonConfig c;
  Status s = ApplyConfigText("ingest = tcp://127.0.0.1:1\nreorder-frames = many\n", "x.conf", &c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("x.conf:2"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("reorder-frames"), std::string::npos) << s.message();
  s = ApplyConfigText("just words\n", "y.conf", &c);
  EXPECT_NE(s.message().find("y.conf:1"), std::string::npos) << s.message();
}

TEST(DaemonConfig, MissingConfigFileIsNotFound) {
  auto parsed = ParseDaemonArgs({"--config", "/nonexistent/mendd.conf"});
  ASSERT_FALSE(parsed.ok());
  EXPECT_EQ(parsed.status().code(), StatusCode::kNotFound);
}

TEST(DaemonConfig, SessionOptionsFromMilliseconds) {
  DaemonConfig c;
  c.lookahead_ms = 100;
  c.window_ms = 2000;
  auto o = c.SessionOptionsForRate(120);
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  EXPECT_EQ(o->lookahead_frames, 12);
  EXPECT_EQ(o->window_frames, 240);
  EXPECT_FALSE(c.SessionOptionsForRate(0).ok());
}

TEST(DaemonConfig, UsageListsEverySetting) {
  const std::string usage = DaemonUsage();
  for (const char* name : {"--ingest", "--publish", "--control", "--lookahead-ms", "--config",
                           "--idle-timeout-ms", "--max-message-bytes", "--reorder-frames"})
    EXPECT_NE(usage.find(name), std::string::npos) << name;
}

TEST(DaemonConfig, CurveSettingsParseAndShowInUsage) {
  auto args = Endpoints();
  args.insert(args.end(), {"--curve-secret-key", "/k/mendd.key", "--curve-clients=/k/clients",
                           "--control-admin-keys", "/k/admins", "--control-allow-reset", "no"});
  auto parsed = ParseDaemonArgs(args);
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  EXPECT_TRUE(parsed->config.curve_enabled());
  EXPECT_EQ(parsed->config.curve_secret_key_file, "/k/mendd.key");
  EXPECT_EQ(parsed->config.curve_clients, "/k/clients");
  EXPECT_EQ(parsed->config.control_admin_keys, "/k/admins");
  EXPECT_EQ(parsed->config.control_allow_reset, "no");
  EXPECT_FALSE(DaemonConfig{}.curve_enabled());
  EXPECT_EQ(DaemonConfig{}.control_allow_reset, "auto");
  const std::string usage = DaemonUsage();
  for (const char* name : {"--curve-secret-key", "--curve-clients", "--control-admin-keys",
                           "--control-allow-reset"})
    EXPECT_NE(usage.find(name), std::string::npos) << name;
}

TEST(DaemonConfig, CurveSettingsFromConfigFileWithUnderscores) {
  DaemonConfig c;
  ASSERT_TRUE(ApplyConfigText("curve_secret_key = /k/a.key\ncurve-clients = /k/c.txt # allowlist\n",
                              "mendd.conf", &c)
                  .ok());
  EXPECT_EQ(c.curve_secret_key_file, "/k/a.key");
  EXPECT_EQ(c.curve_clients, "/k/c.txt");
}

TEST(DaemonConfig, InconsistentCurveSettingsNameTheSetting) {
  struct Case {
    std::vector<std::string> extra;
    std::string expect;
  };
  for (const Case& c : std::vector<Case>{
           {{"--curve-secret-key", "/k/a.key"}, "curve-clients"},
           {{"--curve-clients", "/k/c"}, "curve-clients"},
           {{"--control-admin-keys", "/k/admins"}, "control-admin-keys"},
           {{"--control-allow-reset", "maybe"}, "control-allow-reset"},
       }) {
    auto args = Endpoints();
    args.insert(args.end(), c.extra.begin(), c.extra.end());
    auto parsed = ParseDaemonArgs(args);
    ASSERT_FALSE(parsed.ok()) << c.expect;
    EXPECT_NE(parsed.status().message().find(c.expect), std::string::npos)
        << parsed.status().message();
  }
}

TEST(DaemonConfig, CurveRefusesInprocEndpoints) {
  DaemonConfig c;
  c.ingest_endpoint = "inproc://in";
  c.publish_endpoint = "tcp://127.0.0.1:7002";
  c.control_endpoint = "tcp://127.0.0.1:7003";
  ASSERT_TRUE(c.Validate().ok());
  c.curve_secret_key_file = "/k/a.key";
  c.curve_clients = "/k/c";
  const Status s = c.Validate();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("inproc://in"), std::string::npos) << s.message();
  c.ingest_endpoint = "ipc:///tmp/mendd-in";
  EXPECT_TRUE(c.Validate().ok());
}

}  // namespace
}  // namespace mend::server
