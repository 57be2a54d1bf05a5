// Quaternion and transform math, each identity checked on seeded random inputs against the
// hand-written double-precision references of test_util.h.
#include "inbetween/math.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "test_util.h"

namespace inbetween {
namespace {

using test::hamilton;
using test::kPi;
using test::Q;
using test::Random;

constexpr int kTrials = 500;

glm::dvec3 dvec(const glm::vec3& v) { return glm::dvec3(v); }
glm::vec3 fvec(const glm::dvec3& v) { return glm::vec3(v); }

glm::dmat3 dmat(const glm::mat3& m) { return glm::dmat3(m); }

// A matrix from its rows, as written on paper.
glm::dmat3 from_rows(const std::array<double, 9>& r) {
  glm::dmat3 m;
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) m[col][row] = r[row * 3 + col];
  }
  return m;
}
// The elementary rotations, for column vectors (right-handed, counter-clockwise).
glm::dmat3 rot_x(double a) {
  const double c = std::cos(a), s = std::sin(a);
  return from_rows({1, 0, 0, 0, c, -s, 0, s, c});
}
glm::dmat3 rot_y(double a) {
  const double c = std::cos(a), s = std::sin(a);
  return from_rows({c, 0, s, 0, 1, 0, -s, 0, c});
}
glm::dmat3 rot_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  return from_rows({c, -s, 0, s, c, 0, 0, 0, 1});
}

struct OrderCase {
  EulerOrder order;
  const char* name;
  int axes[3];  // axis of each factor of the product, left to right (0 = X, 1 = Y, 2 = Z)
};
constexpr OrderCase kOrders[] = {
    {EulerOrder::kXYZ, "XYZ", {0, 1, 2}}, {EulerOrder::kXZY, "XZY", {0, 2, 1}},
    {EulerOrder::kYXZ, "YXZ", {1, 0, 2}}, {EulerOrder::kYZX, "YZX", {1, 2, 0}},
    {EulerOrder::kZXY, "ZXY", {2, 0, 1}}, {EulerOrder::kZYX, "ZYX", {2, 1, 0}},
};

// The product of the three elementary matrices in the order's stated sequence; angles are
// indexed by axis (x, y, z) whatever the order.
glm::dmat3 euler_matrix(const glm::dvec3& angles, const OrderCase& order) {
  glm::dmat3 m(1.0);
  for (int axis : order.axes) {
    const double a = angles[axis];
    m = m * (axis == 0 ? rot_x(a) : axis == 1 ? rot_y(a) : rot_z(a));
  }
  return m;
}

// The rotation matrix of q, from the rotated basis vectors (its columns), computed by sandwich.
glm::dmat3 matrix_by_sandwich(const Q& q) {
  return glm::dmat3(test::sandwich(q, {1, 0, 0}), test::sandwich(q, {0, 1, 0}),
                    test::sandwich(q, {0, 0, 1}));
}

double wrap_angle(double a) { return std::remainder(a, 2.0 * kPi); }

TEST(QuatMul, MatchesHamiltonDefinition) {
  Random rng(1);
  for (int i = 0; i < kTrials; ++i) {
    const Q a = rng.any_quat(), b = rng.any_quat();
    const Q got = test::from_glm(quat_mul(test::to_glm(a), test::to_glm(b)));
    EXPECT_TRUE(test::near_quat(got, hamilton(a, b), 1e-5)) << "trial " << i;
  }
}

TEST(QuatMul, BasisUnitsFollowHamiltonsRules) {
  // i² = j² = k² = ijk = −1, ij = k, jk = i, ki = j, ji = −k.
  const glm::quat one(1, 0, 0, 0), i(0, 1, 0, 0), j(0, 0, 1, 0), k(0, 0, 0, 1);
  EXPECT_EQ(quat_mul(i, i), -one);
  EXPECT_EQ(quat_mul(j, j), -one);
  EXPECT_EQ(quat_mul(k, k), -one);
  EXPECT_EQ(quat_mul(quat_mul(i, j), k), -one);
  EXPECT_EQ(quat_mul(i, j), k);
  EXPECT_EQ(quat_mul(j, k), i);
  EXPECT_EQ(quat_mul(k, i), j);
  EXPECT_EQ(quat_mul(j, i), -k);
}

