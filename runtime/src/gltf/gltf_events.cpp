#include "inbetween/gltf_events.h"

#include <cmath>

#include "events_json.h"

namespace inbetween::gltf {

namespace detail {

Result<std::vector<ClipEvent>> events_from_json(const nlohmann::json& list) {
  if (!list.is_array()) return make_error("events must be an array of {\"time\", \"name\"}");
  std::vector<ClipEvent> events;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const nlohmann::json& e = list[i];
    if (!e.is_object()) return make_error("event ", i, " is not a JSON object");
    const auto time = e.find("time");
    const auto name = e.find("name");
    if (time == e.end() || !time->is_number() || !std::isfinite(time->get<double>())) {
      return make_error("event ", i, ": 'time' must be a finite number");
    }
    if (name == e.end() || !name->is_string()) {
      return make_error("event ", i, ": 'name' must be a string");
    }
    events.push_back({time->get<double>(), name->get<std::string>()});
  }
  return events;
}

}  // namespace detail

Result<std::vector<AnimationEvents>> parse_events_sidecar(std::string_view text) {
  const nlohmann::json json = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) return make_error("not valid JSON");
  if (!json.is_object()) {
    return make_error("must be a JSON object mapping animation names to event lists");
  }
  std::vector<AnimationEvents> out;
  for (const auto& [animation, list] : json.items()) {
    Result<std::vector<ClipEvent>> events = detail::events_from_json(list);
    if (!events) return make_error("animation '", animation, "': ", events.error().message);
    out.push_back({animation, std::move(*events)});
  }
  return out;
}

}  // namespace inbetween::gltf
