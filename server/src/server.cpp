#include "inbetween/server/server.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <csignal>

#include "inbetween/log_escape.h"
#include "inbetween/server/frame_encoder.h"
#include "nats_node.h"
#include "server_impl.h"

namespace inbetween::server {

namespace {

// How often housekeeping checks deadlines; timeouts are honoured to within this.
constexpr std::chrono::milliseconds kHousekeepingPeriod{20};
// A tick samples and encodes this many frames (groups of subscribers) at a time: enough to
// amortise a batch pass, few enough that their poses are still in cache when they are encoded.
constexpr std::size_t kTickChunk = 64;

Status check_config(const ServerConfig& c) {
  if (!std::isfinite(c.tick_hz) || c.tick_hz <= 0.0 || c.tick_hz > 10000.0) {
    return make_error("tick rate must be in (0, 10000] Hz, got ", c.tick_hz);
  }
  if (c.threads < 1 || c.threads > 256) {
    return make_error("threads must be in [1, 256], got ", c.threads);
  }
  if (c.max_connections < 1) return make_error("max_connections must be at least 1");
  if (c.max_connections_per_peer < 1) {
    return make_error("max_connections_per_peer must be at least 1");
  }
  if (c.max_subscriptions < 1 || c.max_subscriptions_per_peer < 1) {
    return make_error("subscription limits must be at least 1");
  }
  for (const double budget :
       {c.max_joints_per_tick, c.max_joints_per_tick_per_peer, c.max_bytes_per_second_per_peer}) {
    if (!std::isfinite(budget) || budget <= 0.0) {
      return make_error("budgets must be positive and finite, got ", budget);
    }
  }
  if (c.request_timeout.count() <= 0) return make_error("request_timeout must be positive");
  if (c.max_subscriptions_per_connection < 1) {
    return make_error("max_subscriptions_per_connection must be at least 1");
  }
  if (c.max_message_bytes < 64) {
    return make_error("max_message_bytes must be at least 64, got ", c.max_message_bytes);
  }
  if (c.max_queued_replies < 1) return make_error("max_queued_replies must be at least 1");
  if (c.max_write_batch_bytes < 1) return make_error("max_write_batch_bytes must be at least 1");
  if (!c.tcp && c.nats_servers.empty()) {
    return make_error("a server without a TCP port (--listen off) needs a NATS cluster (--nats) "
                      "for its clients to reach it");
  }
  return {};
}

}  // namespace

Server::Impl::Impl(ServerConfig config_in, ClipLibrary library_in)
    : config(std::move(config_in)),
      log(config.logger ? config.logger : spdlog::default_logger()),
      library(std::move(library_in)),
      evaluator(config.threads),
      encode_scratch(evaluator.threads()) {
  for (std::size_t t = 1; t < evaluator.threads(); ++t) {
    encode_pools.push_back(std::make_unique<BufferPool>());
  }
}

Server::Impl::~Impl() = default;

bool Server::Impl::ticking() const { return !stopping || (nats && nats->busy()); }

Clock::time_point Server::Impl::tick_time(std::uint64_t n) const {
  // From the tick number, never by accumulating periods: the schedule cannot drift.
  const double offset_ns = std::round(double(n) * 1e9 / config.tick_hz);
  return start + std::chrono::nanoseconds(std::int64_t(offset_ns));
}

std::uint64_t Server::Impl::tick_at(Clock::time_point t) const {
  if (t <= start) return 0;
  const double elapsed_s = std::chrono::duration<double>(t - start).count();
  auto n = std::uint64_t(std::floor(elapsed_s * config.tick_hz));
  // Guard the rounding at interval edges: tick n's instant is never after t.
  while (n > 0 && tick_time(n) > t) --n;
  while (tick_time(n + 1) <= t) ++n;
  return n;
}

// Opens, binds and listens: host is an address or a name that resolves (to its first address).
static Status listen_on(asio::io_context& io, tcp::acceptor& acceptor, const std::string& host,
                 std::uint16_t port) {
  std::error_code ec;
  asio::ip::address address = asio::ip::make_address(host, ec);
  if (ec) {
    // A host name ("localhost"): listen on the first address it resolves to, as clients connect.
    tcp::resolver resolver(io);
    const auto resolved = resolver.resolve(host, "", ec);
    if (ec || resolved.empty()) {
      return make_error("cannot listen on '", host,
                        "': not an IPv4 or IPv6 address, and not a host name that resolves (",
                        ec ? ec.message() : "no address", ")");
    }
    address = resolved.begin()->endpoint().address();
  }
  const tcp::endpoint endpoint(address, port);
  const std::string where = host + ":" + std::to_string(port);
  if (acceptor.open(endpoint.protocol(), ec); ec) {
    return make_error("cannot open a socket for ", where, ": ", ec.message());
  }
  acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
  if (acceptor.bind(endpoint, ec); ec) return make_error("cannot bind ", where, ": ", ec.message());
  if (acceptor.listen(asio::socket_base::max_listen_connections, ec); ec) {
    return make_error("cannot listen on ", where, ": ", ec.message());
  }
  return {};
}

Result<std::unique_ptr<Server>> Server::create(ServerConfig config, ClipLibrary library) {
  if (Status status = check_config(config); !status) return status.error();
  auto impl = std::make_unique<Impl>(std::move(config), std::move(library));
  tcp::acceptor& acceptor = impl->acceptor;
  std::error_code ec;
  if (impl->config.tcp) {
    if (Status status = listen_on(impl->io, acceptor, impl->config.host, impl->config.port);
        !status) {
      return status.error();
    }
    const tcp::endpoint bound = acceptor.local_endpoint(ec);
    impl->bound_host = bound.address().to_string();
    impl->bound_port = bound.port();
  }
  if (impl->config.http) {
    Status http = listen_on(impl->io, impl->http_acceptor, impl->config.http_host,
                            impl->config.http_port);
    if (http) {
      const tcp::endpoint bound_http = impl->http_acceptor.local_endpoint(ec);
      impl->http_bound_host = bound_http.address().to_string();
      impl->http_bound_port = bound_http.port();
      impl->load_web_root();
    } else if (impl->config.http_required) {
      return make_error("HTTP port: ", http.error().message);
    } else {
      impl->log->warn("no viewer: {} (pass --http-listen HOST:PORT to choose another port)",
                      http.error().message);
      impl->config.http = false;
      impl->http_acceptor.close(ec);
    }
  }
  if (!impl->config.nats_servers.empty()) {
    Result<std::unique_ptr<NatsNode>> node = NatsNode::connect(*impl);
    if (!node) return node.error();
    impl->nats = std::move(*node);
  }
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Server::~Server() {
  impl_->loader.stop();
  impl_->loader.join();
}

const std::string& Server::host() const { return impl_->bound_host; }
bool Server::loopback_only() const {
  if (!impl_->config.tcp) return true;  // no TCP port: nothing to reach
  std::error_code ec;
  const asio::ip::address address = asio::ip::make_address(impl_->bound_host, ec);
  return !ec && address.is_loopback();
}
std::uint16_t Server::port() const { return impl_->bound_port; }
std::uint16_t Server::http_port() const { return impl_->http_bound_port; }
const std::string& Server::http_host() const { return impl_->http_bound_host; }

void Server::run() {
  Impl& m = *impl_;
  m.start = Clock::now();
  m.window_start = m.start;
  m.log->info("serving {} clips on {} at {} Hz ({} evaluation thread{})", m.library.size(),
              m.config.tcp ? fmt::format("{}:{}", m.bound_host, m.bound_port)
                           : std::string("NATS only"),
              m.config.tick_hz, m.evaluator.threads(), m.evaluator.threads() == 1 ? "" : "s");
  if (m.config.handle_signals) {
    m.signals.add(SIGINT);
    m.signals.add(SIGTERM);
    m.signals.add(SIGHUP);
    m.wait_for_signal();
  }
  auto log_failure = [&m](const char* what) {
    return [&m, what](std::exception_ptr e) {
      if (!e) return;
      try {
        std::rethrow_exception(e);
      } catch (const std::exception& ex) {
        m.log->critical("{} failed: {}", what, ex.what());
      }
      m.begin_shutdown();
    };
  };
  if (m.nats) m.nats->start();
  if (m.config.tcp) asio::co_spawn(m.io, m.accept_loop(), log_failure("accept loop"));
  if (m.config.http) asio::co_spawn(m.io, m.http_accept_loop(), log_failure("HTTP accept loop"));
  asio::co_spawn(m.io, m.tick_loop(), log_failure("tick loop"));
  // Housekeeping ends with the shutdown drain; the HTTP port closes then.
  asio::co_spawn(m.io, m.housekeeping_loop(),
                 [&m, failed = log_failure("housekeeping")](std::exception_ptr e) {
                   failed(e);
                   m.close_http();
                 });
  m.io.run();
  m.connections.clear();
  m.update_snapshot();
  m.log->info("server stopped after {} ticks; {} frames sent, {} dropped", m.ticks, m.frames_sent,
              m.frames_dropped);
}

void Server::stop() {
  asio::post(impl_->io, [impl = impl_.get()] { impl->begin_shutdown(); });
}

void Server::reload() {
  asio::post(impl_->io,
             [impl = impl_.get()] { impl->start_reload(ClipLibrary::RetryFailed::kAlways); });
}

ServerSnapshot Server::snapshot() const {
  std::lock_guard lock(impl_->snapshot_mutex);
  return impl_->snapshot;
}

void Server::Impl::wait_for_signal() {
  signals.async_wait([this](const std::error_code& ec, int signal_number) {
    if (ec) return;  // cancelled at shutdown
    if (signal_number == SIGHUP) {
      log->info("SIGHUP: reloading changed library files");
      start_reload(ClipLibrary::RetryFailed::kAlways);
      wait_for_signal();
      return;
    }
    log->info("{}: shutting down", signal_number == SIGINT ? "SIGINT" : "SIGTERM");
    begin_shutdown();
  });
}

asio::awaitable<void> Server::Impl::accept_loop() {
  while (!stopping) {
    std::error_code ec;
    tcp::socket socket =
        co_await acceptor.async_accept(asio::redirect_error(asio::use_awaitable, ec));
    if (stopping) co_return;
    if (ec) {
      log->warn("accept failed: {}", ec.message());
      // Out of file descriptors or similar: back off instead of spinning.
      asio::steady_timer pause(io, std::chrono::milliseconds(50));
      co_await pause.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      continue;
    }
    socket.set_option(tcp::no_delay(true), ec);
    if (config.socket_send_buffer_bytes > 0) {
      socket.set_option(asio::socket_base::send_buffer_size(config.socket_send_buffer_bytes), ec);
    }
    adopt_connection(std::move(socket), Transport::kTcp);
  }
}

void Server::Impl::adopt_connection(tcp::socket socket, Transport transport,
                                    std::vector<std::uint8_t> already_read) {
  reap_closed();
  const std::uint64_t id = next_connection_id++;
  auto connection =
      std::make_shared<Connection>(*this, std::move(socket), id, transport, std::move(already_read));
  const std::string refusal = connection_refusal(connection->peer_address());
  connections.emplace(id, connection);
  connection->start();
  if (!refusal.empty()) {
    ++refused_connections;
    connection->fail(protocol::ErrorCode::TooManyConnections, refusal, 0);
  }
}

asio::awaitable<void> Server::Impl::tick_loop() {
  while (ticking()) {
    tick_timer.expires_at(tick_time(next_tick));
    std::error_code ec;
    co_await tick_timer.async_wait(asio::redirect_error(asio::use_awaitable, ec));
    if (!ticking()) co_return;
    if (ec == asio::error::operation_aborted) continue;  // the shutdown began; a drain goes on
    const Clock::time_point woke = Clock::now();
    // A server that fell a whole tick behind (a stalled machine) skips to the current tick
    // rather than evaluating a burst of stale ones.
    const std::uint64_t current = tick_at(woke);
    if (current > next_tick) {
      ticks_skipped += current - next_tick;
      next_tick = current;
    }
    run_tick(next_tick, tick_time(next_tick), woke);
    last_tick = next_tick;
    ++next_tick;
  }
}

void Server::Impl::run_tick(std::uint64_t tick, Clock::time_point due_time,
                            Clock::time_point woke) {
  reap_closed();
  // Every subscription due on this tick, grouped by the frame it gets: each group is sampled and
  // encoded once, then every member gets its own head and the group's shared body.
  scheduler.plan(tick, config.tick_hz, plan);
  const std::int64_t time_ns = clock_ns(due_time);
  group_frames.resize(plan.groups.size());
  // (1.3) Which acknowledging Compact subscribers get a delta, against which base.
  compact_deltas.choose_bases(plan, scheduler.table(), tick);
  for (std::size_t first = 0; first < plan.groups.size(); first += kTickChunk) {
    build_frames(first, std::min(first + kTickChunk, plan.groups.size()), tick, time_ns);
  }
  compact_deltas.record_sent(plan, scheduler.table());
  deliver_frames();
  for (SharedFrame* frame : group_frames) frame->release();  // the views keep what is unsent
  group_frames.clear();
  compact_deltas.release_frames();

  ++ticks;
  const Clock::time_point done = Clock::now();
  tick_duration.observe(std::chrono::duration<double>(done - woke).count());
  window.add(std::chrono::duration<double, std::micro>(done - woke).count(),
             std::chrono::duration<double, std::micro>(woke - due_time).count());
  update_snapshot();
}

namespace {

// A group whose frame the sampler can write straight into its message: Float32 in space Local,
// every joint (the wire's layout is the sampler's), and nothing done to the pose after sampling
// (a composition's blend, root motion) or added beside it (events).
bool samples_in_place(const TickPlan::Group& g, const Subscription& leader) {
  return !g.composition && g.compact == nullptr && g.space == protocol::Space::Local &&
         g.all_joints && leader.root_motion == nullptr && g.clip->events.empty();
}

}  // namespace

void Server::Impl::build_frames(std::size_t first, std::size_t last, std::uint64_t tick,
                                std::int64_t time_ns) {
  // Nothing has been delivered yet, so no connection has closed since the plan: every leader is
  // live.
  const std::size_t count = last - first;
  // Instances of one clip side by side: they read the same compiled keys back to back.
  order.resize(count);
  for (std::size_t i = 0; i < count; ++i) order[i] = std::uint32_t(first + i);
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    const LibraryClip* ca = plan.groups[a].clip;
    const LibraryClip* cb = plan.groups[b].clip;
    return ca != cb ? ca < cb : a < b;
  });
  instances.clear();
  first_instance.resize(count);
  in_place_of.assign(count, 0);
  std::size_t in_place_count = 0;
  for (std::size_t k = 0; k < count; ++k) {
    const TickPlan::Group& g = plan.groups[order[k]];
    Subscription* leader = scheduler.table().find(g.leader);
    assert(leader != nullptr);
    first_instance[k] = instances.size();
    if (g.composition) {
      append_instances(*leader->composition, g.time_s, instances);
      continue;
    }
    // A root-motion frame's model matrices are computed after its root is put in place
    // (put_root_in_place): the pass's own would be thrown away.
    const bool model_space = g.space == protocol::Space::Model && leader->root_motion == nullptr;
    TickEvaluator::Instance& instance = instances.emplace_back(TickEvaluator::Instance{
        g.clip->prepared.get(), &g.clip->skeleton(), &leader->state, g.time_s, g.loop,
        model_space});
    if (samples_in_place(g, *leader)) {
      if (in_place_count == in_place_frames.size()) in_place_frames.emplace_back();
      InPlaceFrame& in_place = in_place_frames[in_place_count];
      begin_shared_frame(g.clip->skeleton().joint_count(), g.clip->clip().float_count(),
                         frame_pool, in_place);
      instance.local_out = in_place.frame.transforms;
      in_place_of[k] = std::uint32_t(++in_place_count);
    }
  }
  evaluator.evaluate(instances);
  for (std::size_t k = 0; k < count; ++k) {
    const TickPlan::Group& g = plan.groups[order[k]];
    SharedFrame& frame = shared_frames.acquire();
    const std::size_t i = first_instance[k];
    SampledPose pose{evaluator.local(i), evaluator.model(i), evaluator.floats(i)};
    Subscription& leader = *scheduler.table().find(g.leader);
    RootMotionStream* root_motion = leader.root_motion.get();
    const bool model_space = g.space == protocol::Space::Model;
    frame_events.clear();
    if (g.composition) {
      ServedComposition& composition = *leader.composition;
      blend_layers(composition, g.time_s, evaluator, i, model_space, root_motion, g.chained);
      pose = {composition.pose, model_space ? std::span<const glm::mat4>(composition.model)
                                            : std::span<const glm::mat4>(),
              {}};
      if (g.chained) append_crossed_events(composition, g.from_s, g.time_s, crossings, frame_events);
    } else {
      if (root_motion != nullptr) {
        put_root_in_place(*root_motion, *g.clip, pose.local, g.time_s, g.clip_time_s, g.loop,
                          g.chained, model_space);
        pose.local = root_motion->pose;
        if (model_space) pose.model = root_motion->model;
      }
      if (g.chained) {
        append_crossed_events(*g.clip, g.loop, g.from_s, g.time_s, 0, crossings, frame_events);
      }
    }
    const protocol::FrameExtras extras{root_motion ? &root_motion->wire : nullptr, frame_events};
    const bool has_extras = extras.root_motion != nullptr || !frame_events.empty();
    const FrameFields fields{tick,      time_ns,      g.clip_time_s, g.space,
                             *g.joints, g.all_joints, g.compact,     has_extras ? &extras : nullptr};
    group_frames[order[k]] = &frame;
    if (in_place_of[k] != 0) {
      assert(!has_extras);
      end_shared_frame(in_place_frames[in_place_of[k] - 1], fields, pose.floats, frame);
      continue;
    }
    if (!has_extras && !(g.compact != nullptr && compact_deltas.keeps(order[k]))) {
      // Encoded on the pool below: its pose and fields point at nothing this loop reuses.
      pending_encodes.push_back({pose, fields, &frame});
      continue;
    }
    if (quantized.size() < g.joints->size()) quantized.resize(g.joints->size());
    encode_shared_frame(pose, fields, frame_pool, quantized, frame);
    if (g.compact != nullptr) {
      const std::span<const protocol::QuantizedJoint> integers =
          std::span(quantized).first(g.compact->joint_count());
      compact_deltas.encode_group(order[k], fields, integers, pose.floats, frame_pool,
                                  shared_frames);
    }
  }
  encode_pending();
}