TEST(QuatMul, IsAssociativeButNotCommutative) {
  Random rng(2);
  int non_commuting = 0;
  for (int i = 0; i < kTrials; ++i) {
    const glm::quat a = test::to_glm(rng.unit_quat()), b = test::to_glm(rng.unit_quat()),
                    c = test::to_glm(rng.unit_quat());
    EXPECT_TRUE(test::near_quat(test::from_glm(quat_mul(quat_mul(a, b), c)),
                                test::from_glm(quat_mul(a, quat_mul(b, c))), 1e-5));
    if (!test::near_quat(test::from_glm(quat_mul(a, b)), test::from_glm(quat_mul(b, a)), 1e-3)) {
      ++non_commuting;
    }
  }
  EXPECT_GT(non_commuting, kTrials * 9 / 10);
}

TEST(QuatConjugate, NegatesTheVectorPart) {
  Random rng(3);
  for (int i = 0; i < kTrials; ++i) {
    const glm::quat q = test::to_glm(rng.any_quat());
    const glm::quat c = quat_conjugate(q);
    EXPECT_EQ(c.w, q.w);
    EXPECT_EQ(c.x, -q.x);
    EXPECT_EQ(c.y, -q.y);
    EXPECT_EQ(c.z, -q.z);
    // q q* = |q|², a real number; (ab)* = b* a*.
    const Q qq = test::from_glm(quat_mul(q, c));
    EXPECT_TRUE(test::near_quat(qq, Q{test::norm2(test::from_glm(q)), 0, 0, 0}, 1e-5));
    const glm::quat b = test::to_glm(rng.any_quat());
    EXPECT_TRUE(test::near_quat(test::from_glm(quat_conjugate(quat_mul(q, b))),
                                test::from_glm(quat_mul(quat_conjugate(b), c)), 1e-5));
  }
}

TEST(QuatInverse, IsTwoSidedInverseForNonUnitQuaternions) {
  Random rng(4);
  for (int i = 0; i < kTrials; ++i) {
    const Q qd = rng.any_quat();
    const glm::quat q = test::to_glm(qd);
    const glm::quat inv = quat_inverse(q);
    EXPECT_TRUE(test::near_quat(test::from_glm(quat_mul(q, inv)), Q{1, 0, 0, 0}, 1e-5))
        << "trial " << i << " |q| = " << std::sqrt(test::norm2(qd));
    EXPECT_TRUE(test::near_quat(test::from_glm(quat_mul(inv, q)), Q{1, 0, 0, 0}, 1e-5));
    // q⁻¹ = q* / |q|², by hand.
    EXPECT_TRUE(test::near_quat(test::from_glm(inv),
                                test::scale(test::conj(qd), 1.0 / test::norm2(qd)), 1e-5));
  }
}

TEST(QuatInverse, OfUnitQuaternionIsConjugate) {
  Random rng(5);
  for (int i = 0; i < kTrials; ++i) {
    const glm::quat q = test::to_glm(rng.unit_quat());
    EXPECT_TRUE(
        test::near_quat(test::from_glm(quat_inverse(q)), test::from_glm(quat_conjugate(q)), 1e-6));
  }
}

TEST(QuatNorm, IsEuclideanLengthAndMultiplicative) {
  Random rng(6);
  for (int i = 0; i < kTrials; ++i) {
    const Q a = rng.any_quat(), b = rng.any_quat();
    const double na = std::sqrt(test::norm2(a));
    EXPECT_NEAR(quat_norm(test::to_glm(a)), na, 1e-6 * na);
    // |ab| = |a| |b|.
    const double nab = quat_norm(quat_mul(test::to_glm(a), test::to_glm(b)));
    EXPECT_NEAR(nab, na * std::sqrt(test::norm2(b)), 1e-5 * nab);
  }
  EXPECT_EQ(quat_norm(glm::quat(0, 3, 0, 4)), 5.0f);
  EXPECT_EQ(quat_norm(glm::quat(0, 0, 0, 0)), 0.0f);
}

