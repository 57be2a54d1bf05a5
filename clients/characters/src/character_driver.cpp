#include "inbetween/characters/character_driver.h"

#include <algorithm>
#include <cmath>

namespace inbetween::characters {

namespace {
double seconds_of(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}
}  // namespace

Result<CharacterDriver> CharacterDriver::start(client::Client& client,
                                               const CharacterOptions& options) {
  if (options.clips.empty() && options.states.empty()) {
    return make_error("no clips or states to drive characters with");
  }
  if (!(options.delay_s >= 0.0)) return make_error("the playout delay must not be negative");
  if (!options.states.empty()) return start_state_machines(client, options);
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

Result<CharacterDriver> CharacterDriver::start_state_machines(client::Client& client,
                                                              const CharacterOptions& options) {
  if (options.characters == 0) return make_error("a state machine needs at least one character");
  if (!(options.crossfade_s >= 0.0 && std::isfinite(options.crossfade_s))) {
    return make_error("the crossfade must last a finite time >= 0 s");
  }
  for (const CharacterState& state : options.states) {
    if (!(state.hold_s > 0.0 && std::isfinite(state.hold_s))) {
      return make_error("state '", state.clip, "' must last a finite time > 0 s");
    }
  }
  CharacterDriver driver(client, options);
  for (std::size_t k = 0; k < options.characters; ++k) {
    const std::size_t state = k % options.states.size();
    client::SubscribeOptions subscribe;
    client::CompositionLayer layer;
    layer.clip = options.states[state].clip;
    subscribe.composition.push_back(std::move(layer));
    Result<std::shared_ptr<const client::SubscriptionInfo>> sub = client.subscribe(subscribe);
    if (!sub) {
      return make_error("character ", k + 1, " (", options.states[state].clip,
                        "): ", sub.error().message);
    }
    const std::size_t joints = (*sub)->joints.size();
    Character c{options.states[state].clip, *sub,
                InterpolationBuffer(joints, options.buffer_frames), std::vector<Transform>(joints)};
    c.machine_state = state;
    driver.characters_.push_back(std::move(c));
  }
  return driver;
}

Status CharacterDriver::advance_states() {
  const std::vector<CharacterState>& states = options_.states;
  for (Character& c : characters_) {
    if (c.buffer.stats().frames_received == 0) continue;  // no composition time seen yet
    if (c.latest_time_s < c.state_since_s + states[c.machine_state].hold_s) continue;
    const std::size_t next = (c.machine_state + 1) % states.size();
    client::CompositionLayer layer;
    layer.clip = states[next].clip;
    Result<client::CompositionState> changed = client_->change_composition(
        c.subscription->id, client::CompositionChange::crossfade_to(
                                std::move(layer), options_.crossfade_s, options_.smoothstep,
                                /*restart=*/true));
    if (!changed) {
      return make_error("crossfade to '", states[next].clip, "': ", changed.error().message);
    }
    c.transitions.push_back({c.machine_state, next, *changed});
    c.machine_state = next;
    c.state_since_s = changed->time_s;
    c.clip = states[next].clip;
  }
  return {};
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
        c->latest_time_s = std::max(c->latest_time_s, e.frame.clip_time_s);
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
  if (!options_.states.empty()) {
    if (Status advanced = advance_states(); !advanced) return advanced;
  }
  if (!clock_.valid()) return {};
  playout_time_s_ = clock_.server_now(seconds_of(local_time)) - options_.delay_s;
  for (Character& c : characters_) {
    c.state = c.buffer.sample(playout_time_s_, c.pose, &c.clip_time_s);
  }
  return {};
}

}  // namespace inbetween::characters
