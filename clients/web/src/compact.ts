// The Compact encoding of pose frames (protocol 1.3), decoded in TypeScript: the bit stream and
// formulas of schema/README.md ("Encodings"), in the order the C++ codec
// (schema/include/inbetween/protocol/compact_codec.h) and the Python one
// (clients/python/inbetween_client/compact.py) evaluate them: double precision, each result
// rounded to float32 once, so all three give the same floats for the same frame.

const ROTATION_WIDTH_BITS = 4;
const AXIS_WIDTH_BITS = 5;
export const MIN_ROTATION_BITS = 2;
export const MAX_ROTATION_BITS = 15;
export const MIN_AXIS_BITS = 1;
export const MAX_AXIS_BITS = 24;
// A client keeps at least this many of its latest decoded frames as possible delta bases.
export const BASE_WINDOW = 32;

export type Vec3 = [number, number, number];
export type Quat = [number, number, number, number];

export class CompactError extends Error {}

// Subscribed.compact: bit counts and, per frame joint, the translation and scale ranges.
export interface CompactScheme {
  rotationBits: number;
  translationBits: number;
  scaleBits: number;
  keyInterval: number;
  translationMin: Vec3[];
  translationExtent: Vec3[];
  scaleMin: Vec3[];
  scaleExtent: Vec3[];
  // Per frame joint: the rotation (x, y, z, w) a fixed joint always has, null where it is sent;
  // null as a whole when no rotation is fixed.
  fixedRotations: (Quat | null)[] | null;
}

// One joint as the stream carries it: what a delta refers to.
export interface QuantizedJoint {
  largest: number;
  rotation: [number, number, number];
  translation: [number, number, number];
  scale: [number, number, number];
}

export interface DecodedTransform {
  translation: Vec3;
  rotation: Quat;
  scale: Vec3;
}

// Checks a scheme read from a CompactLayout for frameJoints frame joints, as the C++
// read_compact_scheme() does; throws CompactError naming what is wrong.
export function validateScheme(scheme: CompactScheme, frameJoints: number): CompactScheme {
  const { rotationBits, translationBits, scaleBits } = scheme;
  if (!(rotationBits >= MIN_ROTATION_BITS && rotationBits <= MAX_ROTATION_BITS)) {
    throw new CompactError(`compact layout: rotation_bits ${rotationBits} is outside ` +
                           `${MIN_ROTATION_BITS}..${MAX_ROTATION_BITS}`);
  }
  for (const [name, bits] of [["translation_bits", translationBits], ["scale_bits", scaleBits]] as const) {
    if (!(bits >= MIN_AXIS_BITS && bits <= MAX_AXIS_BITS)) {
      throw new CompactError(`compact layout: ${name} ${bits} is outside ` +
                             `${MIN_AXIS_BITS}..${MAX_AXIS_BITS}`);
    }
  }
  const vectors = [["translation_min", scheme.translationMin],
                   ["translation_extent", scheme.translationExtent],
                   ["scale_min", scheme.scaleMin], ["scale_extent", scheme.scaleExtent]] as const;
  for (const [name, values] of vectors) {
    if (values.length !== frameJoints) {
      throw new CompactError(`compact layout: ${name} has ${values.length} entries for ` +
                             `${frameJoints} frame joints`);
    }
  }
  for (let k = 0; k < frameJoints; ++k) {
    const ranges = [[scheme.translationMin[k], scheme.translationExtent[k]],
                    [scheme.scaleMin[k], scheme.scaleExtent[k]]];
    for (const [lo, extent] of ranges) {
      if (![...lo, ...extent].every(Number.isFinite) || Math.min(...extent) < 0) {
        throw new CompactError(`compact layout: frame joint ${k} has a range that is not ` +
                               `finite or has a negative extent`);
      }
    }
    const fixed = scheme.fixedRotations?.[k];
    if (fixed && !fixed.every(Number.isFinite)) {
      throw new CompactError(`compact layout: frame joint ${k}'s fixed rotation is not finite`);
    }
  }
  if (scheme.fixedRotations && scheme.fixedRotations.length !== frameJoints) {
    throw new CompactError(`compact layout: rotation_fixed has ${scheme.fixedRotations.length} ` +
                           `entries for ${frameJoints} frame joints`);
  }
  return scheme;
}

