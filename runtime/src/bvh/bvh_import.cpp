#include "inbetween/bvh/bvh_import.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <optional>
#include <system_error>
#include <utility>
#include <vector>

#include "inbetween/clip.h"
#include "inbetween/math.h"
#include "inbetween/skeleton.h"
#include "inbetween/track.h"

namespace inbetween::bvh {

namespace {

// A channel of a joint: which value one number of a MOTION line sets.
enum class ChannelKind : std::uint8_t { kXpos, kYpos, kZpos, kXrot, kYrot, kZrot };
constexpr int kMaxChannelsPerJoint = 6;  // each kind at most once

bool is_position(ChannelKind kind) { return kind <= ChannelKind::kZpos; }
int axis_of(ChannelKind kind) { return int(kind) % 3; }

const char* name_of(ChannelKind kind) {
  static constexpr const char* kNames[] = {"Xposition", "Yposition", "Zposition",
                                           "Xrotation", "Yrotation", "Zrotation"};
  return kNames[int(kind)];
}

bool equals_ignoring_case(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           auto lower = [](char c) { return c >= 'A' && c <= 'Z' ? char(c - 'A' + 'a') : c; };
           return lower(x) == lower(y);
         });
}

std::optional<ChannelKind> parse_channel(std::string_view token) {
  for (int k = 0; k < kMaxChannelsPerJoint; ++k) {
    if (equals_ignoring_case(token, name_of(ChannelKind(k)))) return ChannelKind(k);
  }
  return std::nullopt;
}

bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// A token as a message shows it: a hostile file's megabyte-long "word" is cut to its start.
std::string shown(std::string_view token) {
  constexpr std::size_t kMaxShown = 40;
  if (token.size() <= kMaxShown) return std::string(token);
  return std::string(token.substr(0, kMaxShown)) + "…";
}

// A number as std::from_chars reads it (which takes ".5" and "1e-05"), plus a leading '+'. The
// whole token must be the number.
enum class NumberStatus { kOk, kNotANumber, kNotFinite };
NumberStatus parse_number(std::string_view token, double& out) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), out);
  if (token.empty() || ec != std::errc() || end != token.data() + token.size()) {
    // from_chars reports out-of-range values (1e999) as an error too: they are not finite.
    return ec == std::errc::result_out_of_range ? NumberStatus::kNotFinite
                                                : NumberStatus::kNotANumber;
  }
  return std::isfinite(out) ? NumberStatus::kOk : NumberStatus::kNotFinite;
}

struct Token {
  std::string_view text;  // empty at the end of the input (or of the line, for next_on_line)
  std::size_t line = 0;   // 1-based
};

// Splits the text into whitespace-separated tokens, counting lines ('\n'; a '\r' before it is
// whitespace, so CRLF and LF files read alike).
class Lexer {
 public:
  explicit Lexer(std::string_view text) : text_(text) {
    // A UTF-8 byte order mark, which some Windows tools write, is not part of the first keyword.
    if (text_.substr(0, 3) == "\xEF\xBB\xBF") pos_ = 3;
  }

  // The next token, on whatever line.
  Token next() {
    while (pos_ < text_.size() && (is_blank(text_[pos_]) || text_[pos_] == '\n')) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    return take();
  }

  // The next token if it is on the current line, else an empty one (and the line is left
  // unread).
  Token next_on_line() {
    while (pos_ < text_.size() && is_blank(text_[pos_])) ++pos_;
    if (pos_ < text_.size() && text_[pos_] == '\n') return Token{{}, line_};
    return take();
  }

  // The rest of the current line (without its '\r\n' or '\n'), which is consumed with its line
  // end; its number is line() before the call.
  std::string_view take_line() {
    const std::size_t end = std::min(text_.find('\n', pos_), text_.size());
    std::string_view line = text_.substr(pos_, end - pos_);
    pos_ = end;
    if (pos_ < text_.size()) {
      ++pos_;
      ++line_;
    }
    return line;
  }

  bool at_end() const { return pos_ >= text_.size(); }
  std::size_t line() const { return line_; }
  std::size_t remaining_bytes() const { return text_.size() - pos_; }