void Server::Impl::encode_pending() {
  // Each thread encodes into its own pool and scratch. The pools are touched by nothing else
  // meanwhile: a frame's memory goes back to its pool only on the I/O thread, outside this run.
  std::size_t joints = 0;
  for (const PendingEncode& p : pending_encodes) {
    joints = std::max(joints, p.fields.all_joints ? p.pose.local.size() : p.fields.joints.size());
  }
  for (std::vector<protocol::QuantizedJoint>& scratch : encode_scratch) {
    if (scratch.size() < joints) scratch.resize(joints);
  }
  auto encode = [this](std::size_t begin, std::size_t end, std::size_t thread) {
    BufferPool& pool = thread == 0 ? frame_pool : *encode_pools[thread - 1];
    for (std::size_t i = begin; i < end; ++i) {
      const PendingEncode& p = pending_encodes[i];
      encode_shared_frame(p.pose, p.fields, pool, encode_scratch[thread], *p.frame);
    }
  };
  evaluator.for_each_chunk(pending_encodes.size(), encode);
  pending_encodes.clear();
}

void Server::Impl::deliver_frames() {
  // Every frame into its connection's outbox first (cheap, here), then every connection's
  // writes at once on the worker pool: on loopback most of a tick is the kernel copying frames
  // into sockets and waking their readers, which two threads do in half the time.
  writable.clear();
  Connection* connection = nullptr;
  std::uint64_t connection_id = 0;
  auto close_out = [&] {
    if (connection != nullptr && connection->prepare_write()) writable.push_back(connection);
  };
  for (const TickPlan::Due& due : plan.due) {
    if (due.connection == NatsNode::kConnection) {
      // A NATS character (they come last): published once, whoever watches.
      Subscription* sub = scheduler.table().find(due.ref);
      if (sub != nullptr && nats) nats->publish_frame(*sub, sub->sequence++, *group_frames[due.group]);
      continue;
    }
    if (connection == nullptr || due.connection != connection_id) {
      close_out();
      const auto it = connections.find(due.connection);
      connection = it == connections.end() ? nullptr : it->second.get();
      connection_id = due.connection;
    }
    Subscription* sub = scheduler.table().find(due.ref);
    if (connection == nullptr || sub == nullptr || !connection->active()) continue;
    if (SharedFrame* delta = compact_deltas.frame_of(due.delta)) {
      connection->put_frame(
          sub->id, delta->head_for(sub->id, sub->sequence++, due.compact_base, head_pool),
          delta->tail_view());
      continue;
    }
    SharedFrame& frame = *group_frames[due.group];
    connection->put_frame(sub->id, frame.head_for(sub->id, sub->sequence++, head_pool),
                          frame.tail_view());
  }
  close_out();
  // Each connection is written by one thread, and nothing else runs on the I/O thread meanwhile.
  auto write = [this](std::size_t begin, std::size_t end, std::size_t) {
    for (std::size_t i = begin; i < end; ++i) writable[i]->write_ready();
  };
  evaluator.for_each_chunk(writable.size(), write);
  // A write error closes its connection (and ends its subscriptions) only now, on this thread.
  for (Connection* written : writable) written->finish_write();
}

