// End to end over TLS: a server with a self-signed certificate (made with
// the openssl command at test time; skipped when it is absent) answers a
// client that trusts that certificate, and refuses a plaintext client.
#include <cstdlib>

#include "e2e/e2e_support.h"

namespace lanercnn::testing {
namespace {

TEST(TlsE2E, TlsClientsWorkAndPlaintextClientsDoNot) {
  if (std::system("openssl version > /dev/null 2>&1") != 0) GTEST_SKIP() << "no openssl command";
  const auto dir = MakeTempDir("tls_e2e");
  const std::string key = (dir / "key.pem").string(), cert = (dir / "cert.pem").string();
  const std::string make =
      "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
      "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " +
      key + " -out " + cert + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(make.c_str()), 0);
  server::ServerConfig config = TestConfig(dir);
  config.tls.cert_file = cert;
  config.tls.key_file = key;
  auto ts = StartTestServer(config, dir);
  ASSERT_NE(ts, nullptr);

  client::ClientOptions tls = ts->ClientOptionsFor();
  tls.tls_ca_file = cert;
  client::Client secure(tls);
  auto health = secure.CheckHealth();
  ASSERT_TRUE(health.ok()) << health.error.ToString();
  EXPECT_EQ(health.value, client::Health::kServing);
  ASSERT_TRUE(secure.IngestMapFile(DemoMapPath()).ok());
  EXPECT_TRUE(secure.Predict(DemoRequest()).ok());

  client::ClientOptions plain = ts->ClientOptionsFor();
  plain.timeout_seconds = 5;
  client::Client insecure(plain);
  EXPECT_FALSE(insecure.GetServerStatus().ok());
}

}  // namespace
}  // namespace lanercnn::testing
