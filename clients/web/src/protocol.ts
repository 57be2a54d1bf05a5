// The Inbetween protocol (schema/inbetween.fbs) for JavaScript: requests encoded into Envelope
// buffers and server messages decoded into plain objects, on the code `flatc --ts` generates at
// build time ("inbetween-protocol", an alias set by build.mjs) and the flatbuffers 2.0.7 runtime.
// No I/O here: client.ts carries the buffers over a WebSocket, one Envelope per binary message,
// without the TCP stream's 4-byte size prefix.
import * as flatbuffers from "flatbuffers";
import * as g from "inbetween-protocol";

import { CompactError, CompactScheme, Quat, Vec3, validateScheme } from "./compact";

export const PROTOCOL_MAJOR = 1;
export const PROTOCOL_MINOR = 3;
const FILE_IDENTIFIER = "INBT";

export const MessageType = g.Message;
export type LoopName = "clamp" | "loop" | "pingpong";
export type SpaceName = "local" | "model";
export type EncodingName = "float32" | "compact";

const LOOP_MODES: Record<LoopName, g.LoopMode> = {
  clamp: g.LoopMode.Clamp, loop: g.LoopMode.Loop, pingpong: g.LoopMode.PingPong,
};
const SPACES: Record<SpaceName, g.Space> = { local: g.Space.Local, model: g.Space.Model };
const ENCODINGS: Record<EncodingName, g.Encoding> = {
  float32: g.Encoding.Float32, compact: g.Encoding.Compact,
};

// A message that does not fit the protocol (a verification failure of the JavaScript side,
// whose FlatBuffers runtime has no Verifier).
export class ProtocolError extends Error {}

export interface SubscribeOptions {
  clip: string;
  rate?: number;
  startTime?: number;
  loop?: LoopName;
  space?: SpaceName;
  joints?: string[];
  sendHz?: number;
  paused?: boolean;
  encoding?: EncodingName;
}

export interface PlaybackChange {
  paused?: boolean;
  seekTime?: number;
  rate?: number;
}

// The Envelope as the TCP stream would carry it, less its 4-byte size prefix: built
// size-prefixed, so that its 8-byte fields are aligned as in the prefixed buffer the server
// rebuilds around a WebSocket message before verifying it.
function finish(builder: flatbuffers.Builder, requestId: number, type: g.Message,
                message: flatbuffers.Offset): Uint8Array {
  const envelope = g.Envelope.createEnvelope(builder, requestId, type, message);
  builder.finish(envelope, FILE_IDENTIFIER, true);
  return builder.asUint8Array().subarray(4);
}

export function encodeHello(requestId: number, clientName: string): Uint8Array {
  const b = new flatbuffers.Builder(128);
  const name = b.createString(clientName);
  g.Hello.startHello(b);
  g.Hello.addProtocolMajor(b, PROTOCOL_MAJOR);
  g.Hello.addProtocolMinor(b, PROTOCOL_MINOR);
  g.Hello.addClientName(b, name);
  return finish(b, requestId, g.Message.Hello, g.Hello.endHello(b));
}

export function encodeListClips(requestId: number): Uint8Array {
  const b = new flatbuffers.Builder(64);
  g.ListClips.startListClips(b);
  return finish(b, requestId, g.Message.ListClips, g.ListClips.endListClips(b));
}

export function encodeSubscribe(requestId: number, o: SubscribeOptions): Uint8Array {
  const loop = LOOP_MODES[o.loop ?? "loop"], space = SPACES[o.space ?? "local"];
  const encoding = ENCODINGS[o.encoding ?? "float32"];
  if (loop === undefined) throw new Error(`unknown loop mode '${o.loop}' (clamp, loop or pingpong)`);
  if (space === undefined) throw new Error(`unknown space '${o.space}' (local or model)`);
  if (encoding === undefined) throw new Error(`unknown encoding '${o.encoding}' (float32 or compact)`);
  const b = new flatbuffers.Builder(256);
  const clip = b.createString(o.clip);
  const joints = o.joints && o.joints.length
      ? g.Subscribe.createJointsVector(b, o.joints.map((j) => b.createString(j))) : 0;
  g.Subscribe.startSubscribe(b);
  g.Subscribe.addClip(b, clip);
  g.Subscribe.addRate(b, o.rate ?? 1.0);
  g.Subscribe.addStartTime(b, o.startTime ?? 0.0);
  g.Subscribe.addLoopMode(b, loop);
  g.Subscribe.addSpace(b, space);
  if (joints) g.Subscribe.addJoints(b, joints);
  g.Subscribe.addSendHz(b, o.sendHz ?? 0.0);
  g.Subscribe.addPaused(b, o.paused ?? false);
  // Left out for Float32, so a pre-1.3 reader sees exactly the Subscribe it knows.
  if (encoding !== g.Encoding.Float32) g.Subscribe.addEncoding(b, encoding);
  return finish(b, requestId, g.Message.Subscribe, g.Subscribe.endSubscribe(b));
}