void Server::Impl::reap_closed() {
  std::erase_if(connections, [](const auto& entry) { return entry.second->closed(); });
}

std::size_t Server::Impl::active_connections() const {
  return std::size_t(std::count_if(connections.begin(), connections.end(),
                                   [](const auto& entry) { return entry.second->active(); }));
}

std::size_t Server::Impl::subscription_count() const { return scheduler.table().size(); }

std::string Server::Impl::connection_refusal(const std::string& address) {
  const std::size_t active = active_connections();
  const std::size_t mine = peers.count(address) ? peers.find(address)->second.connections : 0;
  if (active >= config.max_connections) {
    return "the server is at its limit of " + std::to_string(config.max_connections) +
           " connections";
  }
  if (mine >= config.max_connections_per_peer) {
    return "address " + address + " already has " + std::to_string(mine) +
           " connections, the limit per address (max_connections_per_peer)";
  }
  // At most a quarter of the slots are kept, so a small server still admits a second connection.
  const std::size_t reserved = std::min(config.reserved_connections, config.max_connections / 4);
  if (mine > 0 && reserved > 0 && active + reserved >= config.max_connections) {
    return "the server's last " + std::to_string(reserved) +
           " connection slots are kept for addresses that have none, and " + address +
           " already has " + std::to_string(mine);
  }
  return {};
}

