#include "server/curve_key_file.h"

#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <zmq.h>

namespace mend::server {
namespace {

struct Pair {
  std::string public_key, secret_key;
};

Pair NewPair() {
  char pub[41] = {}, sec[41] = {};
  EXPECT_EQ(zmq_curve_keypair(pub, sec), 0);
  return {pub, sec};
}

class CurveKeyFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/curve_key_file_test_" + std::to_string(getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    ::chmod(dir_.c_str(), 0700);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string Write(const std::string& name, const std::string& text, mode_t mode) {
    const std::string path = dir_ + "/" + name;
    std::ofstream(path) << text;
    EXPECT_EQ(::chmod(path.c_str(), mode), 0);
    return path;
  }

  std::string dir_;
};

TEST_F(CurveKeyFileTest, SecretKeyFileGivesItsPublicKey) {
  const Pair p = NewPair();
  const std::string path = Write("d.key", "# mend CURVE secret key\n" + p.secret_key + "\n", 0600);
  auto key = LoadCurveSecretKeyFile(path, "curve-secret-key");
  ASSERT_TRUE(key.ok()) << key.status().ToString();
  EXPECT_EQ(key->secret_key, p.secret_key);
  EXPECT_EQ(key->public_key, p.public_key);
  // 0400 is fine too.
  ASSERT_EQ(::chmod(path.c_str(), 0400), 0);
  EXPECT_TRUE(LoadCurveSecretKeyFile(path, "curve-secret-key").ok());
}

TEST_F(CurveKeyFileTest, SecretKeyReadableByOthersIsRefusedNamingFileAndMode) {
  const Pair p = NewPair();
  for (mode_t mode : {0644, 0640, 0604, 0660, 0610}) {
    const std::string path = Write("open.key", p.secret_key + "\n", mode);
    auto key = LoadCurveSecretKeyFile(path, "curve-secret-key");
    ASSERT_FALSE(key.ok()) << std::oct << mode;
    EXPECT_EQ(key.status().code(), StatusCode::kInvalidArgument);
    const std::string& m = key.status().message();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    char text[8];
    std::snprintf(text, sizeof text, "%04o", static_cast<unsigned>(mode));
    EXPECT_NE(m.find(text), std::string::npos) << m;
    EXPECT_NE(m.find("curve-secret-key"), std::string::npos) << m;
  }
}

TEST_F(CurveKeyFileTest, MalformedOrMissingSecretKeyIsRefused) {
  EXPECT_EQ(LoadCurveSecretKeyFile(dir_ + "/none.key", "s").status().code(), StatusCode::kNotFound);
  auto short_key = LoadCurveSecretKeyFile(Write("short.key", "abc\n", 0600), "s");
  ASSERT_FALSE(short_key.ok());
  EXPECT_NE(short_key.status().message().find("short.key:1"), std::string::npos)
      << short_key.status().message();
  const Pair a = NewPair(), b = NewPair();
  EXPECT_FALSE(LoadCurveSecretKeyFile(Write("two.key", a.secret_key + "\n" + b.secret_key + "\n", 0600),
                                      "s")
                   .ok());
  EXPECT_FALSE(LoadCurveSecretKeyFile(Write("empty.key", "# nothing\n", 0600), "s").ok());
  EXPECT_FALSE(LoadCurveSecretKeyFile(dir_, "s").ok());  // a directory
}

TEST_F(CurveKeyFileTest, AllowlistFileWithCommentsAndLabels) {
  const Pair a = NewPair(), b = NewPair();
  const std::string path =
      Write("clients.txt", "# clients\n\n" + a.public_key + "  capture-pc\n  " + b.public_key + "\n#\n", 0644);
  auto keys = LoadCurvePublicKeys(path, "curve-clients");
  ASSERT_TRUE(keys.ok()) << keys.status().ToString();
  EXPECT_EQ(*keys, (std::set<std::string>{a.public_key, b.public_key}));
}

