#include "inbetween/asset.h"

#include <charconv>
#include <string>

namespace inbetween {

Result<std::size_t> find_clip(const Asset& asset, std::string_view selector) {
  for (std::size_t i = 0; i < asset.clips.size(); ++i) {
    if (asset.clips[i].name() == selector) return i;
  }
  std::size_t index = 0;
  const auto result = std::from_chars(selector.data(), selector.data() + selector.size(), index);
  if (result.ec == std::errc() && result.ptr == selector.data() + selector.size() &&
      index < asset.clips.size()) {
    return index;
  }
  std::string names;
  for (std::size_t i = 0; i < asset.clips.size(); ++i) {
    names += (i ? ", '" : "'") + asset.clips[i].name() + "'";
  }
  return make_error("no animation '", selector, "' in ", asset.name, " (it has ",
                    asset.clips.size(), ": ", names.empty() ? std::string("none") : names, ")");
}

}  // namespace inbetween