SubscriptionCost Server::Impl::cost_of(std::size_t joint_count, std::size_t float_count,
                                       double send_hz) const {
  // The fraction of ticks the subscription is sent on (0 Hz: every tick).
  const double share = send_hz > 0.0 ? std::min(1.0, send_hz / config.tick_hz) : 1.0;
  // A PoseFrame: the envelope and frame fields, a 40-byte Transform per joint, 4 bytes a float.
  const double frame_bytes = 96.0 + 40.0 * double(joint_count) + 4.0 * double(float_count);
  return {double(std::max<std::size_t>(joint_count, 1)) * share,
          frame_bytes * share * config.tick_hz};
}

std::string Server::Impl::subscription_refusal(const std::string& address,
                                               const SubscriptionCost& cost,
                                               bool* count_limit) const {
  static const PeerUsage kNothing;
  const auto it = peers.find(address);
  const PeerUsage& mine = it == peers.end() ? kNothing : it->second;
  *count_limit = true;
  if (usage.subscriptions >= config.max_subscriptions) {
    return fmt::format("the server is at its limit of {} subscriptions (max_subscriptions)",
                       config.max_subscriptions);
  }
  if (mine.subscriptions >= config.max_subscriptions_per_peer) {
    return fmt::format("address {} already has {} subscriptions, the limit per address "
                       "(max_subscriptions_per_peer)",
                       address, mine.subscriptions);
  }
  *count_limit = false;
  if (usage.joints_per_tick + cost.joints_per_tick > config.max_joints_per_tick) {
    return fmt::format("the server's budget of {:.0f} joints per tick (max_joints_per_tick) is "
                       "spent: {:.0f} in use, this subscription needs {:.1f}",
                       config.max_joints_per_tick, usage.joints_per_tick, cost.joints_per_tick);
  }
  if (mine.joints_per_tick + cost.joints_per_tick > config.max_joints_per_tick_per_peer) {
    return fmt::format("address {} has spent its budget of {:.0f} joints per tick "
                       "(max_joints_per_tick_per_peer): {:.0f} in use, this subscription needs "
                       "{:.1f}",
                       address, config.max_joints_per_tick_per_peer, mine.joints_per_tick,
                       cost.joints_per_tick);
  }
  if (mine.bytes_per_second + cost.bytes_per_second > config.max_bytes_per_second_per_peer) {
    return fmt::format("address {} has spent its budget of {:.0f} bytes per second "
                       "(max_bytes_per_second_per_peer): {:.0f} in use, this subscription needs "
                       "{:.0f}",
                       address, config.max_bytes_per_second_per_peer, mine.bytes_per_second,
                       cost.bytes_per_second);
  }
  return {};
}

