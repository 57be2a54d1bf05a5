#include "inbetween/clip_events.h"

#include <algorithm>
#include <cmath>

namespace inbetween {

namespace {

constexpr std::size_t kMaxEvents = 100000;
constexpr std::size_t kMaxNameBytes = 256;

// The crossings of one family of instants base + k · period (period > 0) in the interval, in
// ascending k. Returns false when out is full.
bool add_family(double base, double period, std::uint32_t event, double lo, double hi,
                bool forward, std::vector<EventCrossing>& out, std::size_t max_crossings) {
  // Forward takes (lo, hi], backward [lo, hi): the instant at `from` was the last frame's.
  auto inside = [&](double u) { return forward ? (u > lo && u <= hi) : (u >= lo && u < hi); };
  auto below = [&](double u) { return forward ? u <= lo : u < lo; };
  double k = std::floor((lo - base) / period);
  // floor() of a rounded quotient may be one off: settle k on the instants themselves, which are
  // computed the same way for every interval, so adjacent intervals agree on each one.
  while (!below(base + k * period)) k -= 1.0;
  while (below(base + k * period)) k += 1.0;
  for (; inside(base + k * period); k += 1.0) {
    if (out.size() == max_crossings) return false;
    out.push_back({event, base + k * period});
  }
  return true;
}

}  // namespace

Result<std::vector<ClipEvent>> make_clip_events(std::vector<ClipEvent> events, const Clip& clip) {
  if (events.size() > kMaxEvents) {
    return make_error(events.size(), " events, more than the ", kMaxEvents, " a clip may have");
  }
  for (std::size_t i = 0; i < events.size(); ++i) {
    const ClipEvent& e = events[i];
    if (e.name.empty() || e.name.size() > kMaxNameBytes) {
      return make_error("event ", i, ": a name must have 1 to ", kMaxNameBytes, " bytes");
    }
    if (!(e.time_s >= clip.start_time() && e.time_s <= clip.end_time())) {
      return make_error("event ", i, " '", e.name, "': time ", e.time_s, " is outside the clip [",
                        clip.start_time(), ", ", clip.end_time(), "]");
    }
  }
  std::stable_sort(events.begin(), events.end(),
                   [](const ClipEvent& a, const ClipEvent& b) { return a.time_s < b.time_s; });
  return events;
}

bool events_crossed(std::span<const ClipEvent> events, double start_s, double duration_s,
                    LoopMode mode, double from_s, double to_s, std::vector<EventCrossing>& out,
                    std::size_t max_crossings) {
  out.clear();
  if (from_s == to_s || events.empty()) return true;
  const bool forward = to_s > from_s;
  const double lo = std::min(from_s, to_s), hi = std::max(from_s, to_s);
  const bool repeats = duration_s > 0.0 && mode != LoopMode::kClamp;
  bool complete = true;
  for (std::uint32_t i = 0; i < events.size() && complete; ++i) {
    const double e = events[i].time_s;
    if (!repeats) {
      const bool inside = forward ? (e > lo && e <= hi) : (e >= lo && e < hi);
      if (inside) {
        if (out.size() == max_crossings) complete = false;
        else out.push_back({i, e});
      }
    } else if (mode == LoopMode::kLoop) {
      complete = add_family(e, duration_s, i, lo, hi, forward, out, max_crossings);
    } else {
      // Ping-pong: once going forward, once coming back, except at the turning points.
      const double period = 2.0 * duration_s;
      complete = add_family(e, period, i, lo, hi, forward, out, max_crossings);
      const double mirrored = 2.0 * start_s + period - e;
      if (complete && e > start_s && e < start_s + duration_s) {
        complete = add_family(mirrored, period, i, lo, hi, forward, out, max_crossings);
      }
    }
  }
  // In the order crossed; equal instants in event order.
  std::sort(out.begin(), out.end(), [forward](const EventCrossing& a, const EventCrossing& b) {
    if (a.playback_time_s != b.playback_time_s) {
      return forward ? a.playback_time_s < b.playback_time_s
                     : a.playback_time_s > b.playback_time_s;
    }
    return a.event < b.event;
  });
  return complete;
}

}  // namespace inbetween
