// FrameDecoder (declared in client.h): one subscription's PoseFrames into Frames, every encoding.
#include <utility>

#include "inbetween/client/client.h"
#include "inbetween/protocol/wire.h"

namespace inbetween::client {

FrameDecoder::FrameDecoder(std::shared_ptr<const SubscriptionInfo> subscription)
    : subscription_(std::move(subscription)) {}

Status FrameDecoder::decode(const protocol::PoseFrame& f, Frame& frame) {
  const SubscriptionInfo& sub = *subscription_;
  frame.subscription = subscription_;
  frame.sequence = f.sequence();
  frame.tick = f.tick();
  frame.time_ns = f.time_ns();
  frame.clip_time_s = f.clip_time();
  frame.local.clear();
  frame.model.clear();
  frame.floats.clear();
  const std::size_t n = sub.joints.size();
  if (sub.encoding == Encoding::kCompact) {
    if (Status s = decode_compact(f, frame); !s) return s;
  } else if (sub.space == Space::kLocal) {
    if (!f.local() || f.local()->size() != n) {
      return make_error("frame of subscription ", f.subscription_id(), " carries ",
                        f.local() ? f.local()->size() : 0, " local transforms, expected ", n);
    }
    frame.local.reserve(n);
    for (const protocol::Transform* t : *f.local()) frame.local.push_back(protocol::from_wire(*t));
  } else {
    if (!f.model() || f.model()->size() != n) {
      return make_error("frame of subscription ", f.subscription_id(), " carries ",
                        f.model() ? f.model()->size() : 0, " model matrices, expected ", n);
    }
    frame.model.reserve(n);
    for (const protocol::Affine* a : *f.model()) frame.model.push_back(protocol::from_wire(*a));
  }
  if (f.floats()) frame.floats.assign(f.floats()->begin(), f.floats()->end());
  frame.root_motion.reset();
  if (const protocol::RootMotion* m = f.root_motion()) {
    frame.root_motion = RootMotionDelta{{m->delta_translation().x(), m->delta_translation().y(),
                                         m->delta_translation().z()},
                                        m->delta_yaw(),
                                        m->position_x(),
                                        m->position_z(),
                                        m->yaw()};
  }
  frame.events.clear();
  if (f.events()) {
    for (const protocol::FrameEvent* e : *f.events()) {
      frame.events.push_back({e->name() ? e->name()->str() : std::string(), e->time(), e->layer()});
    }
  }
  return {};
}

Status FrameDecoder::decode_compact(const protocol::PoseFrame& f, Frame& frame) {
  frame.local.resize(subscription_->compact->joint_count());
  return history_.decode(*subscription_->compact, f, frame.local);
}

}  // namespace inbetween::client