void Server::Impl::charge(const std::string& address, const SubscriptionCost& cost, int sign) {
  PeerUsage& mine = peers[address];
  for (PeerUsage* u : {&mine, &usage}) {
    u->subscriptions += std::size_t(sign);  // wraps back for sign -1, as intended
    u->joints_per_tick += sign * cost.joints_per_tick;
    u->bytes_per_second += sign * cost.bytes_per_second;
    // Sums of doubles drift; an empty account is exactly zero.
    if (u->subscriptions == 0) u->joints_per_tick = u->bytes_per_second = 0.0;
  }
  if (mine.empty()) peers.erase(address);
}

asio::awaitable<void> Server::Impl::housekeeping_loop() {
  Clock::time_point next_watch = Clock::now() + config.watch_interval;
  for (;;) {
    housekeeping_timer.expires_after(kHousekeepingPeriod);
    std::error_code ec;
    co_await housekeeping_timer.async_wait(asio::redirect_error(asio::use_awaitable, ec));
    const Clock::time_point now = Clock::now();
    for (auto& [id, connection] : connections) connection->check_timeouts(now);
    reap_closed();
    if (stopping) {
      if (connections.empty()) co_return;
      if (now >= shutdown_deadline) {
        for (auto& [id, connection] : connections) {
          connection->close(spdlog::level::info, "closed at shutdown");
        }
        connections.clear();
        co_return;
      }
      continue;
    }
    if (now - window_start >= config.stats_interval) log_stats(now);
    if (config.watch && now >= next_watch) {
      next_watch = now + config.watch_interval;
      start_reload(ClipLibrary::RetryFailed::kAfterBackOff);
    }
    update_snapshot();
  }
}