TEST_F(CurveKeyFileTest, KeyStartingWithHashIsAKeyNotAComment) {
  const std::string key = "#" + NewPair().public_key.substr(1);
  ASSERT_TRUE(IsZ85Key(key));
  auto keys = LoadCurvePublicKeys(Write("hash.txt", key + "\n", 0644), "curve-clients");
  ASSERT_TRUE(keys.ok()) << keys.status().ToString();
  EXPECT_EQ(keys->count(key), 1u);
}

TEST_F(CurveKeyFileTest, AllowlistDirectoryReadsEveryPubFileOnly) {
  const Pair a = NewPair(), b = NewPair();
  std::filesystem::create_directories(dir_ + "/clients");
  ::chmod((dir_ + "/clients").c_str(), 0755);
  Write("clients/a.pub", a.public_key + "\n", 0644);
  Write("clients/b.pub", b.public_key + "\n", 0644);
  Write("clients/b.key", NewPair().secret_key + "\n", 0600);  // ignored
  Write("clients/README", "not a key\n", 0644);              // ignored
  auto keys = LoadCurvePublicKeys(dir_ + "/clients", "curve-clients");
  ASSERT_TRUE(keys.ok()) << keys.status().ToString();
  EXPECT_EQ(*keys, (std::set<std::string>{a.public_key, b.public_key}));
}

TEST_F(CurveKeyFileTest, AllowlistErrorsNameFileAndLine) {
  const Pair a = NewPair();
  auto bad = LoadCurvePublicKeys(Write("bad.txt", a.public_key + "\nnot-a-key\n", 0644), "curve-clients");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("bad.txt:2"), std::string::npos) << bad.status().message();
  // Nobody could connect with an empty list.
  EXPECT_FALSE(LoadCurvePublicKeys(Write("empty.txt", "# none yet\n", 0644), "curve-clients").ok());
  std::filesystem::create_directories(dir_ + "/none");
  ::chmod((dir_ + "/none").c_str(), 0755);
  EXPECT_FALSE(LoadCurvePublicKeys(dir_ + "/none", "curve-clients").ok());
  EXPECT_EQ(LoadCurvePublicKeys(dir_ + "/missing", "curve-clients").status().code(),
            StatusCode::kNotFound);
}

TEST_F(CurveKeyFileTest, AllowlistWritableByOthersIsRefused) {
  const Pair a = NewPair();
  const std::string path = Write("open.txt", a.public_key + "\n", 0666);
  auto keys = LoadCurvePublicKeys(path, "curve-clients");
  ASSERT_FALSE(keys.ok());
  EXPECT_NE(keys.status().message().find("0666"), std::string::npos) << keys.status().message();
  std::filesystem::create_directories(dir_ + "/open");
  ::chmod((dir_ + "/open").c_str(), 0777);
  Write("open/a.pub", a.public_key + "\n", 0644);
  EXPECT_FALSE(LoadCurvePublicKeys(dir_ + "/open", "curve-clients").ok());
  ::chmod((dir_ + "/open").c_str(), 0755);
  EXPECT_TRUE(LoadCurvePublicKeys(dir_ + "/open", "curve-clients").ok());
  ::chmod((dir_ + "/open/a.pub").c_str(), 0664);
  EXPECT_FALSE(LoadCurvePublicKeys(dir_ + "/open", "curve-clients").ok());
}

TEST_F(CurveKeyFileTest, LoadCurveSecurityReadsEverySetting) {
  const Pair server = NewPair(), client = NewPair(), admin = NewPair();
  DaemonConfig c;
  c.curve_secret_key_file = Write("d.key", server.secret_key + "\n", 0600);
  c.curve_clients = Write("c.pub", client.public_key + "\n", 0644);
  c.control_admin_keys = Write("a.pub", admin.public_key + "\n", 0644);
  auto s = LoadCurveSecurity(c);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->server.public_key, server.public_key);
  EXPECT_EQ(s->clients, std::set<std::string>{client.public_key});
  EXPECT_EQ(s->admins, std::set<std::string>{admin.public_key});
  c.control_admin_keys = dir_ + "/nope";
  EXPECT_NE(LoadCurveSecurity(c).status().message().find("control-admin-keys"), std::string::npos);
  EXPECT_FALSE(LoadCurveSecurity(DaemonConfig{}).ok());
}

}  // namespace
}  // namespace mend::server