export function encodeChangePlayback(requestId: number, subscriptionId: number,
                                     change: PlaybackChange): Uint8Array {
  const b = new flatbuffers.Builder(64);
  // The three fields are optional scalars whose presence is the request: the generated add*
  // functions would leave out a value equal to the default (paused false, seek 0), so force it.
  b.forceDefaults(true);
  g.ChangePlayback.startChangePlayback(b);
  g.ChangePlayback.addSubscriptionId(b, subscriptionId);
  if (change.paused !== undefined) g.ChangePlayback.addPaused(b, change.paused);
  if (change.seekTime !== undefined) g.ChangePlayback.addSeekTime(b, change.seekTime);
  if (change.rate !== undefined) g.ChangePlayback.addRate(b, change.rate);
  return finish(b, requestId, g.Message.ChangePlayback, g.ChangePlayback.endChangePlayback(b));
}

export function encodeUnsubscribe(requestId: number, subscriptionId: number): Uint8Array {
  const b = new flatbuffers.Builder(64);
  g.Unsubscribe.startUnsubscribe(b);
  g.Unsubscribe.addSubscriptionId(b, subscriptionId);
  return finish(b, requestId, g.Message.Unsubscribe, g.Unsubscribe.endUnsubscribe(b));
}

export function encodePing(requestId: number, clientTimeNs: bigint): Uint8Array {
  const b = new flatbuffers.Builder(64);
  g.Ping.startPing(b);
  g.Ping.addClientTimeNs(b, clientTimeNs);
  return finish(b, requestId, g.Message.Ping, g.Ping.endPing(b));
}

// Ack (1.3, request id 0, not answered): the server may base deltas on this frame.
export function encodeAck(subscriptionId: number, sequence: bigint): Uint8Array {
  const b = new flatbuffers.Builder(64);
  b.forceDefaults(true);  // sequence 0 is a frame like any other
  g.Ack.startAck(b);
  g.Ack.addSubscriptionId(b, subscriptionId);
  g.Ack.addSequence(b, sequence);
  return finish(b, 0, g.Message.Ack, g.Ack.endAck(b));
}

// ---------------------------------------------------------------------------------------------
// Decoding

export interface Welcome {
  protocolMajor: number;
  protocolMinor: number;
  serverName: string;
  serverVersion: string;
  tickHz: number;
  clockNs: bigint;
  startClockNs: bigint;
  maxMessageBytes: number;
  maxSubscriptions: number;
}

export interface ClipInfo {
  name: string;
  duration: number;
  jointCount: number;
  startTime: number;
  floatCount: number;
}

export interface Transform {
  translation: Vec3;
  rotation: Quat;
  scale: Vec3;
}

export interface Subscription {
  id: number;
  reloaded: boolean;
  clip: string;
  duration: number;
  startTime: number;
  loop: LoopName;
  space: SpaceName;
  jointNames: string[];
  parents: number[];
  restPose: Transform[];
  joints: number[];  // the skeleton index of each joint a frame carries
  floatNames: string[];
  sendHz: number;
  rate: number;
  paused: boolean;
  tick: bigint;
  encoding: EncodingName;
  compact: CompactScheme | null;
}

// A PoseFrame as it came: decoding its joints needs its subscription (client.ts).
export interface RawFrame {
  subscriptionId: number;
  sequence: bigint;
  tick: bigint;
  timeNs: bigint;
  clipTime: number;
  local: Transform[] | null;
  model: number[][][] | null;  // per joint, the Affine's columns c0..c3 of three each
  floats: number[];
  compact: Uint8Array | null;
  compactBase: bigint | null;
}