void Server::Impl::begin_shutdown() {
  if (stopping) return;
  stopping = true;
  shutdown_deadline = Clock::now() + config.linger_timeout + kHousekeepingPeriod * 5;
  std::error_code ec;
  acceptor.close(ec);
  signals.cancel(ec);
  tick_timer.cancel();
  if (nats) nats->begin_drain();
  for (auto& [id, connection] : connections) {
    if (connection->active()) {
      connection->fail(protocol::ErrorCode::ShuttingDown, "the server is shutting down", 0);
    }
  }
  update_snapshot();  // /readyz says 503 from now on
}

void Server::Impl::close_http() {
  std::error_code ec;
  http_acceptor.close(ec);
  for (auto& [id, weak] : http_sockets) {
    if (auto socket = weak.lock()) socket->close(ec);
  }
}

void Server::Impl::start_reload(ClipLibrary::RetryFailed retry) {
  if (stopping) return;
  if (reloading) {
    reload_again = true;
    if (retry == ClipLibrary::RetryFailed::kAlways) reload_again_retry = retry;
    return;
  }
  // Files gone from disk take their clips with them; their subscribers get an Error.
  if (const std::vector<std::string> removed = library.remove_missing_files(); !removed.empty()) {
    log->info("{} clip{} removed with {} deleted library file{}", removed.size(),
              removed.size() == 1 ? "" : "s", removed.size() == 1 ? "its" : "their",
              removed.size() == 1 ? "" : "s");
    for (auto& [id, connection] : connections) {
      if (!connection->closed()) connection->on_clips_replaced(removed);
    }
    update_snapshot();
  }
  std::vector<std::filesystem::path> changed = library.changed_files(retry);
  if (changed.empty()) return;
  reloading = true;
  // What one attempt read: the stamp before the read, against which a failure is recorded.
  struct Attempt {
    std::filesystem::path path;
    FileStamp stamp;
    Result<std::shared_ptr<const LibraryFile>> file;
  };
  // Load and compile off the I/O thread; swap in on it.
  asio::post(loader, [this, changed = std::move(changed), options = library.load_options()] {
    auto results = std::make_shared<std::vector<Attempt>>();
    for (const auto& path : changed) {
      FileStamp stamp;
      Result<std::shared_ptr<const LibraryFile>> file = load_library_file(path, &stamp, options);
      results->push_back(Attempt{path, stamp, std::move(file)});
    }
    asio::post(io, [this, results] {
      for (auto& [path, stamp, file] : *results) {
        if (!file) {
          ++reload_failures;
          log->error("reload of {} failed, the previous version keeps serving: {}",
                     escape_for_log(path.string()), escape_for_log(file.error().message));
          library.note_failure(path, stamp);
          continue;
        }
        for (const std::string& warning : (*file)->warnings) {
          log->warn("{}: {}", escape_for_log(path.string()), escape_for_log(warning));
        }
        std::vector<std::string> problems;
        const std::size_t clip_count = (*file)->clips.size();
        const std::vector<std::string> replaced = library.replace(std::move(*file), problems);
        for (const std::string& problem : problems) log->warn("{}", escape_for_log(problem));
        ++reloads;
        log->info("reloaded {}: {} clips, {} replaced or removed", escape_for_log(path.string()),
                  clip_count, replaced.size());
        if (replaced.empty()) continue;
        for (auto& [id, connection] : connections) {
          if (!connection->closed()) connection->on_clips_replaced(replaced);
        }
      }
      reloading = false;
      if (reload_again) {
        reload_again = false;
        const ClipLibrary::RetryFailed again = reload_again_retry;
        reload_again_retry = ClipLibrary::RetryFailed::kAfterBackOff;
        start_reload(again);
      }
      update_snapshot();
    });
  });
}

