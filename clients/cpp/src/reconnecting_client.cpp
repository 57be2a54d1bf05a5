#include "inbetween/client/reconnecting_client.h"

#include <algorithm>
#include <thread>

namespace inbetween::client {

using Clock = std::chrono::steady_clock;

Result<ReconnectingClient> ReconnectingClient::connect(const HostPort& address,
                                                       const ReconnectOptions& options) {
  Result<Client> client = Client::connect(address, options.client);
  if (!client) return client.error();
  return ReconnectingClient(address, options, std::move(*client));
}

Result<std::uint32_t> ReconnectingClient::subscribe(const SubscribeOptions& options) {
  Result<std::shared_ptr<const SubscriptionInfo>> sub = client_->subscribe(options);
  if (!sub) return sub.error();
  const std::uint32_t handle = next_handle_++;
  subscriptions_[handle] = Subscription{options, (*sub)->id, std::nullopt};
  return handle;
}

Status ReconnectingClient::unsubscribe(std::uint32_t handle) {
  auto it = subscriptions_.find(handle);
  if (it == subscriptions_.end()) return make_error("no subscription with handle ", handle);
  const std::uint32_t server_id = it->second.server_id;
  subscriptions_.erase(it);
  if (!client_->is_open()) return {};  // nothing to undo on a dead connection
  return client_->unsubscribe(server_id);
}

Result<PlaybackState> ReconnectingClient::change_playback(std::uint32_t handle,
                                                          const PlaybackChange& change) {
  auto it = subscriptions_.find(handle);
  if (it == subscriptions_.end()) return make_error("no subscription with handle ", handle);
  Result<PlaybackState> state = client_->change_playback(it->second.server_id, change);
  if (!state) return state.error();
  Subscription& sub = it->second;
  sub.options.paused = state->paused;
  sub.options.rate = state->rate;
  if (change.seek_time_s) sub.last_clip_time_s = *change.seek_time_s;
  return state;
}

std::shared_ptr<const SubscriptionInfo> ReconnectingClient::subscription(
    std::uint32_t handle) const {
  auto it = subscriptions_.find(handle);
  if (it == subscriptions_.end() || !client_) return nullptr;
  return client_->subscription(it->second.server_id);
}

Status ReconnectingClient::repair(Clock::time_point deadline) {
  Duration backoff = options_.initial_backoff;
  std::string last_error = "the connection was lost";
  for (int attempt = 1;; ++attempt) {
    gave_up_ = options_.max_attempts > 0 && attempt > options_.max_attempts;
    if (gave_up_) {
      return make_error("gave up reconnecting to ", address_.host, ":", address_.port, " after ",
                        options_.max_attempts, " attempts: ", last_error);
    }
    if (Clock::now() >= deadline) {
      return make_error("could not reconnect to ", address_.host, ":", address_.port,
                        " in time: ", last_error);
    }
    Result<Client> client = Client::connect(address_, options_.client);
    if (client) {
      client_.emplace(std::move(*client));
      bool all = true;
      for (auto& [handle, sub] : subscriptions_) {
        SubscribeOptions again = sub.options;
        // Resume where the stream stopped rather than at the original start.
        if (sub.last_clip_time_s) again.start_time_s = *sub.last_clip_time_s;
        Result<std::shared_ptr<const SubscriptionInfo>> info = client_->subscribe(again);
        if (!info) {
          if (client_->is_open()) return info.error();  // refused: retrying will not help
          last_error = info.error().message;
          all = false;
          break;
        }
        sub.server_id = (*info)->id;
      }
      if (all) {
        ++reconnects_;
        return {};
      }
    } else {
      last_error = client.error().message;
    }
    std::this_thread::sleep_for(std::min(backoff, std::chrono::duration_cast<Duration>(
                                                      deadline - Clock::now())));
    backoff = std::min(backoff * 2, options_.max_backoff);
  }
}

Result<HandleFrame> ReconnectingClient::next_frame(Duration timeout) {
  const Clock::time_point deadline = Clock::now() + timeout;
  for (;;) {
    if (!client_->is_open()) {
      if (Status s = repair(deadline); !s) return s.error();
    }
    const auto left = std::max(Duration(0),
                               std::chrono::duration_cast<Duration>(deadline - Clock::now()));
    Result<Frame> frame = client_->next_frame(left);
    if (!frame) {
      if (!client_->is_open()) continue;  // lost: repair and go on
      return frame.error();
    }
    for (auto& [handle, sub] : subscriptions_) {
      if (sub.server_id == frame->subscription->id) {
        sub.last_clip_time_s = frame->clip_time_s;
        return HandleFrame{handle, std::move(*frame)};
      }
    }
    // A frame of a subscription no longer tracked (unsubscribed meanwhile): skip it.
  }
}

}  // namespace inbetween::client