export interface PlaybackState {
  subscriptionId: number;
  tick: bigint;
  time: number;
  rate: number;
  paused: boolean;
}

export interface Pong {
  clientTimeNs: bigint;
  clockNs: bigint;
  tick: bigint;
}

export interface ServerErrorInfo {
  code: number;
  message: string;
  subscriptionId: number;
  fatal: boolean;
}

export type Decoded =
  | { type: "welcome"; value: Welcome }
  | { type: "clipList"; value: ClipInfo[] }
  | { type: "subscribed"; value: Subscription }
  | { type: "playbackChanged"; value: PlaybackState }
  | { type: "unsubscribed"; value: { subscriptionId: number } }
  | { type: "pong"; value: Pong }
  | { type: "frame"; value: RawFrame }
  | { type: "error"; value: ServerErrorInfo }
  | { type: "unknown"; value: number };

export interface DecodedEnvelope {
  requestId: number;
  message: Decoded;
}

const vec3 = (v: g.Vec3 | null): Vec3 => (v ? [v.x(), v.y(), v.z()] : [0, 0, 0]);
const quat = (q: g.Quat | null): Quat => (q ? [q.x(), q.y(), q.z(), q.w()] : [0, 0, 0, 1]);

function transform(t: g.Transform | null): Transform {
  if (!t) throw new ProtocolError("a transform vector entry is missing");
  return { translation: vec3(t.translation()), rotation: quat(t.rotation()), scale: vec3(t.scale()) };
}

// A vector's length, checked against the buffer: the JavaScript runtime reads past the end
// as zeros instead of failing, so a corrupt length would otherwise make a long loop of garbage.
function checkedLength(length: number, elementBytes: number, bufferBytes: number,
                       what: string): number {
  if (length * elementBytes > bufferBytes) {
    throw new ProtocolError(`malformed message: ${what} has ${length} entries, more than the ` +
                            `${bufferBytes}-byte message holds`);
  }
  return length;
}

function strings(count: number, get: (i: number) => string | null): string[] {
  const out: string[] = [];
  for (let i = 0; i < count; ++i) out.push(get(i) ?? "");
  return out;
}

function readScheme(layout: g.CompactLayout | null, frameJoints: number, bytes: number): CompactScheme {
  if (!layout) throw new CompactError("a Compact subscription's Subscribed has no compact layout");
  const vectors = (length: number, get: (i: number) => g.Vec3 | null, what: string): Vec3[] => {
    const out: Vec3[] = [];
    for (let i = 0; i < checkedLength(length, 12, bytes, what); ++i) out.push(vec3(get(i)));
    return out;
  };
  const fixedCount = layout.rotationFixedLength(), valueCount = layout.rotationValueLength();
  let fixedRotations: (Quat | null)[] | null = null;
  // Absent and empty read alike here; both are "no rotation is fixed" when both are absent.
  if (fixedCount || valueCount) {
    if (fixedCount !== frameJoints || valueCount !== frameJoints) {
      throw new CompactError(`compact layout: rotation_fixed and rotation_value have ` +
                             `${fixedCount} and ${valueCount} entries for ${frameJoints} ` +
                             `frame joints`);
    }
    fixedRotations = [];
    for (let k = 0; k < frameJoints; ++k) {
      fixedRotations.push(layout.rotationFixed(k) ? quat(layout.rotationValue(k)) : null);
    }
  }
  return validateScheme({
    rotationBits: layout.rotationBits(),
    translationBits: layout.translationBits(),
    scaleBits: layout.scaleBits(),
    keyInterval: layout.keyInterval(),
    translationMin: vectors(layout.translationMinLength(), (i) => layout.translationMin(i), "translation_min"),
    translationExtent: vectors(layout.translationExtentLength(), (i) => layout.translationExtent(i), "translation_extent"),
    scaleMin: vectors(layout.scaleMinLength(), (i) => layout.scaleMin(i), "scale_min"),
    scaleExtent: vectors(layout.scaleExtentLength(), (i) => layout.scaleExtent(i), "scale_extent"),
    fixedRotations,
  }, frameJoints);
}

const LOOP_NAMES = new Map<number, LoopName>([[0, "clamp"], [1, "loop"], [2, "pingpong"]]);