flatbuffers::Offset<protocol::ClipList> Server::Impl::build_clip_list(
    flatbuffers::FlatBufferBuilder& b) {
  std::vector<flatbuffers::Offset<protocol::ClipInfo>> infos;
  for (const auto& clip : library.clips()) {
    infos.push_back(protocol::CreateClipInfo(b, b.CreateString(clip->name), clip->clip().duration(),
                                             std::uint32_t(clip->skeleton().joint_count()),
                                             clip->clip().start_time(),
                                             std::uint32_t(clip->clip().float_count())));
  }
  return protocol::CreateClipList(b, b.CreateVector(infos));
}

flatbuffers::Offset<protocol::ServerStats> Server::Impl::build_stats(
    flatbuffers::FlatBufferBuilder& b) {
  TickWindow::Summary summary = last_summary;
  double window_s = last_window_s;
  double bytes_per_second = last_bytes_per_second;
  if (window_s == 0.0) {
    // Before the first window completes, the current one so far.
    TickWindow copy = window;
    summary = copy.close();
    window_s = std::chrono::duration<double>(Clock::now() - window_start).count();
    bytes_per_second = window_s > 0.0 ? double(bytes_sent - window_start_bytes) / window_s : 0.0;
  }
  protocol::ServerStatsBuilder stats(b);
  stats.add_uptime_s(std::chrono::duration<double>(Clock::now() - start).count());
  stats.add_ticks(ticks);
  stats.add_ticks_skipped(ticks_skipped);
  stats.add_tick_time_p50_us(float(summary.tick_p50_us));
  stats.add_tick_time_p99_us(float(summary.tick_p99_us));
  stats.add_tick_time_max_us(float(summary.tick_max_us));
  stats.add_tick_lateness_p99_us(float(summary.lateness_p99_us));
  stats.add_connections(std::uint32_t(active_connections()));
  stats.add_subscriptions(std::uint32_t(subscription_count()));
  stats.add_frames_sent(frames_sent);
  stats.add_frames_dropped(frames_dropped);
  stats.add_bytes_sent(bytes_sent);
  stats.add_bytes_per_second(bytes_per_second);
  stats.add_window_s(window_s);
  return stats.Finish();
}

