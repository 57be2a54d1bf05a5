// The JavaScript number formats against the C++ tools' own (format_reference prints
// float_text, tidy's JSON and nlohmann-json's doubles): hand-picked edge cases and seeded random
// bit patterns, so `node cli.mjs` prints what `inbetween client` prints.
import assert from "node:assert/strict";
import { spawnSync } from "node:child_process";
import test from "node:test";

import { loadClient } from "./support.mjs";

const web = await loadClient();
const REFERENCE = process.env.INBETWEEN_FORMAT_REFERENCE;

function floatBits(x) {
  return new Uint32Array(new Float32Array([x]).buffer)[0];
}

function doubleBits(x) {
  return new BigUint64Array(new Float64Array([x]).buffer)[0];
}

// A small seeded generator (xorshift32), so a failure names a reproducible value.
function* randomUint32(seed, count) {
  let s = seed >>> 0;
  for (let i = 0; i < count; ++i) {
    s ^= s << 13; s >>>= 0;
    s ^= s >>> 17;
    s ^= s << 5; s >>>= 0;
    yield s;
  }
}

function reference(lines) {
  const result = spawnSync(REFERENCE, [], { input: lines.join("\n") + "\n", encoding: "utf8",
                                            timeout: 30000, maxBuffer: 64 << 20 });
  assert.equal(result.status, 0, result.stderr);
  return result.stdout.trimEnd().split("\n");
}

const EDGE_FLOATS = [
  0.1, 0.2, 0.3, 1, -1, 4, 0.5, 1e-5, 1e-4, 1.5e-5, 100000, 123456789, 16777216, 3.4028234663852886e38,
  1.401298464324817e-45, 1.1754943508222875e-38, 2 ** -126 * 3, 0.016666668, 2.5, 1.7, -0,
  0.0001, 0.001, 1e15, 1e16, 1e14, 9.999999e14, 0.70710677, 33554432, 8388608.5, 1e-3 * 7,
];

test("float32 text and JSON equal the C++ tools' on edge cases and 20,000 random floats", () => {
  const values = EDGE_FLOATS.map((x) => Math.fround(x));
  for (const bits of randomUint32(0x1b873593, 20000)) {
    const x = new Float32Array(new Uint32Array([bits]).buffer)[0];
    if (Number.isFinite(x)) values.push(x);
  }
  // Values an animation produces: small, with few significant digits to spare.
  for (const bits of randomUint32(7, 5000)) values.push(Math.fround((bits / 2 ** 32 - 0.5) * 4));
  const expected = reference(values.map((x) => `f ${floatBits(x).toString(16)}`));
  values.forEach((x, i) => {
    const [text, json] = expected[i].split("\t");
    assert.equal(web.floatText(x), text, `float_text of bits ${floatBits(x).toString(16)}`);
    assert.equal(web.jsonFloat(x), json, `JSON of bits ${floatBits(x).toString(16)}`);
  });
});

test("double JSON (clip_time) equals nlohmann-json's", () => {
  const values = [0, -0, 1, 0.5, 1 / 60, 2 / 60, 59 / 60, 1e-5, 1e-4, 123.456, 1e15, 1e16, 1e21,
                  1 / 3, 2 ** -1074, Number.MAX_VALUE, 0.1 + 0.2, 4.35, 1.2345678901234567];
  for (let k = 0; k < 400; ++k) values.push(k / 60, (k * 7) / 30 % 2.4);
  for (const bits of randomUint32(99, 3000)) values.push((bits / 2 ** 32) * 10 ** ((bits % 9) - 4));
  const expected = reference(values.map((x) => `d ${doubleBits(x).toString(16)}`));
  values.forEach((x, i) => assert.equal(web.jsonDouble(x), expected[i], `JSON of ${x}`));
});

test("printf %.3f: exact ties to even, as glibc", () => {
  // Hand-computed: 0.0625 = 1/16 exactly, a tie (62.5 thousandths) that rounds to even (62);
  // 0.1875 = 3/16 rounds to 188; 0.0005 as a double lies just above the tie and rounds up.
  const cases = [[0.0625, "0.062"], [0.1875, "0.188"], [-0.0625, "-0.062"], [0.0005, "0.001"],
                 [1.0005, "1.000"], [-0, "-0.000"], [0, "0.000"], [2.5625, "2.562"], [12.3456, "12.346"]];
  for (const [x, text] of cases) assert.equal(web.fixed3(x), text, `${x}`);
});
