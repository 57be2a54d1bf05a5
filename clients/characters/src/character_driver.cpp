#include "inbetween/characters/character_driver.h"

namespace inbetween::characters {

namespace {
double seconds_of(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}
}  // namespace

Result<CharacterDriver> CharacterDriver::start(client::Client& client,
                                               const CharacterOptions& options) {
  if (options.clips.empty()) return make_error("no clips to drive characters with");
  if (!(options.delay_s >= 0.0)) return make_error("the playout delay must not be negative");
  CharacterDriver driver(client, options);
  for (const std::string& clip : options.clips) {
    client::SubscribeOptions subscribe;
    subscribe.clip = clip;
    Result<std::shared_ptr<const client::SubscriptionInfo>> sub = client.subscribe(subscribe);
    if (!sub) return make_error("character '", clip, "': ", sub.error().message);
    const std::size_t joints = (*sub)->joints.size();
    driver.characters_.push_back(Character{clip, *sub,
                                           InterpolationBuffer(joints, options.buffer_frames),
                                           std::vector<Transform>(joints)});
  }
  return driver;
}

Character* CharacterDriver::find(std::uint32_t subscription_id) {
  for (Character& c : characters_) {
    if (c.subscription->id == subscription_id) return &c;
  }
  return nullptr;
}

Status CharacterDriver::update(std::chrono::steady_clock::time_point local_time) {
  for (;;) {
    Result<std::optional<client::Event>> event = client_->next_event(client::Duration(0));
    if (!event) return event.error();
    if (!*event) break;
    const client::Event& e = **event;
    switch (e.kind) {
      case client::Event::Kind::kFrame: {
        Character* c = find(e.frame.subscription->id);
        if (!c || e.frame.local.size() != c->buffer.joint_count()) break;
        const double server_time_s = double(e.frame.time_ns) * 1e-9;
        // The receive time is now: frames were read off the socket inside next_event().
        clock_.observe(server_time_s, seconds_of(std::chrono::steady_clock::now()));
        c->buffer.push({e.frame.sequence, server_time_s, e.frame.clip_time_s, e.frame.local});
        break;
      }
      case client::Event::Kind::kResubscribed: {
        // A reload changed the skeleton: start this character's buffer afresh.
        Character* c = find(e.subscription->id);
        if (!c) break;
        c->subscription = e.subscription;
        const std::size_t joints = e.subscription->joints.size();
        c->buffer = InterpolationBuffer(joints, options_.buffer_frames);
        c->pose.assign(joints, Transform{});
        break;
      }
      case client::Event::Kind::kSubscriptionEnded:
      case client::Event::Kind::kServerError:
        if (e.error.fatal || e.kind == client::Event::Kind::kSubscriptionEnded) {
          return make_error("server: ", e.error.message);
        }
        break;
    }
  }
  if (!clock_.valid()) return {};
  playout_time_s_ = clock_.server_now(seconds_of(local_time)) - options_.delay_s;
  for (Character& c : characters_) {
    c.state = c.buffer.sample(playout_time_s_, c.pose, &c.clip_time_s);
  }
  return {};
}

}  // namespace inbetween::characters