 private:
  Token take() {
    const std::size_t start = pos_;
    while (pos_ < text_.size() && !is_blank(text_[pos_]) && text_[pos_] != '\n') ++pos_;
    return Token{text_.substr(start, pos_ - start), line_};
  }

  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t line_ = 1;
};

// A ROOT or JOINT of the HIERARCHY as the file declares it.
struct JointDecl {
  std::string name;
  std::int32_t parent = kNoParent;
  std::size_t line = 0;  // of its ROOT/JOINT keyword
  glm::dvec3 offset{0.0};
  bool has_offset = false;
  bool has_channels = false;
  std::array<ChannelKind, kMaxChannelsPerJoint> channels{};
  int channel_count = 0;
};

struct Hierarchy {
  std::vector<JointDecl> joints;
  std::size_t channel_count = 0;  // values per MOTION line
};

// Everything the parsing functions share: the message prefix (the file name), the options and
// the warnings collected.
struct Context {
  const std::string& source;
  const ImportOptions& options;
  std::vector<std::string>& warnings;

  template <class... Parts>
  Error error_at(std::size_t line, const Parts&... parts) const {
    return make_error(source, " line ", line, ": ", parts...);
  }
};

Result<glm::dvec3> parse_offset(Lexer& lexer, const Context& ctx, std::size_t line) {
  glm::dvec3 offset(0.0);
  for (int axis = 0; axis < 3; ++axis) {
    const Token token = lexer.next_on_line();
    if (token.text.empty()) {
      return ctx.error_at(line, "OFFSET has ", axis, " values, it needs 3 (x y z)");
    }
    const NumberStatus status = parse_number(token.text, offset[axis]);
    if (status != NumberStatus::kOk) {
      return ctx.error_at(line, "OFFSET value '", shown(token.text), "' is not ",
                          status == NumberStatus::kNotFinite ? "a finite number" : "a number");
    }
  }
  if (const Token extra = lexer.next_on_line(); !extra.text.empty()) {
    return ctx.error_at(line, "OFFSET has more than 3 values ('", shown(extra.text), "')");
  }
  return offset;
}

Status parse_channels(Lexer& lexer, const Context& ctx, std::size_t line, JointDecl& joint) {
  const Token count_token = lexer.next();
  int count = -1;
  const auto [end, ec] = std::from_chars(count_token.text.data(),
                                         count_token.text.data() + count_token.text.size(), count);
  if (count_token.text.empty() || ec != std::errc() ||
      end != count_token.text.data() + count_token.text.size() || count < 0 ||
      count > kMaxChannelsPerJoint) {
    return ctx.error_at(count_token.line, "CHANNELS of '", joint.name, "' wants a count from 0 to ",
                        kMaxChannelsPerJoint, ", got '", shown(count_token.text), "'");
  }
  for (int c = 0; c < count; ++c) {
    const Token token = lexer.next();
    if (token.text.empty()) {
      return ctx.error_at(line, "the file ends inside the CHANNELS of '", joint.name, "'");
    }
    const std::optional<ChannelKind> kind = parse_channel(token.text);
    if (!kind) {
      return ctx.error_at(token.line, "unknown channel '", shown(token.text), "' of '", joint.name,
                          "' (known: Xposition Yposition Zposition Xrotation Yrotation "
                          "Zrotation)");
    }
    const auto used = joint.channels.begin() + joint.channel_count;
    if (std::find(joint.channels.begin(), used, *kind) != used) {
      return ctx.error_at(token.line, "channel ", name_of(*kind), " of '", joint.name,
                          "' is listed twice");
    }
    joint.channels[std::size_t(joint.channel_count++)] = *kind;
  }
  joint.has_channels = true;
  return {};
}

// After ROOT NAME, JOINT NAME or End Site: the rest of the header line, up to a '{' that may end
// it, or else a '{' as the next token. Returns the words of the name.
Result<std::string> parse_header(Lexer& lexer, const Context& ctx, const Token& keyword,
                                 bool named) {
  std::string name;
  bool opened = false;
  for (Token word = lexer.next_on_line(); !word.text.empty(); word = lexer.next_on_line()) {
    if (word.text == "{") {
      opened = true;
      break;
    }
    // End Site lines may carry a name of their own, which says nothing we keep.
    if (!named) continue;
    if (!name.empty()) name += ' ';
    name += word.text;
  }
  if (named && name.empty()) return ctx.error_at(keyword.line, keyword.text, " has no name");
  if (opened) return name;
  const Token brace = lexer.next();
  if (brace.text != "{") {
    return ctx.error_at(brace.line, "expected '{' after ",
                        named ? std::string(keyword.text) + " " + name : std::string("End Site"),
                        ", got '",
                        brace.text.empty() ? std::string("end of file") : shown(brace.text), "'");
  }
  return name;
}

