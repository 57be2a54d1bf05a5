// The C API's remote side: a connection handle owns a ReconnectingClient and the one thread that
// uses it (the client is not thread-safe). Requests from the caller's thread are queued to that
// thread and waited for; frames go the other way into one latest-frame slot per subscription,
// which inbetween_poll copies out under a lock held only for the copy.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <deque>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "boundary.h"
#include "inbetween/client/reconnecting_client.h"
#include "inbetween/inbetween.h"

using namespace inbetween;
using namespace inbetween::capi;

namespace {

// How long the connection's thread waits for a frame before it looks at its request queue again:
// the most a request waits for the thread while the connection is up.
constexpr client::Duration kFrameWait{5};
// While the server is lost, how long each round of reconnecting (with the client's back-off)
// runs before the thread looks at its request queue.
constexpr client::Duration kRepairWait{1000};

struct Slot {
  std::shared_ptr<const client::SubscriptionInfo> info;
  client::Frame latest;
  bool fresh = false;
};

}  // namespace

struct inbetween_connection {
  explicit inbetween_connection(client::ReconnectingClient c) : client(std::move(c)) {}

  // Used by `thread` only.
  client::ReconnectingClient client;
  // The caller's thread only: what the last inbetween_list_clips returned.
  std::vector<client::ClipInfo> listed;

  std::mutex mutex;  // guards everything below
  std::deque<std::function<void()>> requests;
  std::map<std::uint32_t, Slot> slots;  // by subscription handle
  std::string lost;                     // why the connection is gone for good, once it is
  std::uint64_t reconnects = 0;

  std::atomic<bool> stop{false};
  std::thread thread;

  // Runs request on the connection's thread and waits for it to finish.
  // Its error message, kept for inbetween_last_error() on the connection's thread, is moved to
  // the caller's.
  inbetween_status run(std::function<inbetween_status()> request) {
    std::string message;
    std::packaged_task<inbetween_status()> task([&request, &message]() {
      const inbetween_status status = guarded([&]() { return request(); });
      if (status != INBETWEEN_OK) message = last_error();
      return status;
    });
    std::future<inbetween_status> done = task.get_future();
    {
      std::lock_guard lock(mutex);
      requests.emplace_back([&task] { task(); });
    }
    const inbetween_status status = done.get();
    if (status != INBETWEEN_OK) last_error() = std::move(message);
    return status;
  }

  void serve() {
    while (!stop.load(std::memory_order_relaxed)) {
      std::deque<std::function<void()>> pending;
      {
        std::lock_guard lock(mutex);
        pending.swap(requests);
      }
      for (auto& request : pending) request();
      const bool up = client.client().is_open();
      Result<client::HandleFrame> frame = client.next_frame(up ? kFrameWait : kRepairWait);
      std::lock_guard lock(mutex);
      reconnects = client.reconnects();
      if (frame) {
        Slot& slot = slots[frame->handle];
        slot.info = frame->frame.subscription;
        std::swap(slot.latest, frame->frame);  // the old frame's arrays are freed here, not
        slot.fresh = true;                     // on the caller's thread
      } else if (client.gave_up()) {
        lost = frame.error().message;
      } else if (!lost.empty() && client.client().is_open()) {
        lost.clear();  // a later round reconnected after all
      }
      // Any other error is a timeout (no frame in kFrameWait) or a notice about one subscription
      // (the server ended it): the stream goes on.
    }
  }
};

namespace {

inbetween_status request_error(inbetween_connection& c, const Error& error) {
  if (c.client.client().last_server_error()) return fail(INBETWEEN_ERROR_SERVER, error.message);
  if (!c.client.client().is_open()) return fail(INBETWEEN_ERROR_CONNECTION, error.message);
  return fail(INBETWEEN_ERROR_TIMEOUT, error.message);
}

// The subscription's current description, or null (then an error has been set).
std::shared_ptr<const client::SubscriptionInfo> find_info(inbetween_connection* c,
                                                          std::uint32_t subscription) {
  if (!c) {
    fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "connection is NULL");
    return nullptr;
  }
  std::lock_guard lock(c->mutex);
  auto it = c->slots.find(subscription);
  if (it == c->slots.end() || !it->second.info) {
    fail(INBETWEEN_ERROR_NOT_FOUND, "no subscription ", subscription, " on this connection");
    return nullptr;
  }
  return it->second.info;
}

}  // namespace