void Server::Impl::log_stats(Clock::time_point now) {
  const double window_s = std::chrono::duration<double>(now - window_start).count();
  last_summary = window.close();
  last_window_s = window_s;
  last_bytes_per_second = double(bytes_sent - window_start_bytes) / window_s;
  log->info(
      "stats: tick p50 {:.3f} ms p99 {:.3f} ms max {:.3f} ms ({} ticks, {} skipped in all), "
      "{} connections, {} subscriptions, frames {} sent {} dropped, {:.2f} MB/s out",
      last_summary.tick_p50_us / 1000.0, last_summary.tick_p99_us / 1000.0,
      last_summary.tick_max_us / 1000.0, last_summary.ticks, ticks_skipped, active_connections(),
      subscription_count(), frames_sent - window_start_frames_sent,
      frames_dropped - window_start_frames_dropped, last_bytes_per_second / 1e6);
  window_start = now;
  window_start_frames_sent = frames_sent;
  window_start_frames_dropped = frames_dropped;
  window_start_bytes = bytes_sent;
}

void Server::Impl::update_snapshot() {
  ServerSnapshot s;
  s.ticks = ticks;
  s.ticks_skipped = ticks_skipped;
  s.last_tick = last_tick;
  s.connections = active_connections();
  s.subscriptions = subscription_count();
  s.frames_sent = frames_sent;
  s.frames_dropped = frames_dropped;
  s.bytes_sent = bytes_sent;
  s.compact_delta_frames = compact_deltas.delta_frames();
  s.compact_delta_bodies = compact_deltas.delta_bodies();
  s.compact_cached_frames = compact_deltas.cache().entries();
  for (const auto& [id, connection] : connections) {
    if (!connection->closed()) {
      s.max_connection_backlog_bytes =
          std::max(s.max_connection_backlog_bytes, connection->backlog_bytes());
    }
  }
  s.clips = library.size();
  s.reloads = reloads;
  s.reload_failures = reload_failures;
  s.disconnects_idle = disconnects_idle;
  s.disconnects_request_timeout = disconnects_request_timeout;
  s.refused_connections = refused_connections;
  s.refused_subscriptions = refused_subscriptions;
  s.joints_per_tick = usage.joints_per_tick;
  s.tick_duration = tick_duration;
  s.errors_sent = errors_sent;
  s.shutting_down = stopping;
  if (nats) {
    const NatsNode::Stats n = nats->stats();
    s.nats = true;
    s.characters = n.characters;
    s.nats_peers = n.peers;
    s.nats_frames_published = n.frames_published;
    s.nats_publish_failures = n.publish_failures;
    s.nats_takeovers = n.takeovers;
  }
  std::lock_guard lock(snapshot_mutex);
  snapshot = s;
}

}  // namespace inbetween::server
