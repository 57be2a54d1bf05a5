// BVH files in the pose server's clip library: picked up by the directory scan beside glTF files,
// named FILE-STEM/FILE-STEM (the one clip of a BVH file is named after the file), loaded with the
// library's options (the unit scale), and served to a client over a real loopback socket.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include "inbetween/client/client.h"
#include "inbetween/server/clip_library.h"
#include "inbetween/server/server.h"
#include "bvh/walk_bvh.h"
#include "support/temp_dir.h"

namespace inbetween {
namespace {

server::ClipLibrary load_walk(const testing::TempDir& dir, std::vector<std::string>& problems) {
  dir.write("walk.bvh", kWalk);
  dir.write("notes.txt", "not an animation");
  loader::LoadOptions options;
  options.bvh.scale = 0.5f;
  return server::ClipLibrary::load({dir.path()}, problems, options);
}

TEST(BvhLibrary, TheDirectoryScanLoadsBvhFilesWithTheLibrarysOptions) {
  const testing::TempDir dir("bvh_library");
  std::vector<std::string> problems;
  const server::ClipLibrary library = load_walk(dir, problems);
  EXPECT_TRUE(problems.empty()) << ::testing::PrintToString(problems);
  ASSERT_EQ(library.size(), 1u);
  const auto clip = library.find("walk/walk");
  ASSERT_NE(clip, nullptr);
  EXPECT_FLOAT_EQ(clip->clip().duration(), 1.0f);
  EXPECT_EQ(clip->skeleton().rest_pose()[0].translation, glm::vec3(0, 0.5f, 0));  // OFFSET × 0.5
  EXPECT_EQ(library.load_options().bvh.scale, 0.5f);  // what a reload will load with

  // A broken BVH is reported with its line and skipped.
  dir.write("broken.bvh", kWalk.substr(0, kWalk.size() - 3));
  problems.clear();
  const server::ClipLibrary again = load_walk(dir, problems);
  EXPECT_EQ(again.size(), 1u);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_NE(problems[0].find("broken.bvh line 15: frame 2 has 3 values"), std::string::npos)
      << problems[0];
}

TEST(BvhLibrary, AClientReceivesTheScaledMotion) {
  const testing::TempDir dir("bvh_serve");
  std::vector<std::string> problems;
  server::ServerConfig config;
  config.port = 0;
  auto created = server::Server::create(std::move(config), load_walk(dir, problems));
  ASSERT_TRUE(created.ok()) << created.error().message;
  std::unique_ptr<server::Server> server = std::move(*created);
  std::thread thread([&server] { server->run(); });
  struct StopOnExit {
    server::Server& server;
    std::thread& thread;
    ~StopOnExit() {
      server.stop();
      thread.join();
    }
  } stop{*server, thread};

  Result<client::Client> client =
      client::Client::connect("127.0.0.1:" + std::to_string(server->port()));
  ASSERT_TRUE(client.ok()) << client.error().message;
  client::SubscribeOptions subscribe;
  subscribe.clip = "walk/walk";
  subscribe.start_time_s = 0.5;
  subscribe.paused = true;  // every frame at clip time 0.5
  ASSERT_TRUE(client->subscribe(subscribe).ok());
  Result<client::Frame> frame = client->next_frame(std::chrono::milliseconds(5000));
  ASSERT_TRUE(frame.ok()) << frame.error().message;
  ASSERT_EQ(frame->local.size(), 1u);
  EXPECT_DOUBLE_EQ(frame->clip_time_s, 0.5);
  // Halfway between (1, 2, 3) and (3, 2, 1), times 0.5; 45° about Z: (0, 0, sin 22.5°, cos 22.5°).
  const Transform& hips = frame->local[0];
  EXPECT_NEAR(hips.translation.x, 1.0f, 1e-6f);
  EXPECT_NEAR(hips.translation.y, 1.0f, 1e-6f);
  EXPECT_NEAR(hips.translation.z, 1.0f, 1e-6f);
  EXPECT_NEAR(std::abs(hips.rotation.z), 0.38268343f, 1e-5f);
  EXPECT_NEAR(std::abs(hips.rotation.w), 0.92387953f, 1e-5f);
}

}  // namespace
}  // namespace inbetween
