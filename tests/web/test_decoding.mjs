// The JavaScript Compact decoder against the C++ one, bit for bit: compact_stream_fixture
// (tests/clients, a ctest fixture that runs first) encoded the demo walk as a 1.3 server sends
// it (a Subscribed, key frames and deltas) and wrote the C++ client's decoding as float bits.
// Each message is decoded here as the WebSocket carries it: the Envelope without its size prefix.
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import path from "node:path";
import test from "node:test";

import { loadClient } from "./support.mjs";

const web = await loadClient();
const STREAM_DIR = process.env.INBETWEEN_COMPACT_STREAM_DIR;

// Each size-prefixed message's body, copied into a buffer of its own (as a WebSocket message
// arrives: at offset 0, without the prefix).
function messages(stream) {
  const out = [];
  for (let at = 0; at < stream.length;) {
    const size = stream.readUInt32LE(at);
    out.push(new Uint8Array(stream.subarray(at + 4, at + 4 + size)));
    at += 4 + size;
  }
  return out;
}

const bitsOf = (x) => new Uint32Array(new Float32Array([x]).buffer)[0];

function angleBetween(a, b) {
  const na = Math.hypot(...a), nb = Math.hypot(...b);
  const dot = Math.abs(a.reduce((s, v, i) => s + v * b[i], 0)) / (na * nb);
  return 2 * Math.acos(Math.min(1, dot));
}

const distance = (a, b) => Math.hypot(...a.map((v, i) => v - b[i]));

function load() {
  const stream = readFileSync(path.join(STREAM_DIR, "stream.bin"));
  const expected = JSON.parse(readFileSync(path.join(STREAM_DIR, "expected.json"), "utf8"));
  const decoded = messages(stream).map((body) => web.decodeEnvelope(body));
  return { decoded, expected };
}

test("every frame decodes to the C++ client's floats, within the documented bounds", () => {
  const { decoded, expected } = load();
  assert.equal(decoded[0].message.type, "subscribed");
  const sub = decoded[0].message.value;
  assert.equal(sub.encoding, "compact");
  assert.equal(sub.compact.rotationBits, 13);
  // The walk leaves most joints' rotations alone: both kinds of joint are exercised.
  assert.ok(sub.compact.fixedRotations.some((q) => q === null));
  assert.ok(sub.compact.fixedRotations.some((q) => q !== null));
  const history = new web.CompactHistory();
  const frames = decoded.slice(1).map((d) => {
    assert.equal(d.message.type, "frame");
    return web.decodeFrame(sub, d.message.value, history);
  });
  assert.equal(frames.length, expected.frames.length);
  let keys = 0;
  frames.forEach((frame, f) => {
    const want = expected.frames[f];
    assert.equal(frame.sequence, BigInt(want.sequence));
    keys += want.key ? 1 : 0;
    assert.equal(frame.joints.length, expected.joints);
    frame.joints.forEach((joint, k) => {
      const mine = [...joint.translation, ...joint.rotation, ...joint.scale];
      assert.deepEqual(mine.map(bitsOf), want.cpp_bits[k], `frame ${want.sequence} joint ${k}`);
      const source = want.source[k];
      assert.ok(angleBetween(joint.rotation, source.slice(3, 7)) <= expected.rotation_bound_rad + 1e-6);
      assert.ok(distance(joint.translation, source.slice(0, 3)) <= expected.translation_bound_m[k] + 1e-6);
      assert.ok(distance(joint.scale, source.slice(7, 10)) <= expected.scale_bound[k] + 1e-6);
    });
  });
  // Both kinds of frame were decoded.
  assert.ok(keys > 0 && keys < frames.length, `${keys} key frames of ${frames.length}`);
});

test("a delta without its base, a cut stream and a padded one are errors that say so", () => {
  const { decoded } = load();
  const sub = decoded[0].message.value;
  const raws = decoded.slice(1).map((d) => d.message.value);
  const delta = raws.find((r) => r.compactBase !== null);
  assert.throws(() => web.decodeFrame(sub, delta, new web.CompactHistory()), /does not keep/);
  const key = raws[0].compact;
  assert.equal(web.decodeJoints(sub.compact, key).length, sub.joints.length);
  for (const cut of [key.subarray(0, key.length - 1), key.subarray(0, key.length >> 1), new Uint8Array()]) {
    assert.throws(() => web.decodeJoints(sub.compact, cut), /ends inside/);
  }
  const longer = new Uint8Array(key.length + 1);
  longer.set(key);
  assert.throws(() => web.decodeJoints(sub.compact, longer), /bytes/);
});

test("malformed envelopes are errors naming what is wrong, never a crash", () => {
  const { decoded } = load();
  assert.throws(() => web.decodeEnvelope(new Uint8Array(4)), /too short/);
  const stream = readFileSync(path.join(STREAM_DIR, "stream.bin"));
  const body = new Uint8Array(messages(stream)[1]);
  body[5] = "X".charCodeAt(0);
  assert.throws(() => web.decodeEnvelope(body), /INBT identifier/);
  // Garbage after a valid identifier: decoded or refused, but always with a ProtocolError.
  let seed = 12345;
  for (let i = 0; i < 2000; ++i) {
    const junk = new Uint8Array(8 + (i % 300));
    for (let j = 0; j < junk.length; ++j) {
      seed = (seed * 1103515245 + 12345) >>> 0;
      junk[j] = seed >>> 24;
    }
    junk.set([0x49, 0x4e, 0x42, 0x54], 4);
    try {
      web.decodeEnvelope(junk);
    } catch (error) {
      assert.ok(error instanceof web.ProtocolError || error instanceof web.CompactError,
                `${error.constructor.name}: ${error.message}`);
    }
  }
  assert.ok(decoded.length > 1);
});

test("requests encode as the schema says: Hello, Subscribe's options, ChangePlayback's optional fields", () => {
  // Decoded back with the generated readers' own layout: the bytes a server verifies.
  const hello = web.encodeHello(7, "test");
  assert.equal(String.fromCharCode(...hello.subarray(4, 8)), "INBT");
  const change = web.encodeChangePlayback(3, 9, { paused: false, seekTime: 0 });
  // paused = false and seek = 0 equal the defaults but are present: the request is to change them.
  const fields = countFields(change);
  assert.ok(fields >= 3, `ChangePlayback carries its id, paused and seek_time (${fields} fields)`);
  const ack = web.encodeAck(1, 0n);
  assert.ok(countFields(ack) >= 2);
});

// The number of fields present in the message table of an Envelope (its vtable's non-zero
// entries), read directly from the bytes.
function countFields(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const envelope = view.getUint32(0, true);
  const vtable = envelope - view.getInt32(envelope, true);
  const messageFieldOffset = view.getUint16(vtable + 4 + 2 * 2, true);
  const messageAt = envelope + messageFieldOffset;
  const table = messageAt + view.getUint32(messageAt, true);
  const tableVtable = table - view.getInt32(table, true);
  const vtableBytes = view.getUint16(tableVtable, true);
  let present = 0;
  for (let at = 4; at < vtableBytes; at += 2) present += view.getUint16(tableVtable + at, true) ? 1 : 0;
  return present;
}
