// /metrics, /healthz and /readyz of a real server on loopback ports: counters move while a client
// streams, errors are counted by code, readiness follows the library and the shutdown drain.
#include <gtest/gtest.h>

#include <string>

#include "metrics/prometheus_text.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

server::ServerConfig with_http(server::ServerConfig config = test_config()) {
  config.http = true;
  config.http_port = 0;
  return config;
}

struct HttpResponse {
  int status = 0;  // 0: no response
  std::string head;
  std::string body;
};

// One GET on a fresh connection (Connection: close), read until the server closes; bounded by
// the socket's deadlines.
HttpResponse http_get(std::uint16_t port, const std::string& path) {
  RawSocket socket(port);
  HttpResponse response;
  if (!socket.connected()) return response;
  const std::string request =
      "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  socket.send(std::span(reinterpret_cast<const std::uint8_t*>(request.data()), request.size()));
  std::string all;
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (std::chrono::steady_clock::now() < deadline) {
    const std::vector<std::uint8_t> got = socket.receive_exactly(1 << 16, 100ms);
    all.append(got.begin(), got.end());
    if (got.empty() && socket.closed_by_peer(0ms)) break;
  }
  const std::size_t end = all.find("\r\n\r\n");
  if (!all.starts_with("HTTP/1.1 ") || end == std::string::npos) return response;
  response.status = std::stoi(all.substr(9, 3));
  response.head = all.substr(0, end);
  response.body = all.substr(end + 4);
  return response;
}

double scraped(const PromText& text, const std::string& name,
               const std::map<std::string, std::string>& labels = {}) {
  const std::optional<double> v = text.value(name, labels);
  EXPECT_TRUE(v.has_value()) << name;
  return v.value_or(-1.0);
}

PromText scrape(std::uint16_t port) {
  const HttpResponse r = http_get(port, "/metrics");
  EXPECT_EQ(r.status, 200) << r.head;
  PromText text = parse_prom_text(r.body);
  EXPECT_TRUE(text.errors.empty()) << ::testing::PrintToString(text.errors);
  return text;
}

TEST(MetricsEndpoint, CountersMoveWhileAClientStreams) {
  TestServer server(server::ClipLibrary::demo(), with_http());
  ASSERT_TRUE(server.ok());
  const std::uint16_t http = server.server().http_port();

  const HttpResponse first = http_get(http, "/metrics");
  ASSERT_EQ(first.status, 200);
  EXPECT_NE(first.head.find("\r\nContent-Type: text/plain; version=0.0.4; charset=utf-8"),
            std::string::npos)
      << first.head;
  const PromText before = parse_prom_text(first.body);
  EXPECT_EQ(scraped(before, "inbetween_subscriptions"), 0);
  EXPECT_EQ(scraped(before, "inbetween_clips"), double(server.server().snapshot().clips));

  client::Client client = server.connect();
  client::SubscribeOptions walk;
  walk.clip = "DemoRig/walk";
  ASSERT_TRUE(client.subscribe(walk).ok());
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(client.next_frame(3s).ok());
  ASSERT_TRUE(server.wait_for([](const server::ServerSnapshot& s) { return s.frames_sent >= 10; }));

  const PromText during = scrape(http);
  EXPECT_EQ(scraped(during, "inbetween_subscriptions"), 1);
  EXPECT_EQ(scraped(during, "inbetween_connections"), 1);
  EXPECT_GT(scraped(during, "inbetween_joints_per_tick"), 0);
  const double frames_1 = scraped(during, "inbetween_frames_sent_total");
  EXPECT_GT(frames_1, scraped(before, "inbetween_frames_sent_total"));
  EXPECT_GE(frames_1, 10);
  EXPECT_GT(scraped(during, "inbetween_sent_bytes_total"),
            scraped(before, "inbetween_sent_bytes_total"));
  // One snapshot: every tick is in the histogram, none is missing from it.
  EXPECT_EQ(scraped(during, "inbetween_tick_duration_seconds_count"),
            scraped(during, "inbetween_ticks_total"));
  EXPECT_EQ(scraped(during, "inbetween_tick_duration_seconds_bucket", {{"le", "+Inf"}}),
            scraped(during, "inbetween_ticks_total"));
  EXPECT_GT(scraped(during, "inbetween_tick_duration_seconds_sum"), 0);

  for (int i = 0; i < 10; ++i) ASSERT_TRUE(client.next_frame(3s).ok());
  ASSERT_TRUE(server.wait_for(
      [&](const server::ServerSnapshot& s) { return double(s.frames_sent) > frames_1; }));
  const PromText after = scrape(http);
  EXPECT_GT(scraped(after, "inbetween_frames_sent_total"), frames_1);
  EXPECT_GT(scraped(after, "inbetween_ticks_total"), scraped(during, "inbetween_ticks_total"));
}