TEST(AxisAngle, FromAxisAngleIsHalfAngleFormulaForAnyAxisLength) {
  Random rng(7);
  for (int i = 0; i < kTrials; ++i) {
    const glm::dvec3 axis = rng.unit_vector() * rng.uniform(0.01, 100.0);
    const double angle = rng.uniform(-2 * kPi, 2 * kPi);
    const Q got = test::from_glm(quat_from_axis_angle(fvec(axis), float(angle)));
    const glm::dvec3 k = glm::normalize(axis);
    const Q want{std::cos(angle / 2), std::sin(angle / 2) * k.x, std::sin(angle / 2) * k.y,
                 std::sin(angle / 2) * k.z};
    EXPECT_TRUE(test::near_quat(got, want, 2e-6)) << "trial " << i;
    EXPECT_NEAR(std::sqrt(test::norm2(got)), 1.0, 1e-6);
    // It rotates as Rodrigues' formula says.
    const glm::dvec3 v = rng.vector(-5, 5);
    EXPECT_TRUE(test::near_vec(test::sandwich(got, v), test::rodrigues(axis, angle) * v, 1e-5));
  }
}

TEST(AxisAngle, RoundTripsWithAngleInZeroToPi) {
  Random rng(8);
  for (int i = 0; i < kTrials; ++i) {
    const glm::dvec3 axis = rng.unit_vector();
    const double angle = rng.uniform(1e-3, kPi - 1e-3);
    for (double sign : {1.0, -1.0}) {  // q and −q give the same axis and angle
      const glm::quat q = test::to_glm(test::scale(test::axis_angle(axis, angle), sign));
      const AxisAngle aa = quat_to_axis_angle(q);
      EXPECT_NEAR(aa.angle_rad, angle, 1e-5) << "trial " << i;
      EXPECT_TRUE(test::near_vec(dvec(aa.axis), axis, 1e-4)) << "trial " << i;
      EXPECT_NEAR(glm::length(dvec(aa.axis)), 1.0, 1e-6);
    }
    // An angle beyond π comes back as 2π − angle about the opposite axis.
    const AxisAngle wrapped =
        quat_to_axis_angle(test::to_glm(test::axis_angle(axis, 2 * kPi - angle)));
    EXPECT_NEAR(wrapped.angle_rad, angle, 2e-5);
    EXPECT_TRUE(test::near_vec(dvec(wrapped.axis), -axis, 1e-4));
  }
}

TEST(AxisAngle, KeepsRelativePrecisionNearZero) {
  Random rng(9);
  for (double angle : {1e-2, 1e-4, 1e-6, 1e-8, 1e-10}) {
    for (int i = 0; i < 20; ++i) {
      const glm::dvec3 axis = rng.unit_vector();
      const AxisAngle aa = quat_to_axis_angle(test::to_glm(test::axis_angle(axis, angle)));
      EXPECT_NEAR(aa.angle_rad, angle, 1e-5 * angle) << "angle " << angle;
      EXPECT_TRUE(test::near_vec(dvec(aa.axis), axis, 1e-5)) << "angle " << angle;
    }
  }
  const AxisAngle identity = quat_to_axis_angle(glm::quat(1, 0, 0, 0));
  EXPECT_EQ(identity.angle_rad, 0.0f);
  EXPECT_EQ(identity.axis, glm::vec3(1, 0, 0));
  const AxisAngle minus_identity = quat_to_axis_angle(glm::quat(-1, 0, 0, 0));
  EXPECT_EQ(minus_identity.angle_rad, 0.0f);
}

TEST(AxisAngle, IsAccurateNearPi) {
  Random rng(10);
  for (double offset : {1e-2, 1e-4, 1e-6, 0.0}) {
    for (int i = 0; i < 20; ++i) {
      const glm::dvec3 axis = rng.unit_vector();
      const double angle = kPi - offset;
      const glm::quat q = test::to_glm(test::axis_angle(axis, angle));
      const AxisAngle aa = quat_to_axis_angle(q);
      EXPECT_GE(aa.angle_rad, 0.0f);
      EXPECT_LE(aa.angle_rad, float(kPi));
      EXPECT_NEAR(aa.angle_rad, angle, 1e-6) << "offset " << offset;
      // At exactly π the axis sign is a matter of float rounding; both are the same rotation.
      const glm::dvec3 want = glm::dot(dvec(aa.axis), axis) < 0 && offset == 0.0 ? -axis : axis;
      EXPECT_TRUE(test::near_vec(dvec(aa.axis), want, 1e-5)) << "offset " << offset;
      // Whatever the representation, it must rebuild the same rotation.
      EXPECT_TRUE(test::near_rotation(test::from_glm(quat_from_axis_angle(aa.axis, aa.angle_rad)),
                                      test::from_glm(q), 1e-6));
    }
  }
}