// A bounds-checked reader of a bit stream, least significant bit first (bit i of the stream is
// bit i mod 8 of byte i / 8).
class BitReader {
  position = 0;
  constructor(private readonly data: Uint8Array) {}

  get(bits: number, joint: number): number {
    if (this.position + bits > this.data.length * 8) {
      throw new CompactError(`compact frame: the bit stream ends inside frame joint ${joint}`);
    }
    let value = 0, written = 0;
    while (written < bits) {
      const offset = this.position & 7;
      const take = Math.min(8 - offset, bits - written);
      const chunk = (this.data[this.position >> 3] >> offset) & ((1 << take) - 1);
      value += chunk * 2 ** written;  // ≤ 24 bits: exact, and never a negative int32
      written += take;
      this.position += take;
    }
    return value;
  }
}

function unzigzag(z: number): number {
  return z % 2 === 1 ? -(z - 1) / 2 - 1 : z / 2;
}

function activeAxes(extent: Vec3): [boolean, boolean, boolean] {
  return [extent[0] > 0, extent[1] > 0, extent[2] > 0];
}

function axesDelta(bits: BitReader, base: [number, number, number], active: boolean[],
                   widthMax: number, k: number, what: string): [number, number, number] {
  if (!bits.get(1, k)) return base;
  const width = bits.get(AXIS_WIDTH_BITS, k) + 1;
  const top = 2 ** widthMax - 1;
  const out: [number, number, number] = [base[0], base[1], base[2]];
  for (let a = 0; a < 3; ++a) {
    if (!active[a]) continue;
    const v = base[a] + unzigzag(bits.get(width, k));
    if (v < 0 || v > top) {
      throw new CompactError(`compact frame: frame joint ${k}'s ${what} delta leaves the ` +
                             `range of its ${widthMax}-bit integers`);
    }
    out[a] = v;
  }
  return out;
}

function wholeRotation(bits: BitReader, rb: number, k: number): [number, [number, number, number]] {
  const largest = bits.get(2, k);
  return [largest, [bits.get(rb, k), bits.get(rb, k), bits.get(rb, k)]];
}

// Decodes PoseFrame.compact: a key frame when base is null, else a delta against base (the
// decoded joints of the frame PoseFrame.compact_base names). Throws CompactError for a stream
// that is too short or too long, has non-zero padding, or whose deltas leave the range.
export function decodeJoints(scheme: CompactScheme, data: Uint8Array,
                             base: QuantizedJoint[] | null = null): QuantizedJoint[] {
  const n = scheme.translationMin.length;
  if (base && base.length !== n) {
    throw new CompactError(`compact frame: the delta base has ${base.length} joints, the ` +
                           `layout ${n}`);
  }
  const bits = new BitReader(data);
  const rb = scheme.rotationBits, tb = scheme.translationBits, sb = scheme.scaleBits;
  const rotationTop = 2 ** rb - 1;
  const out: QuantizedJoint[] = [];
  for (let k = 0; k < n; ++k) {
    const fixed = scheme.fixedRotations?.[k] ?? null;
    const tActive = activeAxes(scheme.translationExtent[k]);
    const sActive = activeAxes(scheme.scaleExtent[k]);
    if (!base) {
      let largest = 0, rotation: [number, number, number] = [0, 0, 0];
      if (!fixed) [largest, rotation] = wholeRotation(bits, rb, k);
      const translation = tActive.map((on) => (on ? bits.get(tb, k) : 0)) as [number, number, number];
      const scale = sActive.map((on) => (on ? bits.get(sb, k) : 0)) as [number, number, number];
      out.push({ largest, rotation, translation, scale });
      continue;
    }
    const b = base[k];
    let largest = b.largest, rotation = b.rotation;
    if (fixed) {
      largest = 0;
      rotation = [0, 0, 0];
    } else if (bits.get(1, k)) {
      if (bits.get(1, k)) {
        [largest, rotation] = wholeRotation(bits, rb, k);
      } else {
        const width = bits.get(ROTATION_WIDTH_BITS, k) + 1;
        const values: [number, number, number] = [0, 0, 0];
        for (let i = 0; i < 3; ++i) {
          const v = b.rotation[i] + unzigzag(bits.get(width, k));
          if (v < 0 || v > rotationTop) {
            throw new CompactError(`compact frame: frame joint ${k}'s rotation delta leaves ` +
                                   `the range of its ${rb}-bit integers`);
          }
          values[i] = v;
        }
        rotation = values;
      }
    }
    const translation = tActive.some(Boolean)
        ? axesDelta(bits, b.translation, tActive, tb, k, "translation") : b.translation;
    const scale = sActive.some(Boolean)
        ? axesDelta(bits, b.scale, sActive, sb, k, "scale") : b.scale;
    out.push({ largest, rotation, translation, scale });
  }
  const used = bits.position;
  if (Math.ceil(used / 8) !== data.length) {
    throw new CompactError(`compact frame: the bit stream has ${data.length} bytes, its ${n} ` +
                           `joints take ${Math.ceil(used / 8)}`);
  }
  if (used % 8 !== 0 && data[data.length - 1] >> (used % 8) !== 0) {
    throw new CompactError("compact frame: the padding bits after the last joint are not zero");
  }
  return out;
}