// What is open while the hierarchy is read: a joint (its index) or an End Site.
struct OpenBlock {
  std::int32_t joint = -1;  // -1 for an End Site
  std::size_t line = 0;
  bool end_site_has_offset = false;
};

// HIERARCHY up to (and including) the MOTION keyword.
Result<Hierarchy> parse_hierarchy(Lexer& lexer, const Context& ctx) {
  const Token first = lexer.next();
  if (!equals_ignoring_case(first.text, "HIERARCHY")) {
    return ctx.error_at(first.line, "expected HIERARCHY, got '",
                        first.text.empty() ? std::string("end of file") : shown(first.text), "'");
  }
  Hierarchy hierarchy;
  std::vector<OpenBlock> open;
  for (;;) {
    const Token token = lexer.next();
    const std::string_view word = token.text;
    if (word.empty()) {
      if (open.empty()) return ctx.error_at(token.line, "the file ends before MOTION");
      const OpenBlock& block = open.back();
      return ctx.error_at(token.line, "the file ends inside ",
                          block.joint < 0 ? std::string("an End Site")
                                          : "'" + hierarchy.joints[block.joint].name + "'",
                          " opened on line ", block.line);
    }
    const bool in_joint = !open.empty() && open.back().joint >= 0;
    if (equals_ignoring_case(word, "ROOT") || equals_ignoring_case(word, "JOINT")) {
      const bool root = equals_ignoring_case(word, "ROOT");
      if (root != open.empty()) {
        return ctx.error_at(token.line,
                            root ? "ROOT inside another joint" : "JOINT outside a ROOT");
      }
      if (!root && !in_joint) return ctx.error_at(token.line, "JOINT inside an End Site");
      if (!root && !hierarchy.joints[open.back().joint].has_channels) {
        return ctx.error_at(token.line, "'", hierarchy.joints[open.back().joint].name,
                            "' has no CHANNELS before its first child");
      }
      if (hierarchy.joints.size() >= ctx.options.max_joints) {
        return ctx.error_at(token.line, "more than ", ctx.options.max_joints,
                            " joints (ImportOptions::max_joints)");
      }
      Result<std::string> name = parse_header(lexer, ctx, token, true);
      if (!name) return name.error();
      JointDecl joint;
      joint.name = std::move(*name);
      joint.parent = root ? kNoParent : open.back().joint;
      joint.line = token.line;
      hierarchy.joints.push_back(std::move(joint));
      open.push_back({std::int32_t(hierarchy.joints.size() - 1), token.line, false});
    } else if (equals_ignoring_case(word, "End")) {
      const Token site = lexer.next_on_line();
      if (!equals_ignoring_case(site.text, "Site")) {
        return ctx.error_at(token.line, "expected 'End Site', got 'End ", shown(site.text), "'");
      }
      if (!in_joint) return ctx.error_at(token.line, "End Site outside a joint");
      if (!hierarchy.joints[open.back().joint].has_channels) {
        return ctx.error_at(token.line, "'", hierarchy.joints[open.back().joint].name,
                            "' has no CHANNELS before its End Site");
      }
      Result<std::string> ignored = parse_header(lexer, ctx, token, false);
      if (!ignored) return ignored.error();
      open.push_back({-1, token.line, false});
    } else if (equals_ignoring_case(word, "OFFSET")) {
      if (open.empty()) return ctx.error_at(token.line, "OFFSET outside a joint");
      OpenBlock& block = open.back();
      bool& has_offset =
          block.joint < 0 ? block.end_site_has_offset : hierarchy.joints[block.joint].has_offset;
      if (has_offset) return ctx.error_at(token.line, "a second OFFSET in one block");
      Result<glm::dvec3> offset = parse_offset(lexer, ctx, token.line);
      if (!offset) return offset.error();
      has_offset = true;
      if (block.joint >= 0) hierarchy.joints[block.joint].offset = *offset;
    } else if (equals_ignoring_case(word, "CHANNELS")) {
      if (!in_joint) {
        return ctx.error_at(token.line,
                            open.empty() ? "CHANNELS outside a joint" : "CHANNELS in an End Site");
      }
      JointDecl& joint = hierarchy.joints[open.back().joint];
      if (joint.has_channels) {
        return ctx.error_at(token.line, "a second CHANNELS for '", joint.name, "'");
      }
      if (Status status = parse_channels(lexer, ctx, token.line, joint); !status) {
        return status.error();
      }
      hierarchy.channel_count += std::size_t(joint.channel_count);
    } else if (word == "}") {
      if (open.empty()) return ctx.error_at(token.line, "'}' without a matching '{'");
      const OpenBlock block = open.back();
      open.pop_back();
      if (block.joint < 0) {
        if (!block.end_site_has_offset) {
          return ctx.error_at(token.line, "the End Site opened on line ", block.line,
                              " has no OFFSET");
        }
        continue;
      }
      const JointDecl& joint = hierarchy.joints[block.joint];
      if (!joint.has_offset || !joint.has_channels) {
        return ctx.error_at(token.line, "'", joint.name, "' (line ", joint.line, ") has no ",
                            joint.has_offset ? "CHANNELS" : "OFFSET");
      }
    } else if (equals_ignoring_case(word, "MOTION")) {
      if (!open.empty()) {
        return ctx.error_at(token.line, "MOTION inside '",
                            open.back().joint < 0 ? std::string("End Site")
                                                  : hierarchy.joints[open.back().joint].name,
                            "': a '}' is missing");
      }
      if (hierarchy.joints.empty()) return ctx.error_at(token.line, "MOTION before any ROOT");
      return hierarchy;
    } else {
      return ctx.error_at(token.line, "unexpected '", shown(word), "' in the HIERARCHY");
    }
  }
}