function subscription(s: g.Subscribed, bytes: number): Subscription {
  const id = s.subscriptionId();
  const jointCount = checkedLength(s.jointNamesLength(), 4, bytes, "Subscribed.joint_names");
  const joints: number[] = [];
  for (let i = 0; i < checkedLength(s.jointsLength(), 4, bytes, "Subscribed.joints"); ++i) {
    const j = s.joints(i) ?? 0;
    if (j >= jointCount) {
      throw new ProtocolError(`subscription ${id}: frame joint ${i} is skeleton joint ${j}, ` +
                              `but the skeleton has ${jointCount}`);
    }
    joints.push(j);
  }
  const parents: number[] = [];
  for (let i = 0; i < checkedLength(s.parentsLength(), 4, bytes, "Subscribed.parents"); ++i) {
    parents.push(s.parents(i) ?? -1);
  }
  const restPose: Transform[] = [];
  for (let i = 0; i < checkedLength(s.restPoseLength(), 40, bytes, "Subscribed.rest_pose"); ++i) {
    restPose.push(transform(s.restPose(i)));
  }
  const encodingNumber = s.encoding();
  const encoding = encodingNumber === g.Encoding.Float32 ? "float32"
      : encodingNumber === g.Encoding.Compact ? "compact" : null;
  if (!encoding) {
    throw new ProtocolError(`subscription ${id} uses encoding ${encodingNumber}, which this ` +
                            `client does not know`);
  }
  const space: SpaceName = s.space() === g.Space.Model ? "model" : "local";
  let compact: CompactScheme | null = null;
  if (encoding === "compact") {
    if (space !== "local") {
      throw new ProtocolError(`subscription ${id} is Compact in model space, which the ` +
                              `protocol does not define`);
    }
    try {
      compact = readScheme(s.compact(), joints.length, bytes);
    } catch (error) {
      throw new ProtocolError(`subscription ${id}: ${(error as Error).message}`);
    }
  }
  return {
    id,
    reloaded: s.reason() !== g.SubscribedReason.Subscribed,
    clip: s.clip() ?? "",
    duration: s.duration(),
    startTime: s.startTime(),
    loop: LOOP_NAMES.get(s.loopMode()) ?? "loop",
    space,
    jointNames: strings(jointCount, (i) => s.jointNames(i)),
    parents,
    restPose,
    joints,
    floatNames: strings(checkedLength(s.floatNamesLength(), 4, bytes, "Subscribed.float_names"),
                        (i) => s.floatNames(i)),
    sendHz: s.sendHz(),
    rate: s.rate(),
    paused: s.paused(),
    tick: s.tick(),
    encoding,
    compact,
  };
}

function frame(f: g.PoseFrame, bytes: number): RawFrame {
  let local: Transform[] | null = null, model: number[][][] | null = null;
  const localCount = checkedLength(f.localLength(), 40, bytes, "PoseFrame.local");
  if (localCount) {
    local = [];
    for (let i = 0; i < localCount; ++i) local.push(transform(f.local(i)));
  }
  const modelCount = checkedLength(f.modelLength(), 48, bytes, "PoseFrame.model");
  if (modelCount) {
    model = [];
    for (let i = 0; i < modelCount; ++i) {
      const a = f.model(i);
      if (!a) throw new ProtocolError("a model matrix is missing");
      model.push([vec3(a.c0()), vec3(a.c1()), vec3(a.c2()), vec3(a.c3())]);
    }
  }
  const floats: number[] = [];
  for (let i = 0; i < checkedLength(f.floatsLength(), 4, bytes, "PoseFrame.floats"); ++i) {
    floats.push(f.floats(i) ?? 0);
  }
  const compactLength = checkedLength(f.compactLength(), 1, bytes, "PoseFrame.compact");
  let compact: Uint8Array | null = null;
  if (f.compactLength() || f.compactArray()) {
    compact = new Uint8Array(compactLength);
    for (let i = 0; i < compactLength; ++i) compact[i] = f.compact(i) ?? 0;
  }
  return {
    subscriptionId: f.subscriptionId(),
    sequence: f.sequence(),
    tick: f.tick(),
    timeNs: f.timeNs(),
    clipTime: f.clipTime(),
    local,
    model,
    floats,
    compact,
    compactBase: f.compactBase(),
  };
}

