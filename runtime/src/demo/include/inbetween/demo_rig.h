// The demo library: content the project makes itself, with no external file, so that
// `scripts/run`, the tests and the server always have a real rig and real clips to play.
//
// The rig is a procedurally built humanoid of 58 joints, in metres, Y up, facing +Z (so the
// character's left is +X, as in glTF), standing in a T-pose with every rest rotation the identity
// and its lowest joints (the toes) 2 cm above the ground:
//   Hips (root, 0.95 m up) → Spine → Chest → UpperChest → Neck → Head → {HeadTop, Jaw, LeftEye,
//   RightEye}; UpperChest → {Left,Right}Shoulder → UpperArm → LowerArm → Hand → five fingers of
//   three joints each ({Left,Right}Hand{Thumb,Index,Middle,Ring,Pinky}{1,2,3});
//   Hips → {Left,Right}UpperLeg → LowerLeg → Foot → Toes → ToesEnd.
// Right-side offsets are the left-side ones mirrored in X. Its skinned body, and the whole library
// as GLB bytes, are in demo_mesh.h.
//
// The clips, in this order:
// - "walk": a looping 1.0 s in-place walk cycle baked at 30 Hz (31 uniformly spaced keys, the
//   last equal to the first), every track kLinear (SLERP for rotations): hips bob, sway and yaw,
//   spine counter-rotation, legs and arms swinging in contra-lateral phase, knees and elbows
//   bending, feet kept roughly level.
// - "wave": 3.0 s, the right arm rises, the hand waves three times, the arm comes down again.
//   Every track is kCubic: arm, forearm and head keys authored as Catmull-Rom (zero end
//   tangents), hand and hips keys as Bézier handles, all at non-uniform key times. The first and
//   last keys are equal, so it loops seamlessly too.
// - "idle": a looping 4.0 s breathing cycle: spine and chest rotation, a slight chest scale and
//   arm sway as Catmull-Rom kCubic tracks, and kStep tracks for the eyes (saccades and a blink).
#pragma once

#include "inbetween/asset.h"

namespace inbetween::demo {

inline constexpr const char* kDemoAssetName = "DemoRig";

// Builds the demo asset (named kDemoAssetName). Deterministic: every call returns the same
// floats. Reads no file and cannot fail (a failure to build would be a bug, and aborts).
Asset make_demo_asset();

}  // namespace inbetween::demo