struct MotionHeader {
  std::uint64_t frames = 0;
  double frame_time_s = 0.0;
  std::size_t frames_line = 0;  // where Frames is, for messages about missing frames
};

// The value of "Frames: N" (frame_time false) or "Frame Time: T" (true), which may be glued to
// the colon ("Frames:344") or separated from it by spaces or a tab, alone on its line.
Result<Token> header_value(Lexer& lexer, const Context& ctx, bool frame_time) {
  const std::string_view label = frame_time ? "Frame Time:" : "Frames:";
  Token token = lexer.next();
  const std::size_t line = token.line;
  if (frame_time) {
    if (!equals_ignoring_case(token.text, "Frame")) {
      return ctx.error_at(line, "expected 'Frame Time:', got '",
                          token.text.empty() ? std::string("end of file") : shown(token.text), "'");
    }
    token = lexer.next_on_line();
  }
  const std::string_view keyword = frame_time ? "Time:" : "Frames:";
  if (!equals_ignoring_case(token.text.substr(0, keyword.size()), keyword)) {
    return ctx.error_at(line, "expected '", label, "', got '",
                        token.text.empty() ? std::string("end of line") : shown(token.text), "'");
  }
  Token value{token.text.substr(keyword.size()), line};
  if (value.text.empty()) value = lexer.next_on_line();
  if (value.text.empty()) return ctx.error_at(line, label, " has no value");
  if (const Token extra = lexer.next_on_line(); !extra.text.empty()) {
    return ctx.error_at(line, "unexpected '", shown(extra.text), "' after ", label, " ",
                        shown(value.text));
  }
  return value;
}