TEST(MetricsEndpoint, ErrorsAreCountedByCode) {
  TestServer server(server::ClipLibrary::demo(), with_http());
  ASSERT_TRUE(server.ok());
  client::Client client = server.connect();
  for (const char* clip : {"DemoRig/nope", "Nothing/here"}) {
    client::SubscribeOptions options;
    options.clip = clip;
    ASSERT_FALSE(client.subscribe(options).ok());
    ASSERT_TRUE(client.last_server_error().has_value());
    EXPECT_EQ(client.last_server_error()->code, protocol::ErrorCode::UnknownClip);
  }
  // A second client sends garbage: a fatal MalformedMessage.
  RawSocket raw(server.port());
  ASSERT_TRUE(raw.connected());
  const std::vector<std::uint8_t> garbage = {16, 0, 0, 0,  1,  2,  3,  4,  5,  6,
                                             7,  8, 9, 10, 11, 12, 13, 14, 15, 16};
  raw.send(garbage);
  EXPECT_FALSE(raw.receive_message().empty());  // the error
  const std::uint16_t http = server.server().http_port();
  const auto deadline = std::chrono::steady_clock::now() + 3s;
  PromText text;
  do {
    text = scrape(http);
    if (text.value("inbetween_errors_total", {{"code", "MalformedMessage"}}) == 1.0 &&
        text.value("inbetween_errors_total", {{"code", "UnknownClip"}}) == 2.0) {
      break;
    }
    std::this_thread::sleep_for(20ms);
  } while (std::chrono::steady_clock::now() < deadline);
  EXPECT_EQ(scraped(text, "inbetween_errors_total", {{"code", "UnknownClip"}}), 2);
  EXPECT_EQ(scraped(text, "inbetween_errors_total", {{"code", "MalformedMessage"}}), 1);
  EXPECT_EQ(scraped(text, "inbetween_errors_total", {{"code", "BadRate"}}), 0);
}

TEST(HealthEndpoints, ReadyWithClipsHealthyAlways) {
  TestServer server(server::ClipLibrary::demo(), with_http());
  ASSERT_TRUE(server.ok());
  const std::uint16_t http = server.server().http_port();
  const HttpResponse health = http_get(http, "/healthz");
  EXPECT_EQ(health.status, 200);
  EXPECT_EQ(health.body, "ok\n");
  const HttpResponse ready = http_get(http, "/readyz");
  EXPECT_EQ(ready.status, 200);
  EXPECT_EQ(ready.body, "ready\n");
}

TEST(HealthEndpoints, NotReadyWithoutClips) {
  TestServer server(server::ClipLibrary(), with_http());
  ASSERT_TRUE(server.ok());
  const std::uint16_t http = server.server().http_port();
  EXPECT_EQ(http_get(http, "/healthz").status, 200);
  const HttpResponse ready = http_get(http, "/readyz");
  EXPECT_EQ(ready.status, 503);
  EXPECT_EQ(ready.body, "not ready: the library has no clip to serve\n");
}

TEST(HealthEndpoints, ReadyzGoes503FirstDuringTheShutdownDrain) {
  server::ServerConfig config = with_http();
  // A client that never closes keeps the drain open for the linger timeout.
  config.linger_timeout = 2s;
  TestServer server(server::ClipLibrary::demo(), config);
  ASSERT_TRUE(server.ok());
  const std::uint16_t http = server.server().http_port();
  RawSocket lingering(server.port());
  ASSERT_TRUE(lingering.connected());
  ASSERT_TRUE(server.wait_for([](const server::ServerSnapshot& s) { return s.connections == 1; }));
  ASSERT_EQ(http_get(http, "/readyz").status, 200);

  const auto stopped_at = std::chrono::steady_clock::now();
  server.server().stop();
  const HttpResponse ready = http_get(http, "/readyz");
  const HttpResponse health = http_get(http, "/healthz");
  const HttpResponse metrics = http_get(http, "/metrics");
  // All three answered inside the drain, not after it.
  EXPECT_LT(std::chrono::steady_clock::now() - stopped_at, 1500ms);
  EXPECT_EQ(ready.status, 503);
  EXPECT_EQ(ready.body, "not ready: the server is shutting down\n");
  EXPECT_EQ(health.status, 200);
  EXPECT_EQ(metrics.status, 200);
  // The lingering client got its ShuttingDown error; the counter says so.
  EXPECT_EQ(
      parse_prom_text(metrics.body).value("inbetween_errors_total", {{"code", "ShuttingDown"}}),
      1.0);
  EXPECT_FALSE(lingering.receive_message().empty());
  // A WebSocket is refused while draining.
  RawSocket upgrade(http);
  const std::string ws =
      "GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
      "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";
  upgrade.send(std::span(reinterpret_cast<const std::uint8_t*>(ws.data()), ws.size()));
  const std::vector<std::uint8_t> answer = upgrade.receive_exactly(12, 3s);
  EXPECT_EQ(std::string(answer.begin(), answer.end()), "HTTP/1.1 503");

  // When the drain is over the server stops, and the HTTP port with it.
  server.stop();
  EXPECT_EQ(http_get(http, "/healthz").status, 0);
}

}  // namespace
}  // namespace inbetween::testing
