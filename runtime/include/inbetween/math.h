// Quaternion and transform math on GLM types.
//
// Conventions (fixed here, relied on everywhere):
// - glm::quat is stored x, y, z, w in memory (glTF order); construct it with glm::quat(w, x, y, z).
// - Rotations act on column vectors: rotate(q, v) = q v q⁻¹. Rotating by p, then by q, equals
//   rotating by the product q * p.
// - Angles are radians.
// - EulerOrder names the matrix product: kZYX means R = Rz(z) · Ry(y) · Rx(x), so the vector is
//   rotated about X first, then Y, then Z (fixed axes). This is also the intrinsic order in which a
//   BVH file lists its channels ("Zrotation Yrotation Xrotation" is kZYX).
#pragma once

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

namespace inbetween {

// Hamilton product a·b: the rotation b followed by the rotation a.
glm::quat quat_mul(const glm::quat& a, const glm::quat& b);
// [w, -v]; the inverse of a unit quaternion.
glm::quat quat_conjugate(const glm::quat& q);
// conjugate / |q|²; q must not be zero.
glm::quat quat_inverse(const glm::quat& q);
// |q|, the four-dimensional Euclidean length.
float quat_norm(const glm::quat& q);
// The unit quaternion rotating by angle_rad about axis (need not be unit length, must not be zero).
glm::quat quat_from_axis_angle(const glm::vec3& axis, float angle_rad);

// A rotation as a unit axis and an angle in [0, π] (q and −q give the same result).
// For the identity the axis is +X and the angle 0.
struct AxisAngle {
  glm::vec3 axis;
  float angle_rad;
};
AxisAngle quat_to_axis_angle(const glm::quat& q);

// Rotates v by the unit quaternion q: the vector part of q [0, v] q⁻¹.
glm::vec3 quat_rotate(const glm::quat& q, const glm::vec3& v);

// True when a and b are the same rotation within tolerance per component, treating q and −q as
// equal (they are the same rotation on opposite sides of the 4D sphere).
bool same_rotation(const glm::quat& a, const glm::quat& b, float tolerance);

// The six Tait–Bryan orders; see the convention note at the top of this file.
enum class EulerOrder { kXYZ, kXZY, kYXZ, kYZX, kZXY, kZYX };

// angles_rad holds the angle about X, about Y and about Z (in that component order, whatever the
// order of application).
glm::quat quat_from_euler(const glm::vec3& angles_rad, EulerOrder order);
// Inverse of quat_from_euler. The middle angle of the order is returned in [−π/2, π/2]; at gimbal
// lock (middle angle ±π/2) the decomposition is not unique and one valid answer is returned.
glm::vec3 euler_from_quat(const glm::quat& q, EulerOrder order);

glm::mat3 quat_to_mat3(const glm::quat& q);
glm::mat4 quat_to_mat4(const glm::quat& q);

// A local transform: scale, then rotate, then translate (glTF's TRS order).
struct Transform {
  glm::vec3 translation{0.0f};
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
  glm::vec3 scale{1.0f};
};

// The affine matrix T · R · S of a transform.
glm::mat4 to_matrix(const Transform& transform);

}  // namespace inbetween