Result<MotionHeader> parse_motion_header(Lexer& lexer, const Context& ctx,
                                         const Hierarchy& hierarchy) {
  MotionHeader header;
  Result<Token> frames = header_value(lexer, ctx, false);
  if (!frames) return frames.error();
  header.frames_line = frames->line;
  const std::string_view text = frames->text;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), header.frames);
  if (ec != std::errc() || end != text.data() + text.size()) {
    return ctx.error_at(frames->line, "Frames '", shown(text), "' is not a whole number");
  }
  // The cost bound, before anything is allocated for the frames.
  if (header.frames > ctx.options.max_motion_values / hierarchy.channel_count) {
    return ctx.error_at(frames->line, "Frames: ", header.frames, " of ", hierarchy.channel_count,
                        " channels is more than ", ctx.options.max_motion_values,
                        " values (ImportOptions::max_motion_values)");
  }
  Result<Token> time = header_value(lexer, ctx, true);
  if (!time) return time.error();
  const NumberStatus status = parse_number(time->text, header.frame_time_s);
  if (status != NumberStatus::kOk || header.frame_time_s <= 0.0) {
    return ctx.error_at(time->line, "Frame Time '", shown(time->text),
                        "' is not a positive number of seconds");
  }
  // The value ends its line; the frames start on the next one.
  (void)lexer.take_line();
  return header;
}

// One joint's share of the frames: what each MOTION line adds to its tracks.
struct JointMotion {
  bool has_position = false;
  bool has_rotation = false;
  EulerOrder order = EulerOrder::kZYX;
  std::vector<float> positions;  // x, y, z per frame, scaled
  std::vector<float> rotations;  // x, y, z, w per frame
};

// The order whose matrix product lists the axes as the channels do: "Zrotation Xrotation
// Yrotation" is R = Rz · Rx · Ry, kZXY. Axes a joint does not rotate about go last (their angle is
// 0, so where they go does not matter).
EulerOrder euler_order_of(const JointDecl& joint) {
  std::array<int, 3> axes{};
  int n = 0;
  for (int c = 0; c < joint.channel_count; ++c) {
    if (!is_position(joint.channels[c])) axes[std::size_t(n++)] = axis_of(joint.channels[c]);
  }
  for (int axis = 0; axis < 3; ++axis) {
    if (std::find(axes.begin(), axes.begin() + n, axis) == axes.begin() + n) {
      axes[std::size_t(n++)] = axis;
    }
  }
  const int code = axes[0] * 100 + axes[1] * 10 + axes[2];
  switch (code) {
    case 12:
      return EulerOrder::kXYZ;
    case 21:
      return EulerOrder::kXZY;
    case 102:
      return EulerOrder::kYXZ;
    case 120:
      return EulerOrder::kYZX;
    case 201:
      return EulerOrder::kZXY;
    default:
      return EulerOrder::kZYX;  // 210
  }
}

std::vector<JointMotion> plan_motion(const Hierarchy& hierarchy, std::uint64_t reserve_frames) {
  std::vector<JointMotion> motion(hierarchy.joints.size());
  for (std::size_t j = 0; j < hierarchy.joints.size(); ++j) {
    const JointDecl& joint = hierarchy.joints[j];
    JointMotion& m = motion[j];
    for (int c = 0; c < joint.channel_count; ++c) {
      (is_position(joint.channels[c]) ? m.has_position : m.has_rotation) = true;
    }
    m.order = euler_order_of(joint);
    if (m.has_position) m.positions.reserve(reserve_frames * 3);
    if (m.has_rotation) m.rotations.reserve(reserve_frames * 4);
  }
  return motion;
}

