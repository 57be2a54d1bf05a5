#include "inbetween/demo_mesh.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <utility>

#include "inbetween/demo_rig.h"
#include "inbetween/gltf_export.h"
#include "inbetween/math.h"
#include "inbetween/pose.h"

namespace inbetween::demo {

namespace {

constexpr float kPi = 3.14159265358979f;

// A blend reaches this fraction of a segment's length from the joint it shares with its neighbour.
constexpr float kBlendReach = 0.3f;

// A light grey-blue mannequin.
const glm::vec4 kBodyColor{0.62f, 0.66f, 0.72f, 1.0f};

// One body part: a capsule whose axis runs from `from` to `to` (model space, rest pose, metres).
// Its cross-section is an ellipse with half widths side_radius along `side` (made perpendicular
// to the axis) and other_radius across both; each end is half an ellipsoid reaching end_radius
// past the axis's end. It follows `joint`, blended with blend_from near `from` and blend_to near
// `to` when those are set.
struct Capsule {
  std::int32_t joint = 0;
  glm::vec3 from{0.0f}, to{0.0f}, side{1.0f, 0.0f, 0.0f};
  float side_radius = 0.0f, other_radius = 0.0f, end_radius = 0.0f;
  std::int32_t blend_from = kNoParent, blend_to = kNoParent;
  int sectors = 10;
};

// The rigid transform's inverse, with the last row exactly (0, 0, 0, 1), as glTF asks of inverse
// bind matrices.
glm::mat4 affine_inverse(const glm::mat4& m) {
  const glm::mat3 linear_inverse = glm::inverse(glm::mat3(m));
  glm::mat4 out(linear_inverse);
  out[3] = glm::vec4(-(linear_inverse * glm::vec3(m[3])), 1.0f);
  return out;
}

class BodyBuilder {
 public:
  explicit BodyBuilder(const Skeleton& skeleton) : skeleton_(skeleton) {
    rest_world_.resize(skeleton.joint_count());
    local_to_model(skeleton, skeleton.rest_pose(), rest_world_);
  }

  // The joint's index; a missing name is remembered for the error and stands in as joint 0.
  std::int32_t joint(std::string_view name) {
    const std::int32_t j = skeleton_.find_joint(name);
    if (j >= 0) return j;
    if (missing_.empty()) missing_ = std::string(name);
    return 0;
  }

  // The joint's rest position in model space.
  glm::vec3 at(std::string_view name) {
    return glm::vec3(rest_world_[std::size_t(joint(name))][3]);
  }