function dequantizeAxis(u: number, lo: number, extent: number, top: number): number {
  if (!(extent > 0)) return lo;
  return Math.fround(lo + extent * (u / top));
}

// The transforms the quantised joints stand for: the same float32 values the C++
// dequantize_pose() returns (as JavaScript numbers).
export function dequantize(scheme: CompactScheme, joints: QuantizedJoint[]): DecodedTransform[] {
  const rotationTop = 2 ** scheme.rotationBits - 1;
  const tTop = 2 ** scheme.translationBits - 1;
  const sTop = 2 ** scheme.scaleBits - 1;
  return joints.map((q, k) => {
    const tLo = scheme.translationMin[k], tExt = scheme.translationExtent[k];
    const sLo = scheme.scaleMin[k], sExt = scheme.scaleExtent[k];
    const translation = [0, 1, 2].map((a) => dequantizeAxis(q.translation[a], tLo[a], tExt[a], tTop)) as Vec3;
    const scale = [0, 1, 2].map((a) => dequantizeAxis(q.scale[a], sLo[a], sExt[a], sTop)) as Vec3;
    const fixed = scheme.fixedRotations?.[k];
    if (fixed) return { translation, rotation: [...fixed] as Quat, scale };
    const r = q.rotation.map((u) => (u / rotationTop * 2.0 - 1.0) / Math.SQRT2);
    const sum = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    const big = Math.sqrt(Math.max(0, 1 - sum));
    const norm = Math.sqrt(sum + big * big);
    const c = [...r.slice(0, q.largest), big, ...r.slice(q.largest)];
    return { translation, rotation: c.map((v) => Math.fround(v / norm)) as Quat, scale };
  });
}

// What a receiver keeps to decode one subscription's deltas: its latest BASE_WINDOW decoded
// frames (their integers), oldest first.
export class CompactHistory {
  private kept: { sequence: bigint; joints: QuantizedJoint[] }[] = [];

  // Decodes a frame's compact bits (against the kept frame baseSequence names, when not null)
  // and keeps the result as a possible base. Throws CompactError naming the frame.
  decode(scheme: CompactScheme, sequence: bigint, data: Uint8Array | null,
         baseSequence: bigint | null): DecodedTransform[] {
    if (!data) throw new CompactError(`frame ${sequence} has no compact bits`);
    let base: QuantizedJoint[] | null = null;
    if (baseSequence !== null) {
      base = this.kept.find((k) => k.sequence === baseSequence)?.joints ?? null;
      if (!base) {
        throw new CompactError(`frame ${sequence} is a delta against frame ${baseSequence}, ` +
                               `which this client does not keep (it keeps the latest ` +
                               `${BASE_WINDOW})`);
      }
    }
    let joints: QuantizedJoint[];
    try {
      joints = decodeJoints(scheme, data, base);
    } catch (error) {
      throw new CompactError(`frame ${sequence}: ${(error as Error).message}`);
    }
    if (this.kept.length >= BASE_WINDOW) this.kept.shift();
    this.kept.push({ sequence, joints });
    return dequantize(scheme, joints);
  }

  clear(): void {
    this.kept = [];
  }
}