TEST(QuatRotate, EqualsSandwichAndRodriguesMatrix) {
  Random rng(11);
  for (int i = 0; i < kTrials; ++i) {
    const glm::dvec3 axis = rng.unit_vector();
    const double angle = rng.uniform(-kPi, kPi);
    const Q q = test::from_glm(test::to_glm(test::axis_angle(axis, angle)));
    const glm::dvec3 v = rng.vector(-10, 10);
    const glm::dvec3 got = dvec(quat_rotate(test::to_glm(q), fvec(v)));
    EXPECT_TRUE(test::near_vec(got, test::sandwich(q, glm::dvec3(fvec(v))), 1e-5)) << i;
    EXPECT_TRUE(test::near_vec(got, test::rodrigues(axis, angle) * glm::dvec3(fvec(v)), 1e-5)) << i;
    // A rotation keeps lengths and leaves its axis fixed.
    EXPECT_NEAR(glm::length(got), glm::length(glm::dvec3(fvec(v))), 1e-5 * glm::length(v));
    EXPECT_TRUE(test::near_vec(dvec(quat_rotate(test::to_glm(q), fvec(axis))), axis, 1e-5));
  }
  // A hand case: 90° about +Z takes +X to +Y.
  const glm::vec3 y = quat_rotate(quat_from_axis_angle({0, 0, 1}, float(kPi / 2)), {1, 0, 0});
  EXPECT_NEAR(y.x, 0.0f, 1e-6f);
  EXPECT_NEAR(y.y, 1.0f, 1e-6f);
  EXPECT_NEAR(y.z, 0.0f, 1e-6f);
}

TEST(QuatRotate, CompositionOrderIsRightToLeft) {
  Random rng(12);
  for (int i = 0; i < kTrials; ++i) {
    const glm::quat p = test::to_glm(rng.unit_quat()), q = test::to_glm(rng.unit_quat());
    const glm::vec3 v = fvec(rng.vector(-10, 10));
    // Rotating by p, then by q, equals rotating by q * p.
    const glm::dvec3 step_by_step = dvec(quat_rotate(q, quat_rotate(p, v)));
    EXPECT_TRUE(test::near_vec(dvec(quat_rotate(quat_mul(q, p), v)), step_by_step, 1e-5));
    // And the same with the hand-written references alone, so the convention itself is pinned.
    EXPECT_TRUE(test::near_vec(
        test::sandwich(hamilton(test::from_glm(q), test::from_glm(p)), glm::dvec3(v)), step_by_step,
        1e-5));
  }
}

TEST(QuatRotate, NegatedQuaternionIsTheSameRotation) {
  Random rng(13);
  for (int i = 0; i < kTrials; ++i) {
    const glm::quat q = test::to_glm(rng.unit_quat());
    const glm::vec3 v = fvec(rng.vector(-10, 10));
    EXPECT_TRUE(test::near_vec(dvec(quat_rotate(-q, v)), dvec(quat_rotate(q, v)), 1e-5));
    EXPECT_TRUE(test::near_mat3(dmat(quat_to_mat3(-q)), dmat(quat_to_mat3(q)), 1e-6));
    EXPECT_TRUE(same_rotation(q, -q, 1e-6f));
    EXPECT_TRUE(same_rotation(q, q, 0.0f));
  }
}