// Reads one MOTION line (frame index frame, 0-based) into every joint's motion.
Status read_frame(std::string_view text, std::size_t line, std::uint64_t frame,
                  const Hierarchy& hierarchy, const Context& ctx,
                  std::vector<JointMotion>& motion) {
  std::size_t pos = 0;
  std::size_t values_read = 0;
  auto next_token = [&]() -> std::string_view {
    while (pos < text.size() && is_blank(text[pos])) ++pos;
    const std::size_t start = pos;
    while (pos < text.size() && !is_blank(text[pos])) ++pos;
    return text.substr(start, pos - start);
  };
  constexpr double kRadiansPerDegree = std::numbers::pi / 180.0;
  const double scale = ctx.options.scale;
  for (std::size_t j = 0; j < hierarchy.joints.size(); ++j) {
    const JointDecl& joint = hierarchy.joints[j];
    glm::dvec3 position = joint.offset;
    glm::dvec3 angles_deg(0.0);
    for (int c = 0; c < joint.channel_count; ++c) {
      const std::string_view token = next_token();
      if (token.empty()) {
        return ctx.error_at(line, "frame ", frame + 1, " has ", values_read,
                            " values, the hierarchy has ", hierarchy.channel_count, " channels");
      }
      double value = 0.0;
      const NumberStatus status = parse_number(token, value);
      if (status != NumberStatus::kOk) {
        return ctx.error_at(line, "frame ", frame + 1, " value ", values_read + 1, " ('",
                            shown(token), "', ", joint.name, " ", name_of(joint.channels[c]),
                            ") is not ",
                            status == NumberStatus::kNotFinite ? "a finite number" : "a number");
      }
      ++values_read;
      const ChannelKind kind = joint.channels[c];
      (is_position(kind) ? position : angles_deg)[axis_of(kind)] = value;
    }
    JointMotion& m = motion[j];
    if (m.has_position) {
      for (int axis = 0; axis < 3; ++axis) m.positions.push_back(float(position[axis] * scale));
    }
    if (m.has_rotation) {
      const glm::quat q = quat_from_euler(glm::vec3(angles_deg * kRadiansPerDegree), m.order);
      m.rotations.insert(m.rotations.end(), {q.x, q.y, q.z, q.w});
    }
  }
  if (!next_token().empty()) {
    std::size_t total = values_read + 1;
    while (!next_token().empty()) ++total;
    return ctx.error_at(line, "frame ", frame + 1, " has ", total, " values, the hierarchy has ",
                        hierarchy.channel_count, " channels");
  }
  return {};
}

bool blank_line(std::string_view line) { return std::all_of(line.begin(), line.end(), is_blank); }

// Every frame line after the header; blank lines are skipped, lines after the declared frames
// ignored with a warning.
Result<std::vector<JointMotion>> read_frames(Lexer& lexer, const Context& ctx,
                                             const Hierarchy& hierarchy,
                                             const MotionHeader& header) {
  // Each value takes at least two bytes (a digit and a separator), so the file itself bounds what
  // is worth reserving, whatever Frames says.
  const std::uint64_t fit =
      lexer.remaining_bytes() / std::max<std::size_t>(1, 2 * hierarchy.channel_count) + 1;
  std::vector<JointMotion> motion = plan_motion(hierarchy, std::min(header.frames, fit));
  std::uint64_t frame = 0;
  while (frame < header.frames) {
    if (lexer.at_end()) {
      return ctx.error_at(lexer.line(), "the file ends after ", frame, " of the ", header.frames,
                          " frames that Frames (line ", header.frames_line, ") declares");
    }
    const std::size_t line_number = lexer.line();
    const std::string_view line = lexer.take_line();
    if (blank_line(line)) continue;
    if (Status status = read_frame(line, line_number, frame, hierarchy, ctx, motion); !status) {
      return status.error();
    }
    ++frame;
  }
  std::size_t extra = 0, first_extra = 0;
  while (!lexer.at_end()) {
    const std::size_t line_number = lexer.line();
    if (!blank_line(lexer.take_line()) && extra++ == 0) first_extra = line_number;
  }
  if (extra) {
    ctx.warnings.push_back("line " + std::to_string(first_extra) + ": " + std::to_string(extra) +
                           " lines after the " + std::to_string(header.frames) +
                           " declared frames are ignored");
  }
  return motion;
}

Result<Skeleton> build_skeleton(const Hierarchy& hierarchy, const Context& ctx) {
  std::vector<std::string> names;
  std::vector<std::int32_t> parents;
  std::vector<Transform> rest;
  for (const JointDecl& joint : hierarchy.joints) {
    names.push_back(joint.name);
    parents.push_back(joint.parent);
    Transform transform;
    transform.translation = glm::vec3(joint.offset * double(ctx.options.scale));
    rest.push_back(transform);
  }
  Result<Skeleton> skeleton = Skeleton::make(std::move(names), std::move(parents), std::move(rest));
  if (!skeleton) return make_error(ctx.source, ": ", skeleton.error().message);
  return skeleton;
}

