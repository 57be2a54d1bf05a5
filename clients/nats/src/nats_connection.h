// The cnats connection a NatsClient and its watches share (private to inbetween::nats_client):
// closed and destroyed when the last of them lets go.
#pragma once

#include <memory>
#include <string>

#include "inbetween/nats/nats_client.h"

namespace inbetween::nats {

class NatsConnection {
 public:
  // servers: one URL or several, comma-separated; the error names them and cnats' reason.
  // global_message_delivery: asynchronous subscriptions' messages come from cnats' shared thread
  // pool instead of a thread per subscription (the load generator's thousands of watchers).
  static Result<std::shared_ptr<NatsConnection>> connect(const std::string& servers,
                                                         const std::string& name, Duration timeout,
                                                         bool global_message_delivery = false);
  NatsConnection(const NatsConnection&) = delete;
  NatsConnection& operator=(const NatsConnection&) = delete;
  ~NatsConnection();

  __natsConnection* get() const { return connection_; }
  std::string connected_url() const;

 private:
  explicit NatsConnection(__natsConnection* connection) : connection_(connection) {}
  __natsConnection* connection_;
};

}  // namespace inbetween::nats