  void add(const Capsule& capsule) {
    const glm::vec3 span = capsule.to - capsule.from;
    const float length = glm::length(span);
    // Only a skeleton without the demo's joints (finish() reports it) puts both ends together.
    if (!(length > 0.0f)) return;
    const glm::vec3 axis = span / length;
    const glm::vec3 u = glm::normalize(capsule.side - axis * glm::dot(capsule.side, axis));
    // (u, axis, w) is right-handed, so the index order below faces outward.
    const glm::vec3 w = glm::cross(u, axis);
    const int sectors = capsule.sectors;

    auto vertex = [&](float s, glm::vec3 position, glm::vec3 normal) {
      mesh_.positions.push_back(position);
      mesh_.normals.push_back(glm::normalize(normal));
      push_influences(capsule, std::clamp(s / length, 0.0f, 1.0f));
    };
    // A ring at distance s along the axis; phi is the latitude on the rounded end (0 on the
    // straight part), which sets the ring's size and its normals' tilt.
    auto ring = [&](float s, float phi) {
      const float c = std::cos(phi);
      for (int j = 0; j < sectors; ++j) {
        const float theta = 2.0f * kPi * float(j) / float(sectors);
        const glm::vec3 offset = u * (capsule.side_radius * c * std::cos(theta)) +
                                 w * (capsule.other_radius * c * std::sin(theta));
        // The gradient of the end ellipsoid, which on the straight part (phi = 0) is the
        // elliptic cylinder's normal.
        const glm::vec3 normal = u * (c * std::cos(theta) / capsule.side_radius) +
                                 axis * (std::sin(phi) / capsule.end_radius) +
                                 w * (c * std::sin(theta) / capsule.other_radius);
        vertex(s, capsule.from + axis * s + offset, normal);
      }
    };

    const auto first = std::uint32_t(mesh_.positions.size());
    vertex(-capsule.end_radius, capsule.from - axis * capsule.end_radius, -axis);
    std::uint32_t rings = 0;
    for (float phi : {-kPi / 3.0f, -kPi / 6.0f, 0.0f}) {
      ring(capsule.end_radius * std::sin(phi), phi);
      ++rings;
    }
    // Rings where a blend starts and in the middle, so the weights vary along the segment.
    if (capsule.blend_from != kNoParent || capsule.blend_to != kNoParent) {
      for (float t : {kBlendReach, 0.5f, 1.0f - kBlendReach}) {
        ring(t * length, 0.0f);
        ++rings;
      }
    }
    for (float phi : {0.0f, kPi / 6.0f, kPi / 3.0f}) {
      ring(length + capsule.end_radius * std::sin(phi), phi);
      ++rings;
    }
    vertex(length + capsule.end_radius, capsule.to + axis * capsule.end_radius, axis);

    const auto n = std::uint32_t(sectors);
    const std::uint32_t bottom = first, top = first + 1 + rings * n;
    auto at_ring = [&](std::uint32_t r, std::uint32_t j) { return first + 1 + r * n + j % n; };
    for (std::uint32_t j = 0; j < n; ++j) {
      triangle(bottom, at_ring(0, j), at_ring(0, j + 1));
      for (std::uint32_t r = 0; r + 1 < rings; ++r) {
        const std::uint32_t a = at_ring(r, j), b = at_ring(r, j + 1);
        const std::uint32_t c = at_ring(r + 1, j + 1), d = at_ring(r + 1, j);
        triangle(a, c, b);
        triangle(a, d, c);
      }
      triangle(top, at_ring(rings - 1, j + 1), at_ring(rings - 1, j));
    }
  }

  Result<SkinnedMesh> finish() && {
    if (!missing_.empty()) {
      return make_error("demo mesh: the skeleton has no joint '", missing_,
                        "' (make_demo_mesh needs the demo rig's skeleton)");
    }
    mesh_.name = std::string(kDemoAssetName) + "Body";
    mesh_.base_color = kBodyColor;
    for (const glm::mat4& world : rest_world_) {
      mesh_.inverse_bind_matrices.push_back(affine_inverse(world));
    }
    return std::move(mesh_);
  }

 private:
  void triangle(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    mesh_.indices.insert(mesh_.indices.end(), {a, b, c});
  }

  // t: the vertex's place along the segment, 0 at `from`, 1 at `to`. Each blend rises linearly
  // from 0 at kBlendReach away to 1/2 at the shared joint, where the neighbour's blend gives the
  // same half, so the surface does not tear across the joint.
  void push_influences(const Capsule& capsule, float t) {
    const float from_weight = capsule.blend_from == kNoParent
                                  ? 0.0f
                                  : 0.5f * std::max(0.0f, (kBlendReach - t) / kBlendReach);
    const float to_weight = capsule.blend_to == kNoParent
                                ? 0.0f
                                : 0.5f * std::max(0.0f, (t - (1.0f - kBlendReach)) / kBlendReach);
    std::array<std::uint16_t, 4> joints{std::uint16_t(capsule.joint), 0, 0, 0};
    glm::vec4 weights(1.0f - from_weight - to_weight, 0.0f, 0.0f, 0.0f);
    int slot = 1;
    if (from_weight > 0.0f) {
      joints[std::size_t(slot)] = std::uint16_t(capsule.blend_from);
      weights[slot++] = from_weight;
    }
    if (to_weight > 0.0f) {
      joints[std::size_t(slot)] = std::uint16_t(capsule.blend_to);
      weights[slot] = to_weight;
    }
    mesh_.joints.push_back(joints);
    mesh_.weights.push_back(weights);
  }