extern "C" {

inbetween_status inbetween_connect(const char* host_port, const inbetween_connect_options* options,
                                   inbetween_connection** out) {
  return guarded([&]() -> inbetween_status {
    if (!host_port || !out)
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "host_port or out is NULL");
    Result<client::HostPort> address = client::parse_host_port(host_port);
    if (!address) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, address.error().message);
    client::ReconnectOptions reconnect;
    reconnect.client.client_name =
        options && options->client_name ? options->client_name : "inbetween-c";
    if (options && options->connect_timeout_ms) {
      reconnect.client.connect_timeout = client::Duration(options->connect_timeout_ms);
    }
    if (options && options->request_timeout_ms) {
      reconnect.client.request_timeout = client::Duration(options->request_timeout_ms);
    }
    reconnect.max_attempts = options ? int(options->max_attempts) : 0;
    Result<client::ReconnectingClient> connected =
        client::ReconnectingClient::connect(*address, reconnect);
    if (!connected) return fail(INBETWEEN_ERROR_CONNECTION, connected.error().message);
    auto connection = std::make_unique<inbetween_connection>(std::move(*connected));
    connection->thread = std::thread([c = connection.get()] { c->serve(); });
    *out = connection.release();
    return INBETWEEN_OK;
  });
}

void inbetween_disconnect(inbetween_connection* connection) {
  if (!connection) return;
  connection->stop = true;
  if (connection->thread.joinable()) connection->thread.join();
  delete connection;
}

inbetween_status inbetween_list_clips(inbetween_connection* connection, uint32_t* count) {
  return guarded([&]() -> inbetween_status {
    if (!connection || !count)
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "connection or count is NULL");
    std::vector<client::ClipInfo> clips;
    const inbetween_status status = connection->run([&]() -> inbetween_status {
      Result<std::vector<client::ClipInfo>> listed = connection->client.client().list_clips();
      if (!listed) return request_error(*connection, listed.error());
      clips = std::move(*listed);
      return INBETWEEN_OK;
    });
    if (status != INBETWEEN_OK) return status;
    connection->listed = std::move(clips);
    *count = std::uint32_t(connection->listed.size());
    return INBETWEEN_OK;
  });
}

inbetween_status inbetween_listed_clip(inbetween_connection* connection, uint32_t index, char* name,
                                       size_t capacity, size_t* length,
                                       inbetween_remote_clip_info* info) {
  return guarded([&]() -> inbetween_status {
    if (!connection) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "connection is NULL");
    if (index >= connection->listed.size()) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "clip ", index, " is out of range (the last ",
                  "inbetween_list_clips listed ", connection->listed.size(), ")");
    }
    const client::ClipInfo& clip = connection->listed[index];
    if (info) {
      info->duration_s = clip.duration_s;
      info->start_time_s = clip.start_time_s;
      info->joint_count = clip.joint_count;
      info->float_count = clip.float_count;
    }
    if (!name && capacity == 0 && !length) return INBETWEEN_OK;
    return copy_string(clip.name, name, capacity, length);
  });
}

void inbetween_subscribe_options_init(inbetween_subscribe_options* options) {
  if (!options) return;
  *options = inbetween_subscribe_options{};
  options->space = INBETWEEN_SPACE_LOCAL;
  options->loop = INBETWEEN_LOOP_LOOP;
  options->rate = 1.0f;
}

