// Events: named instants on a clip's time line (a footstep, a sound cue, "release the arrow"),
// and which of them a playback crosses between two frames — exactly once per crossing, across
// loops, ping-pong turns, rate changes and backward play.
//
// Playback times here are unmapped: seconds on the clip's time line before loop mapping (a
// subscription's or layer's time_offset + rate · t), so that 2.5 in a 1 s looping clip is half
// way through its third cycle. An event at clip time e is crossed at every unmapped instant that
// maps onto e: e + k·D for kLoop (D the duration), e + 2k·D and 2·start + 2D − e + 2k·D for
// kPingPong (once at the turning points start and end), and e alone for kClamp.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "inbetween/clip.h"
#include "inbetween/result.h"

namespace inbetween {

struct ClipEvent {
  double time_s = 0.0;  // on the clip's time line
  std::string name;
};

// Sorts events by time (stable: equal times keep their order) after checking each: a finite time
// within [start, end] of the clip, a name of 1 to 256 bytes; at most 100,000 events. Errors name
// the event (0-based, in the given order).
Result<std::vector<ClipEvent>> make_clip_events(std::vector<ClipEvent> events, const Clip& clip);

struct EventCrossing {
  std::uint32_t event = 0;     // index into the clip's (sorted) events
  double playback_time_s = 0;  // the unmapped instant it was crossed at
};

// The events crossed moving from playback time from_s to to_s: instants in (from_s, to_s] when
// going forward, [to_s, from_s) going backward, in the order they are crossed (equal instants in
// event order). So chained intervals t0 → t1 → t2 report each crossing once. A seek is not a
// crossing: start a new chain instead. out is cleared first and holds at most max_crossings
// (returns false when there were more, some then missing). Allocation-free once out has the capacity.
bool events_crossed(std::span<const ClipEvent> events, double start_s, double duration_s,
                    LoopMode mode, double from_s, double to_s, std::vector<EventCrossing>& out,
                    std::size_t max_crossings = 256);

}  // namespace inbetween