TEST(SameRotation, RejectsDifferentRotations) {
  Random rng(14);
  for (int i = 0; i < kTrials; ++i) {
    const Q q = rng.unit_quat();
    const glm::dvec3 axis = rng.unit_vector();
    const Q nudged = hamilton(test::axis_angle(axis, 1e-2), q);
    EXPECT_FALSE(same_rotation(test::to_glm(q), test::to_glm(nudged), 1e-4f));
    EXPECT_FALSE(same_rotation(test::to_glm(q), -test::to_glm(nudged), 1e-4f));
    EXPECT_TRUE(same_rotation(test::to_glm(q), test::to_glm(nudged), 1e-2f));
  }
}

TEST(Euler, QuaternionEqualsProductOfElementaryMatricesInStatedOrder) {
  Random rng(15);
  for (const OrderCase& order : kOrders) {
    for (int i = 0; i < kTrials; ++i) {
      const glm::dvec3 angles = rng.vector(-kPi, kPi);
      const Q q = test::from_glm(quat_from_euler(fvec(angles), order.order));
      EXPECT_NEAR(test::norm2(q), 1.0, 1e-6);
      EXPECT_TRUE(test::near_mat3(matrix_by_sandwich(q), euler_matrix(angles, order), 1e-5))
          << order.name << " trial " << i;
    }
  }
}

TEST(Euler, KnownCaseOfZYXIsFixedAxesXThenYThenZ) {
  // kZYX rotates about X first: (0, 1, 0) by 90° about X goes to (0, 0, 1), then 90° about Y
  // takes that to (1, 0, 0), then Z does nothing more when its angle is 0.
  const glm::quat q = quat_from_euler({float(kPi / 2), float(kPi / 2), 0.0f}, EulerOrder::kZYX);
  const glm::vec3 v = quat_rotate(q, {0, 1, 0});
  EXPECT_NEAR(v.x, 1.0f, 1e-6f);
  EXPECT_NEAR(v.y, 0.0f, 1e-6f);
  EXPECT_NEAR(v.z, 0.0f, 1e-6f);
  // kXYZ applies Z first: (1, 0, 0) by 90° about Z is (0, 1, 0), then about Y stays, then X
  // takes it to (0, 0, 1).
  const glm::quat p = quat_from_euler({float(kPi / 2), 0.0f, float(kPi / 2)}, EulerOrder::kXYZ);
  const glm::vec3 u = quat_rotate(p, {1, 0, 0});
  EXPECT_NEAR(u.x, 0.0f, 1e-6f);
  EXPECT_NEAR(u.y, 0.0f, 1e-6f);
  EXPECT_NEAR(u.z, 1.0f, 1e-6f);
}

TEST(Euler, RoundTripsAwayFromGimbalLock) {
  Random rng(16);
  for (const OrderCase& order : kOrders) {
    const int middle = order.axes[1];
    for (int i = 0; i < kTrials; ++i) {
      glm::dvec3 angles = rng.vector(-kPi + 1e-2, kPi - 1e-2);
      angles[middle] = rng.uniform(-kPi / 2 + 0.05, kPi / 2 - 0.05);
      const glm::quat q = quat_from_euler(fvec(angles), order.order);
      const glm::dvec3 back = dvec(euler_from_quat(q, order.order));
      for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(wrap_angle(back[a] - angles[a]), 0.0, 5e-5)
            << order.name << " trial " << i << " axis " << a << ": " << angles[a] << " came back "
            << back[a];
      }
    }
  }
}

TEST(Euler, MiddleAngleIsInHalfOpenRangeAndRebuildsAnyRotation) {
  Random rng(17);
  for (const OrderCase& order : kOrders) {
    for (int i = 0; i < kTrials; ++i) {
      const Q q = rng.unit_quat();
      const glm::dvec3 angles = dvec(euler_from_quat(test::to_glm(q), order.order));
      EXPECT_LE(std::abs(angles[order.axes[1]]), kPi / 2 + 1e-6) << order.name;
      EXPECT_TRUE(test::near_mat3(euler_matrix(angles, order), matrix_by_sandwich(q), 5e-5))
          << order.name << " trial " << i;
    }
  }
}