inbetween_status inbetween_subscribe(inbetween_connection* connection,
                                     const inbetween_subscribe_options* options,
                                     uint32_t* subscription) {
  return guarded([&]() -> inbetween_status {
    if (!connection || !options || !options->clip || !subscription) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT,
                  "connection, options, options->clip or subscription is NULL");
    }
    client::SubscribeOptions subscribe;
    subscribe.clip = options->clip;
    Result<LoopMode> loop = to_loop_mode(options->loop);
    if (!loop) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, loop.error().message);
    subscribe.loop = *loop;
    if (options->space != INBETWEEN_SPACE_LOCAL && options->space != INBETWEEN_SPACE_MODEL) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "space ", int(options->space),
                  " is not INBETWEEN_SPACE_LOCAL or _MODEL");
    }
    subscribe.space =
        options->space == INBETWEEN_SPACE_MODEL ? client::Space::kModel : client::Space::kLocal;
    if (options->joint_count && !options->joints) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "joints is NULL with joint_count ",
                  options->joint_count);
    }
    for (std::uint32_t k = 0; k < options->joint_count; ++k) {
      if (!options->joints[k])
        return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "joints[", k, "] is NULL");
      subscribe.joints.emplace_back(options->joints[k]);
    }
    subscribe.send_hz = options->send_hz;
    subscribe.rate = options->rate;
    subscribe.start_time_s = options->start_time_s;
    subscribe.paused = options->paused != 0;
    return connection->run([&]() -> inbetween_status {
      Result<std::uint32_t> handle = connection->client.subscribe(subscribe);
      if (!handle) return request_error(*connection, handle.error());
      std::lock_guard lock(connection->mutex);
      connection->slots[*handle].info = connection->client.subscription(*handle);
      *subscription = *handle;
      return INBETWEEN_OK;
    });
  });
}

inbetween_status inbetween_unsubscribe(inbetween_connection* connection, uint32_t subscription) {
  return guarded([&]() -> inbetween_status {
    if (!connection) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "connection is NULL");
    return connection->run([&]() -> inbetween_status {
      Status done = connection->client.unsubscribe(subscription);
      {
        std::lock_guard lock(connection->mutex);
        connection->slots.erase(subscription);
      }
      if (!done) {
        if (done.error().message.starts_with("no subscription")) {
          return fail(INBETWEEN_ERROR_NOT_FOUND, done.error().message);
        }
        return request_error(*connection, done.error());
      }
      return INBETWEEN_OK;
    });
  });
}

inbetween_status inbetween_subscription_joint_count(inbetween_connection* connection,
                                                    uint32_t subscription, uint32_t* joint_count,
                                                    uint32_t* float_count) {
  return guarded([&]() -> inbetween_status {
    auto info = find_info(connection, subscription);
    if (!info) return INBETWEEN_ERROR_NOT_FOUND;
    if (joint_count) *joint_count = std::uint32_t(info->joints.size());
    if (float_count) *float_count = std::uint32_t(info->float_names.size());
    return INBETWEEN_OK;
  });
}

inbetween_status inbetween_subscription_joint(inbetween_connection* connection,
                                              uint32_t subscription, uint32_t joint, char* name,
                                              size_t capacity, size_t* length, int32_t* parent,
                                              inbetween_transform* rest) {
  return guarded([&]() -> inbetween_status {
    auto info = find_info(connection, subscription);
    if (!info) return INBETWEEN_ERROR_NOT_FOUND;
    if (joint >= info->joints.size()) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "joint ", joint, " is out of range (",
                  info->joints.size(), " joints)");
    }
    const std::uint32_t index = info->joints[joint];
    if (parent) {
      // The parent's position among the joints the frames carry.
      *parent = -1;
      const std::int32_t skeleton_parent = info->skeleton.parents()[index];
      for (std::size_t k = 0; k < info->joints.size(); ++k) {
        if (std::int32_t(info->joints[k]) == skeleton_parent) *parent = std::int32_t(k);
      }
    }
    if (rest) std::memcpy(rest, &info->skeleton.rest_pose()[index], sizeof(inbetween_transform));
    if (!name && capacity == 0 && !length) return INBETWEEN_OK;
    return copy_string(info->skeleton.joint_names()[index], name, capacity, length);
  });
}