  const Skeleton& skeleton_;
  std::vector<glm::mat4> rest_world_;
  SkinnedMesh mesh_;
  std::string missing_;
};

// A capsule from the values that vary; blends and sectors are set by the caller afterwards.
Capsule capsule(std::int32_t joint, glm::vec3 from, glm::vec3 to, glm::vec3 side, float side_radius,
                float other_radius, float end_radius) {
  Capsule c;
  c.joint = joint;
  c.from = from;
  c.to = to;
  c.side = side;
  c.side_radius = side_radius;
  c.other_radius = other_radius;
  c.end_radius = end_radius;
  return c;
}

const glm::vec3 kX{1.0f, 0.0f, 0.0f};
const glm::vec3 kY{0.0f, 1.0f, 0.0f};

void add_torso_and_head(BodyBuilder& body) {
  const std::int32_t hips = body.joint("Hips"), spine = body.joint("Spine");
  const std::int32_t chest = body.joint("Chest"), upper_chest = body.joint("UpperChest");
  const glm::vec3 up{0.0f, 1.0f, 0.0f};
  // Pelvis, abdomen, chest and upper chest: each blends into the next across their joint.
  Capsule pelvis =
      capsule(hips, body.at("Hips") - up * 0.09f, body.at("Spine"), kX, 0.15f, 0.105f, 0.07f);
  pelvis.blend_to = spine;
  body.add(pelvis);
  Capsule abdomen = capsule(spine, body.at("Spine"), body.at("Chest"), kX, 0.13f, 0.095f, 0.05f);
  abdomen.blend_from = hips;
  abdomen.blend_to = chest;
  body.add(abdomen);
  Capsule ribs = capsule(chest, body.at("Chest"), body.at("UpperChest"), kX, 0.15f, 0.105f, 0.05f);
  ribs.blend_from = spine;
  ribs.blend_to = upper_chest;
  body.add(ribs);
  Capsule shoulders = capsule(upper_chest, body.at("UpperChest"),
                              body.at("UpperChest") + up * 0.09f, kX, 0.165f, 0.11f, 0.06f);
  shoulders.blend_from = chest;
  body.add(shoulders);

  Capsule neck =
      capsule(body.joint("Neck"), body.at("Neck"), body.at("Head"), kX, 0.05f, 0.05f, 0.04f);
  neck.blend_to = body.joint("Head");
  body.add(neck);
  // The skull's crown is the HeadTop joint.
  constexpr float kSkullRadius = 0.075f;
  const glm::vec3 forward{0.0f, 0.0f, 0.01f};
  const glm::vec3 crown = body.at("HeadTop");
  body.add(capsule(body.joint("Head"), body.at("Head") + up * 0.065f + forward,
                   glm::vec3(crown.x, crown.y - kSkullRadius, crown.z) + forward, kX, kSkullRadius,
                   0.09f, kSkullRadius));
  const glm::vec3 chin = body.at("Jaw") + glm::vec3(0.0f, 0.03f, 0.01f);
  body.add(
      capsule(body.joint("Jaw"), chin - kX * 0.03f, chin + kX * 0.03f, kY, 0.03f, 0.03f, 0.03f));
  // The eyes are their own joints, so the idle clip's saccades and blink move them.
  for (const char* eye : {"LeftEye", "RightEye"}) {
    const glm::vec3 centre = body.at(eye) + glm::vec3(0.0f, 0.0f, 0.006f);
    Capsule ball = capsule(body.joint(eye), centre, centre + glm::vec3(0.0f, 0.0f, 0.004f), kX,
                           0.016f, 0.016f, 0.016f);
    ball.sectors = 8;
    body.add(ball);
  }
}

// One side's arm and leg; side is "Left" or "Right" and x_sign the sign of its X coordinates.
void add_limbs(BodyBuilder& body, const std::string& side, float x_sign) {
  auto joint = [&](const char* name) { return body.joint(side + name); };
  auto at = [&](const char* name) { return body.at(side + name); };
  const glm::vec3 outward{x_sign, 0.0f, 0.0f};

  body.add(capsule(joint("Shoulder"), at("Shoulder"), at("UpperArm"), kY, 0.045f, 0.045f, 0.045f));
  Capsule upper_arm =
      capsule(joint("UpperArm"), at("UpperArm"), at("LowerArm"), kY, 0.05f, 0.055f, 0.05f);
  upper_arm.blend_to = joint("LowerArm");
  body.add(upper_arm);
  Capsule forearm =
      capsule(joint("LowerArm"), at("LowerArm"), at("Hand"), kY, 0.04f, 0.045f, 0.04f);
  forearm.blend_from = joint("UpperArm");
  forearm.blend_to = joint("Hand");
  body.add(forearm);
  // A mitten from the wrist to the fingertips, flat across the palm; the thumb apart.
  body.add(capsule(joint("Hand"), at("Hand") + outward * 0.035f, at("Hand") + outward * 0.14f, kY,
                   0.022f, 0.045f, 0.035f));
  Capsule thumb =
      capsule(joint("HandThumb1"), at("HandThumb1"), at("HandThumb3"), kY, 0.016f, 0.016f, 0.016f);
  thumb.sectors = 8;
  body.add(thumb);

  Capsule thigh =
      capsule(joint("UpperLeg"), at("UpperLeg"), at("LowerLeg"), kX, 0.075f, 0.08f, 0.07f);
  thigh.blend_from = body.joint("Hips");
  thigh.blend_to = joint("LowerLeg");
  body.add(thigh);
  Capsule shin = capsule(joint("LowerLeg"), at("LowerLeg"), at("Foot"), kX, 0.055f, 0.06f, 0.05f);
  shin.blend_from = joint("UpperLeg");
  shin.blend_to = joint("Foot");
  body.add(shin);
  // Foot and toes lie along +Z with their soles on the ground (y = 0): the cross-section's
  // vertical half width is their axis's height.
  constexpr float kFootHalfHeight = 0.04f, kToesHalfHeight = 0.035f;
  const glm::vec3 ankle = at("Foot"), toes = at("Toes"), toes_end = at("ToesEnd");
  body.add(capsule(joint("Foot"), {ankle.x, kFootHalfHeight, ankle.z - 0.04f},
                   {ankle.x, kFootHalfHeight, toes.z}, kX, 0.045f, kFootHalfHeight, 0.045f));
  body.add(capsule(joint("Toes"), {toes.x, kToesHalfHeight, toes.z},
                   {toes.x, kToesHalfHeight, toes_end.z - 0.02f}, kX, 0.042f, kToesHalfHeight,
                   0.025f));
}

template <class T>
T must(Result<T> result) {
  if (!result) {
    std::fprintf(stderr, "inbetween::demo: %s\n", result.error().message.c_str());
    std::abort();
  }
  return std::move(result).value();
}

}  // namespace

Result<SkinnedMesh> make_demo_mesh(const Skeleton& skeleton) {
  BodyBuilder body(skeleton);
  add_torso_and_head(body);
  add_limbs(body, "Left", 1.0f);
  add_limbs(body, "Right", -1.0f);
  return std::move(body).finish();
}

const std::vector<std::uint8_t>& demo_glb() {
  // Built from constants, so a failure is a bug in this module: it aborts with the message.
  static const std::vector<std::uint8_t> bytes = [] {
    const Asset asset = make_demo_asset();
    const SkinnedMesh mesh = must(make_demo_mesh(asset.skeleton));
    const std::string glb = must(gltf::write_to_string(asset, gltf::FileFormat::kGlb, &mesh));
    return std::vector<std::uint8_t>(glb.begin(), glb.end());
  }();
  return bytes;
}

}  // namespace inbetween::demo
