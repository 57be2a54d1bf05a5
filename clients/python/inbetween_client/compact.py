"""The Compact encoding of pose frames (protocol 1.3), decoded in pure Python.

The same bit stream and formulas as the C++ codec (schema/include/inbetween/protocol/
compact_codec.h), specified in schema/README.md ("Encodings"): every value is computed in
double precision and rounded to float32 once, so this decoder and the C++ one return the same
floats for the same frame.

The stream is read as one Python integer (int.from_bytes, little-endian): bit i of the stream
is bit i of that integer, so each field is a shift and a mask.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from typing import List, Optional, Sequence, Tuple

# Width fields of delta frames (bits): rotation deltas, then translation/scale deltas.
_ROTATION_WIDTH_BITS = 4
_AXIS_WIDTH_BITS = 5
MIN_ROTATION_BITS, MAX_ROTATION_BITS = 2, 15
MIN_AXIS_BITS, MAX_AXIS_BITS = 1, 24
# A client keeps at least this many of its latest decoded frames as possible delta bases.
BASE_WINDOW = 32

_SQRT2 = math.sqrt(2.0)
_FLOAT32 = struct.Struct("<f")

Vec3 = Tuple[float, float, float]


class CompactError(ValueError):
    """A Compact layout or frame that does not decode (the message says why)."""


@dataclasses.dataclass
class CompactScheme:
    """Subscribed.compact: bit counts and, per frame joint, the translation and scale ranges."""
    rotation_bits: int
    translation_bits: int
    scale_bits: int
    key_interval: int
    translation_min: List[Vec3]
    translation_extent: List[Vec3]
    scale_min: List[Vec3]
    scale_extent: List[Vec3]
    # Per frame joint, or None when no rotation is fixed: the rotation (x, y, z, w) a fixed joint
    # always has (it sends no rotation bits); None for a joint whose rotation is sent.
    fixed_rotations: Optional[List[Optional[Tuple[float, float, float, float]]]] = None


# A decoded joint before dequantisation: (largest, (r0, r1, r2), (t0, t1, t2), (s0, s1, s2)).
Quantized = Tuple[int, Tuple[int, int, int], Tuple[int, int, int], Tuple[int, int, int]]


def _vec3s(layout, name: str) -> List[Vec3]:
    length = getattr(layout, name + "Length")()
    get = getattr(layout, name)
    out = []
    for i in range(length):
        v = get(i)
        out.append((v.X(), v.Y(), v.Z()))
    return out


def read_scheme(layout, frame_joints: int) -> CompactScheme:
    """Reads and validates a generated CompactLayout table for frame_joints frame joints."""
    if layout is None:
        raise CompactError("a Compact subscription's Subscribed has no compact layout")
    scheme = CompactScheme(
        layout.RotationBits(), layout.TranslationBits(), layout.ScaleBits(),
        layout.KeyInterval(), _vec3s(layout, "TranslationMin"),
        _vec3s(layout, "TranslationExtent"), _vec3s(layout, "ScaleMin"),
        _vec3s(layout, "ScaleExtent"))
    fixed_count, values_count = layout.RotationFixedLength(), layout.RotationValueLength()
    if not (layout.RotationFixedIsNone() and layout.RotationValueIsNone()):
        if fixed_count != frame_joints or values_count != frame_joints:
            raise CompactError(f"compact layout: rotation_fixed and rotation_value have "
                               f"{fixed_count} and {values_count} entries for {frame_joints} "
                               f"frame joints")
        scheme.fixed_rotations = []
        for k in range(frame_joints):
            if layout.RotationFixed(k):
                q = layout.RotationValue(k)
                value = (q.X(), q.Y(), q.Z(), q.W())
                if not all(math.isfinite(v) for v in value):
                    raise CompactError(f"compact layout: frame joint {k}'s fixed rotation is "
                                       f"not finite")
                scheme.fixed_rotations.append(value)
            else:
                scheme.fixed_rotations.append(None)
    if not MIN_ROTATION_BITS <= scheme.rotation_bits <= MAX_ROTATION_BITS:
        raise CompactError(f"compact layout: rotation_bits {scheme.rotation_bits} is outside "
                           f"{MIN_ROTATION_BITS}..{MAX_ROTATION_BITS}")
    for name in ("translation_bits", "scale_bits"):
        bits = getattr(scheme, name)
        if not MIN_AXIS_BITS <= bits <= MAX_AXIS_BITS:
            raise CompactError(f"compact layout: {name} {bits} is outside "
                               f"{MIN_AXIS_BITS}..{MAX_AXIS_BITS}")
    for name in ("translation_min", "translation_extent", "scale_min", "scale_extent"):
        size = len(getattr(scheme, name))
        if size != frame_joints:
            raise CompactError(f"compact layout: {name} has {size} entries for {frame_joints} "
                               f"frame joints")
    for k in range(frame_joints):
        for lo, extent in ((scheme.translation_min[k], scheme.translation_extent[k]),
                           (scheme.scale_min[k], scheme.scale_extent[k])):
            if not all(math.isfinite(v) for v in lo + extent) or min(extent) < 0.0:
                raise CompactError(f"compact layout: frame joint {k} has a range that is not "
                                   f"finite or has a negative extent")
    return scheme


class _Bits:
    """A bounds-checked reader of a little-endian bit stream."""

    def __init__(self, data: bytes):
        self.value = int.from_bytes(data, "little")
        self.size = len(data) * 8
        self.position = 0

    def get(self, bits: int, joint: int) -> int:
        if self.position + bits > self.size:
            raise CompactError(f"compact frame: the bit stream ends inside frame joint {joint}")
        v = (self.value >> self.position) & ((1 << bits) - 1)
        self.position += bits
        return v


def _unzigzag(z: int) -> int:
    return -(z >> 1) - 1 if z & 1 else z >> 1


def _active(extent: Vec3) -> Tuple[bool, bool, bool]:
    return (extent[0] > 0.0, extent[1] > 0.0, extent[2] > 0.0)


def _axes_delta(bits: _Bits, base: Tuple[int, int, int], active, width_max: int, k: int,
                what: str) -> Tuple[int, int, int]:
    if not bits.get(1, k):
        return base
    width = bits.get(_AXIS_WIDTH_BITS, k) + 1
    top = (1 << width_max) - 1
    out = list(base)
    for a in range(3):
        if active[a]:
            v = base[a] + _unzigzag(bits.get(width, k))
            if not 0 <= v <= top:
                raise CompactError(f"compact frame: frame joint {k}'s {what} delta leaves the "
                                   f"range of its {width_max}-bit integers")
            out[a] = v
    return tuple(out)


def decode_joints(scheme: CompactScheme, data: bytes,
                  base: Optional[Sequence[Quantized]] = None) -> List[Quantized]:
    """Decodes PoseFrame.compact: a key frame when base is None, else a delta against base (the
    decoded joints of the frame PoseFrame.compact_base names). Raises CompactError for a stream
    that is too short or too long, has non-zero padding, or whose deltas leave the range."""
    n = len(scheme.translation_min)
    if base is not None and len(base) != n:
        raise CompactError(f"compact frame: the delta base has {len(base)} joints, the layout {n}")
    bits = _Bits(bytes(data))
    rb, tb, sb = scheme.rotation_bits, scheme.translation_bits, scheme.scale_bits
    rotation_top = (1 << rb) - 1
    fixed = scheme.fixed_rotations or [None] * n
    out: List[Quantized] = []
    for k in range(n):
        t_active = _active(scheme.translation_extent[k])
        s_active = _active(scheme.scale_extent[k])
        if base is None:
            largest, rotation = 0, (0, 0, 0)
            if fixed[k] is None:
                largest = bits.get(2, k)
                rotation = (bits.get(rb, k), bits.get(rb, k), bits.get(rb, k))
            translation = tuple(bits.get(tb, k) if on else 0 for on in t_active)
            scale = tuple(bits.get(sb, k) if on else 0 for on in s_active)
            out.append((largest, rotation, translation, scale))
            continue
        b_largest, b_rotation, b_translation, b_scale = base[k]
        largest, rotation = b_largest, b_rotation
        if fixed[k] is not None:
            largest, rotation = 0, (0, 0, 0)
        elif bits.get(1, k):
            if bits.get(1, k):
                largest = bits.get(2, k)
                rotation = (bits.get(rb, k), bits.get(rb, k), bits.get(rb, k))
            else:
                width = bits.get(_ROTATION_WIDTH_BITS, k) + 1
                values = []
                for i in range(3):
                    v = b_rotation[i] + _unzigzag(bits.get(width, k))
                    if not 0 <= v <= rotation_top:
                        raise CompactError(f"compact frame: frame joint {k}'s rotation delta "
                                           f"leaves the range of its {rb}-bit integers")
                    values.append(v)
                rotation = tuple(values)
        translation, scale = b_translation, b_scale
        if any(t_active):
            translation = _axes_delta(bits, b_translation, t_active, tb, k, "translation")
        if any(s_active):
            scale = _axes_delta(bits, b_scale, s_active, sb, k, "scale")
        out.append((largest, rotation, translation, scale))
    used = bits.position
    if (used + 7) // 8 != len(data):
        raise CompactError(f"compact frame: the bit stream has {len(data)} bytes, its {n} joints "
                           f"take {(used + 7) // 8}")
    if bits.value >> used:
        raise CompactError("compact frame: the padding bits after the last joint are not zero")
    return out


def _f32(x: float) -> float:
    return _FLOAT32.unpack(_FLOAT32.pack(x))[0]


def _axis(u: int, lo: float, extent: float, top: float) -> float:
    if not extent > 0.0:
        return lo
    return _f32(lo + extent * (u / top))


def dequantize(scheme: CompactScheme, joints: Sequence[Quantized]
               ) -> List[Tuple[Vec3, Tuple[float, float, float, float], Vec3]]:
    """(translation, rotation x y z w, scale) per frame joint, as float32 values in Python
    floats: the same numbers the C++ dequantize_pose() returns."""
    rotation_top = float((1 << scheme.rotation_bits) - 1)
    t_top = float((1 << scheme.translation_bits) - 1)
    s_top = float((1 << scheme.scale_bits) - 1)
    fixed = scheme.fixed_rotations or [None] * len(joints)
    out = []
    for k, (largest, rotation, translation, scale) in enumerate(joints):
        t_lo, t_ext = scheme.translation_min[k], scheme.translation_extent[k]
        s_lo, s_ext = scheme.scale_min[k], scheme.scale_extent[k]
        t = tuple(_axis(translation[a], t_lo[a], t_ext[a], t_top) for a in range(3))
        s = tuple(_axis(scale[a], s_lo[a], s_ext[a], s_top) for a in range(3))
        if fixed[k] is not None:
            out.append((t, fixed[k], s))
            continue
        r = [(u / rotation_top * 2.0 - 1.0) / _SQRT2 for u in rotation]
        total = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
        big = math.sqrt(max(0.0, 1.0 - total))
        norm = math.sqrt(total + big * big)
        c = r[:largest] + [big] + r[largest:]
        q = tuple(_f32(v / norm) for v in c)
        out.append((t, q, s))
    return out