TEST(Euler, AtAndNearGimbalLockTheAnglesStillRebuildTheRotation) {
  Random rng(18);
  for (const OrderCase& order : kOrders) {
    const int middle = order.axes[1];
    for (double offset : {0.0, 1e-7, 1e-5, 1e-3}) {
      for (double sign : {1.0, -1.0}) {
        for (int i = 0; i < 50; ++i) {
          glm::dvec3 angles = rng.vector(-kPi, kPi);
          angles[middle] = sign * (kPi / 2 - offset);
          const glm::dvec3 exact_angles = glm::dvec3(fvec(angles));
          const glm::quat q = quat_from_euler(fvec(angles), order.order);
          const glm::dvec3 back = dvec(euler_from_quat(q, order.order));
          EXPECT_NEAR(std::abs(back[middle]), kPi / 2, offset + 2e-3) << order.name;
          EXPECT_TRUE(
              test::near_mat3(euler_matrix(back, order), euler_matrix(exact_angles, order), 5e-5))
              << order.name << " offset " << offset << " sign " << sign << " trial " << i
              << ": angles (" << angles.x << ", " << angles.y << ", " << angles.z << ") came back ("
              << back.x << ", " << back.y << ", " << back.z << ")";
        }
      }
    }
  }
}

TEST(Euler, OfNonUnitQuaternionIsThatOfItsNormalisation) {
  Random rng(19);
  for (const OrderCase& order : kOrders) {
    for (int i = 0; i < 50; ++i) {
      const Q q = rng.unit_quat();
      const glm::dvec3 a = dvec(euler_from_quat(test::to_glm(q), order.order));
      const glm::dvec3 b = dvec(euler_from_quat(test::to_glm(test::scale(q, 3.5)), order.order));
      EXPECT_TRUE(test::near_vec(a, b, 1e-4)) << order.name;
    }
  }
}

TEST(QuatToMatrix, ColumnsAreRotatedBasisVectors) {
  Random rng(20);
  for (int i = 0; i < kTrials; ++i) {
    const Q q = rng.unit_quat();
    const glm::dmat3 want = matrix_by_sandwich(q);
    EXPECT_TRUE(test::near_mat3(dmat(quat_to_mat3(test::to_glm(q))), want, 1e-6)) << i;
    const glm::mat4 m4 = quat_to_mat4(test::to_glm(q));
    EXPECT_TRUE(test::near_mat3(glm::dmat3(glm::dmat4(m4)), want, 1e-6)) << i;
    EXPECT_EQ(m4[3], glm::vec4(0, 0, 0, 1));
    for (int c = 0; c < 3; ++c) EXPECT_EQ(m4[c][3], 0.0f);
    // Orthonormal with determinant +1.
    const glm::dmat3 m = dmat(quat_to_mat3(test::to_glm(q)));
    EXPECT_TRUE(test::near_mat3(glm::transpose(m) * m, glm::dmat3(1.0), 1e-6));
    EXPECT_NEAR(glm::determinant(m), 1.0, 1e-6);
  }
}

TEST(ToMatrix, IsTranslateRotateScale) {
  Random rng(21);
  for (int i = 0; i < kTrials; ++i) {
    Transform t;
    t.translation = fvec(rng.vector(-10, 10));
    const Q q = rng.unit_quat();
    t.rotation = test::to_glm(q);
    t.scale = fvec(rng.vector(0.1, 3.0));
    const glm::mat4 m = to_matrix(t);
    const glm::dvec3 p = rng.vector(-5, 5);
    // T · R · S applied to a point: scale, then rotate, then translate.
    const glm::dvec3 want = glm::dvec3(t.translation) + test::sandwich(q, glm::dvec3(t.scale) * p);
    const glm::dvec4 got = glm::dmat4(m) * glm::dvec4(p, 1.0);
    EXPECT_TRUE(test::near_vec(glm::dvec3(got), want, 1e-5)) << i;
    EXPECT_NEAR(got.w, 1.0, 0.0);
    // A direction (w = 0) is not translated.
    const glm::dvec4 dir = glm::dmat4(m) * glm::dvec4(p, 0.0);
    EXPECT_TRUE(test::near_vec(glm::dvec3(dir), test::sandwich(q, glm::dvec3(t.scale) * p), 1e-5));
  }
  EXPECT_EQ(to_matrix(Transform{}), glm::mat4(1.0f));
}

}  // namespace
}  // namespace inbetween