// The clip: per joint a translation track (position channels) and a rotation track (rotation
// channels). Each joint's frames are freed once its tracks are built, so the import never holds
// two copies of the whole motion.
Result<Clip> build_clip(const Hierarchy& hierarchy, std::vector<JointMotion> motion,
                        const MotionHeader& header, const std::string& clip_name,
                        const Context& ctx) {
  std::vector<float> times(header.frames);
  for (std::uint64_t i = 0; i < header.frames; ++i) {
    times[i] = float(double(i) * header.frame_time_s);
  }
  std::vector<Channel> channels;
  for (std::size_t j = 0; j < motion.size(); ++j) {
    JointMotion& m = motion[j];
    const std::string& joint = hierarchy.joints[j].name;
    for (const TargetPath path : {TargetPath::kTranslation, TargetPath::kRotation}) {
      const bool rotation = path == TargetPath::kRotation;
      if (!(rotation ? m.has_rotation : m.has_position)) continue;
      TrackOptions options;
      options.warnings = &ctx.warnings;
      options.context = "joint '" + joint + "' " + to_string(path);
      Result<Track> track =
          Track::make(rotation ? ValueType::kQuat : ValueType::kVec3, Interpolation::kLinear, times,
                      rotation ? m.rotations : m.positions, 0, options);
      if (!track) {
        return make_error(ctx.source, ": ", track.error().message, " (Frame Time ",
                          header.frame_time_s, ", ", header.frames, " frames)");
      }
      Channel channel;
      channel.target.joint = std::int32_t(j);
      channel.target.path = path;
      channel.track = std::move(*track);
      channels.push_back(std::move(channel));
    }
    m = JointMotion{};
  }
  Result<Clip> clip = Clip::make(clip_name, std::move(channels), hierarchy.joints.size());
  if (!clip) return make_error(ctx.source, ": ", clip.error().message);
  return clip;
}

}  // namespace

namespace {

// The import proper. source prefixes every message (the file name, or the name given to
// load_memory); name is the asset's and the clip's.
Result<Asset> import_text(std::string_view text, std::string name, const std::string& source,
                          const ImportOptions& options) {
  if (!std::isfinite(options.scale) || options.scale <= 0.0f) {
    return make_error(source, ": the BVH scale must be a finite number > 0, got ", options.scale);
  }
  if (text.size() > options.max_file_bytes) {
    return make_error(source, ": ", text.size(), " bytes is more than the limit of ",
                      options.max_file_bytes, " (ImportOptions::max_file_bytes)");
  }
  Asset asset;
  asset.name = std::move(name);
  const Context ctx{source, options, asset.warnings};
  Lexer lexer(text);
  Result<Hierarchy> hierarchy = parse_hierarchy(lexer, ctx);
  if (!hierarchy) return hierarchy.error();
  if (hierarchy->channel_count == 0) {
    return ctx.error_at(lexer.line(), "the HIERARCHY declares no channels, so there is no motion");
  }
  Result<MotionHeader> header = parse_motion_header(lexer, ctx, *hierarchy);
  if (!header) return header.error();
  Result<std::vector<JointMotion>> motion = read_frames(lexer, ctx, *hierarchy, *header);
  if (!motion) return motion.error();
  Result<Skeleton> skeleton = build_skeleton(*hierarchy, ctx);
  if (!skeleton) return skeleton.error();
  asset.skeleton = std::move(*skeleton);
  if (header->frames == 0) {
    asset.warnings.push_back("Frames: 0, so the file has no clip");
    return asset;
  }
  Result<Clip> clip = build_clip(*hierarchy, std::move(*motion), *header, asset.name, ctx);
  if (!clip) return clip.error();
  asset.clips.push_back(std::move(*clip));
  return asset;
}

}  // namespace

Result<Asset> load_memory(std::string_view text, std::string name, const ImportOptions& options) {
  const std::string source = name;
  return import_text(text, std::move(name), source, options);
}

Result<Asset> load_file(const std::filesystem::path& path, const ImportOptions& options) {
  const std::string source = path.filename().string();
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) return make_error(source, ": ", ec.message());
  if (size > options.max_file_bytes) {
    return make_error(source, ": ", size, " bytes is more than the limit of ",
                      options.max_file_bytes, " (ImportOptions::max_file_bytes)");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return make_error(source, ": cannot open the file");
  std::string text(size, '\0');
  in.read(text.data(), std::streamsize(size));
  if (std::size_t(in.gcount()) != size) return make_error(source, ": the file could not be read");
  return import_text(text, path.stem().string(), source, options);
}

}  // namespace inbetween::bvh