inbetween_status inbetween_subscription_float_name(inbetween_connection* connection,
                                                   uint32_t subscription, uint32_t index,
                                                   char* name, size_t capacity, size_t* length) {
  return guarded([&]() -> inbetween_status {
    auto info = find_info(connection, subscription);
    if (!info) return INBETWEEN_ERROR_NOT_FOUND;
    if (index >= info->float_names.size()) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "float ", index, " is out of range (",
                  info->float_names.size(), " floats)");
    }
    return copy_string(info->float_names[index], name, capacity, length);
  });
}

inbetween_status inbetween_poll(inbetween_connection* connection, uint32_t subscription, int* fresh,
                                inbetween_frame_info* info, inbetween_transform* transforms,
                                size_t transform_capacity, float* matrices,
                                size_t matrix_float_capacity, float* floats,
                                size_t float_capacity) {
  return guarded([&]() -> inbetween_status {
    if (!connection || !fresh)
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "connection or fresh is NULL");
    std::lock_guard lock(connection->mutex);
    if (!connection->lost.empty()) return fail(INBETWEEN_ERROR_CONNECTION, connection->lost);
    auto it = connection->slots.find(subscription);
    if (it == connection->slots.end()) {
      return fail(INBETWEEN_ERROR_NOT_FOUND, "no subscription ", subscription,
                  " on this connection");
    }
    Slot& slot = it->second;
    if (!slot.fresh) {
      *fresh = 0;
      return INBETWEEN_OK;
    }
    const client::Frame& frame = slot.latest;
    if (frame.local.size() > (transforms ? transform_capacity : 0)) {
      return fail(INBETWEEN_ERROR_BUFFER_TOO_SMALL, "the frame has ", frame.local.size(),
                  " transforms; transforms holds ", transforms ? transform_capacity : 0);
    }
    if (frame.model.size() * 16 > (matrices ? matrix_float_capacity : 0)) {
      return fail(INBETWEEN_ERROR_BUFFER_TOO_SMALL, "the frame has ", frame.model.size(),
                  " matrices (16 floats each); matrices holds ",
                  matrices ? matrix_float_capacity : 0, " floats");
    }
    if (frame.floats.size() > (floats ? float_capacity : 0)) {
      return fail(INBETWEEN_ERROR_BUFFER_TOO_SMALL, "the frame has ", frame.floats.size(),
                  " floats; floats holds ", floats ? float_capacity : 0);
    }
    if (!frame.local.empty()) {
      std::memcpy(transforms, frame.local.data(), frame.local.size() * sizeof(inbetween_transform));
    }
    for (std::size_t k = 0; k < frame.model.size(); ++k) {
      std::memcpy(matrices + 16 * k, &frame.model[k][0][0], 16 * sizeof(float));
    }
    if (!frame.floats.empty()) {
      std::memcpy(floats, frame.floats.data(), frame.floats.size() * sizeof(float));
    }
    if (info) {
      info->sequence = frame.sequence;
      info->tick = frame.tick;
      info->time_ns = frame.time_ns;
      info->clip_time_s = frame.clip_time_s;
      info->joint_count = std::uint32_t(std::max(frame.local.size(), frame.model.size()));
      info->float_count = std::uint32_t(frame.floats.size());
      info->reconnects = connection->reconnects;
    }
    slot.fresh = false;
    *fresh = 1;
    return INBETWEEN_OK;
  });
}

inbetween_status inbetween_change_playback(inbetween_connection* connection, uint32_t subscription,
                                           const inbetween_playback_change* change) {
  return guarded([&]() -> inbetween_status {
    if (!connection || !change)
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "connection or change is NULL");
    client::PlaybackChange playback;
    if (change->set_paused) playback.paused = change->paused != 0;
    if (change->set_time) playback.seek_time_s = change->time_s;
    if (change->set_rate) playback.rate = change->rate;
    return connection->run([&]() -> inbetween_status {
      Result<client::PlaybackState> state =
          connection->client.change_playback(subscription, playback);
      if (!state) {
        if (state.error().message.starts_with("no subscription")) {
          return fail(INBETWEEN_ERROR_NOT_FOUND, state.error().message);
        }
        return request_error(*connection, state.error());
      }
      return INBETWEEN_OK;
    });
  });
}

}  // extern "C"