// Decodes one Envelope (a WebSocket message's bytes). Throws ProtocolError for a buffer that is
// too short, lacks the INBT identifier, or does not read as the message its tag names.
export function decodeEnvelope(bytes: Uint8Array): DecodedEnvelope {
  if (bytes.length < 8) {
    throw new ProtocolError(`message of ${bytes.length} bytes is too short for an envelope`);
  }
  const bb = new flatbuffers.ByteBuffer(bytes);
  if (!bb.__has_identifier(FILE_IDENTIFIER)) {
    const got = String.fromCharCode(...bytes.subarray(4, 8));
    throw new ProtocolError(`message lacks the INBT identifier (got ${JSON.stringify(got)})`);
  }
  const rootOffset = bb.readUint32(0);
  if (rootOffset + 4 > bytes.length) {
    throw new ProtocolError(`malformed message: its root offset ${rootOffset} lies outside ` +
                            `its ${bytes.length} bytes`);
  }
  try {
    const envelope = g.Envelope.getRootAsEnvelope(bb);
    const requestId = envelope.requestId();
    const type = envelope.messageType();
    const n = bytes.length;
    const table = <T extends { bb: flatbuffers.ByteBuffer | null }>(obj: T): T => {
      // The generated message() is typed for the runtime's Table, which the generated classes
      // match but for bb's nullability.
      const got = envelope.message(obj as unknown as flatbuffers.Table) as unknown as T | null;
      if (!got) throw new ProtocolError(`malformed message: union tag ${type} without its table`);
      return got;
    };
    let message: Decoded;
    switch (type) {
      case g.Message.Welcome: {
        const w = table(new g.Welcome());
        message = { type: "welcome", value: {
          protocolMajor: w.protocolMajor(), protocolMinor: w.protocolMinor(),
          serverName: w.serverName() ?? "", serverVersion: w.serverVersion() ?? "",
          tickHz: w.tickHz(), clockNs: w.clockNs(), startClockNs: w.startClockNs(),
          maxMessageBytes: w.maxMessageBytes(), maxSubscriptions: w.maxSubscriptions() } };
        break;
      }
      case g.Message.ClipList: {
        const list = table(new g.ClipList());
        const clips: ClipInfo[] = [];
        for (let i = 0; i < checkedLength(list.clipsLength(), 4, n, "ClipList.clips"); ++i) {
          const c = list.clips(i);
          if (!c) throw new ProtocolError("malformed message: a ClipList entry is missing");
          clips.push({ name: c.name() ?? "", duration: c.duration(), jointCount: c.jointCount(),
                       startTime: c.startTime(), floatCount: c.floatCount() });
        }
        message = { type: "clipList", value: clips };
        break;
      }
      case g.Message.Subscribed:
        message = { type: "subscribed", value: subscription(table(new g.Subscribed()), n) };
        break;
      case g.Message.PlaybackChanged: {
        const p = table(new g.PlaybackChanged());
        message = { type: "playbackChanged", value: {
          subscriptionId: p.subscriptionId(), tick: p.tick(), time: p.time(), rate: p.rate(),
          paused: p.paused() } };
        break;
      }
      case g.Message.Unsubscribed:
        message = { type: "unsubscribed",
                    value: { subscriptionId: table(new g.Unsubscribed()).subscriptionId() } };
        break;
      case g.Message.Pong: {
        const p = table(new g.Pong());
        message = { type: "pong",
                    value: { clientTimeNs: p.clientTimeNs(), clockNs: p.clockNs(), tick: p.tick() } };
        break;
      }
      case g.Message.PoseFrame:
        message = { type: "frame", value: frame(table(new g.PoseFrame()), n) };
        break;
      case g.Message.Error: {
        const e = table(new g.Error());
        message = { type: "error", value: { code: e.code(), message: e.message() ?? "",
                                            subscriptionId: e.subscriptionId(), fatal: e.fatal() } };
        break;
      }
      default:
        // A newer server's message, or one a client never receives: ignored by the caller.
        message = { type: "unknown", value: type };
    }
    return { requestId, message };
  } catch (error) {
    if (error instanceof ProtocolError) throw error;
    throw new ProtocolError(`malformed message: ${(error as Error).message}`);
  }
}
