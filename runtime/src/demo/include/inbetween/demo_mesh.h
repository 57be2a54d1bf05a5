// The demo rig's body: a skinned mesh for the 58-joint humanoid of demo_rig.h, so that a viewer
// can draw a figure instead of bones, and the demo library as the GLB bytes a server hands out.
//
// The body is a mannequin of rounded capsules (elliptical cross-sections, rounded ends) built on
// the rig's rest pose, in metres, Y up, facing +Z, one plain matte colour:
//   pelvis, abdomen, chest and upper chest (Hips, Spine, Chest, UpperChest), neck, head, chin
//   (Jaw), two eyes (LeftEye, RightEye, so the idle clip's blink shows); per side a collar
//   (Shoulder), upper arm, forearm, a mitten hand (Hand) with a thumb (HandThumb1), thigh, shin,
//   foot and toes. The other finger joints move nothing: the fingers are one mitten.
// Each capsule follows its joint rigidly, except across the elbows, wrists, knees, ankles and the
// spine, where the vertices within 30 % of a segment's length from the shared joint blend with the
// neighbouring segment's joint, reaching 50 / 50 at the joint itself. Every weight is ≥ 0 and each
// vertex's weights sum to 1. 3,924 triangles on 2,016 vertices; the soles touch y = 0 and
// the crown is at the HeadTop joint (1.73 m).
#pragma once

#include <cstdint>
#include <vector>

#include "inbetween/result.h"
#include "inbetween/skeleton.h"
#include "inbetween/skinned_mesh.h"

namespace inbetween::demo {

// The body bound to skeleton, which must have the demo rig's joint names (make_demo_asset()'s
// skeleton; capsules are placed from the joints' rest positions, and inverse_bind_matrices are
// the inverses of the rest world matrices). Deterministic. An error names a missing joint.
Result<SkinnedMesh> make_demo_mesh(const Skeleton& skeleton);

// The demo library (make_demo_asset() with make_demo_mesh() of its skeleton) as the bytes of a
// .glb file, as `inbetween demo --out DIR` writes DIR/DemoRig.glb. Built on the first call (a few
// milliseconds) and kept for the life of the process; every later call returns the same bytes
// without work. Safe to call from several threads (the first call's initialisation is
// synchronised by the language).
const std::vector<std::uint8_t>& demo_glb();

}  // namespace inbetween::demo
