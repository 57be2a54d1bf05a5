#include "inbetween/math.h"

#include <cmath>

#define GLM_ENABLE_EXPERIMENTAL
#include <glm/gtx/euler_angles.hpp>
#include <glm/gtx/quaternion.hpp>

namespace inbetween {

glm::quat quat_mul(const glm::quat& a, const glm::quat& b) { return a * b; }

glm::quat quat_conjugate(const glm::quat& q) { return glm::conjugate(q); }

glm::quat quat_inverse(const glm::quat& q) { return glm::inverse(q); }

float quat_norm(const glm::quat& q) { return glm::length(q); }

glm::quat quat_from_axis_angle(const glm::vec3& axis, float angle_rad) {
  return glm::angleAxis(angle_rad, glm::normalize(axis));
}

AxisAngle quat_to_axis_angle(const glm::quat& q_in) {
  // Pick the representative with w >= 0 so the angle lands in [0, π].
  const glm::quat q = q_in.w < 0.0f ? -q_in : q_in;
  const glm::vec3 v(q.x, q.y, q.z);
  const float sin_half = glm::length(v);
  if (sin_half < 1e-12f) return {glm::vec3(1.0f, 0.0f, 0.0f), 0.0f};
  // atan2 keeps full precision for both tiny and near-π angles, unlike acos(w).
  return {v / sin_half, 2.0f * std::atan2(sin_half, q.w)};
}

glm::vec3 quat_rotate(const glm::quat& q, const glm::vec3& v) { return q * v; }

bool same_rotation(const glm::quat& a, const glm::quat& b, float tolerance) {
  auto close = [tolerance](const glm::quat& x, const glm::quat& y) {
    return std::abs(x.x - y.x) <= tolerance && std::abs(x.y - y.y) <= tolerance &&
           std::abs(x.z - y.z) <= tolerance && std::abs(x.w - y.w) <= tolerance;
  };
  return close(a, b) || close(a, -b);
}

glm::quat quat_from_euler(const glm::vec3& angles_rad, EulerOrder order) {
  // Composing axis rotations as quaternions is exact; going through a matrix would round.
  const glm::quat rx = glm::angleAxis(angles_rad.x, glm::vec3(1, 0, 0));
  const glm::quat ry = glm::angleAxis(angles_rad.y, glm::vec3(0, 1, 0));
  const glm::quat rz = glm::angleAxis(angles_rad.z, glm::vec3(0, 0, 1));
  switch (order) {
    case EulerOrder::kXYZ: return rx * ry * rz;
    case EulerOrder::kXZY: return rx * rz * ry;
    case EulerOrder::kYXZ: return ry * rx * rz;
    case EulerOrder::kYZX: return ry * rz * rx;
    case EulerOrder::kZXY: return rz * rx * ry;
    case EulerOrder::kZYX: return rz * ry * rx;
  }
  return glm::quat(1, 0, 0, 0);
}

glm::vec3 euler_from_quat(const glm::quat& q, EulerOrder order) {
  const glm::mat4 m = glm::mat4_cast(glm::normalize(q));
  float a = 0, b = 0, c = 0;  // angles in the order's own sequence
  switch (order) {
    case EulerOrder::kXYZ: glm::extractEulerAngleXYZ(m, a, b, c); return {a, b, c};
    case EulerOrder::kXZY: glm::extractEulerAngleXZY(m, a, b, c); return {a, c, b};
    case EulerOrder::kYXZ: glm::extractEulerAngleYXZ(m, a, b, c); return {b, a, c};
    case EulerOrder::kYZX: glm::extractEulerAngleYZX(m, a, b, c); return {c, a, b};
    case EulerOrder::kZXY: glm::extractEulerAngleZXY(m, a, b, c); return {b, c, a};
    case EulerOrder::kZYX: glm::extractEulerAngleZYX(m, a, b, c); return {c, b, a};
  }
  return {0, 0, 0};
}

glm::mat3 quat_to_mat3(const glm::quat& q) { return glm::mat3_cast(q); }

glm::mat4 quat_to_mat4(const glm::quat& q) { return glm::mat4_cast(q); }

glm::mat4 to_matrix(const Transform& t) {
  glm::mat4 m = glm::mat4_cast(t.rotation);
  m[0] *= t.scale.x;
  m[1] *= t.scale.y;
  m[2] *= t.scale.z;
  m[3] = glm::vec4(t.translation, 1.0f);
  return m;
}

}  // namespace inbetween
