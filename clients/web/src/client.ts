// The JavaScript client of the Inbetween pose server, for the browser viewer and for Node 20
// (run with --experimental-websocket, which cli.mjs does for itself): a WebSocket to the
// server's /ws, carrying one Envelope per binary message. Hello on connect, then requests that
// resolve with their answer (matched by request id, with a timeout) while frames flow: every
// PoseFrame is decoded, Float32 or Compact (acknowledged, so the server may send deltas), and
// handed to onFrame or queued for nextFrame().
import { CompactError, CompactHistory, Quat, Vec3 } from "./compact";
import {
  ClipInfo, DecodedEnvelope, PlaybackChange, PlaybackState, ProtocolError, RawFrame,
  ServerErrorInfo, SubscribeOptions, Subscription, Welcome, decodeEnvelope, encodeAck,
  encodeChangePlayback, encodeHello, encodeListClips, encodePing, encodeSubscribe,
  encodeUnsubscribe,
} from "./protocol";

export * from "./protocol";
export { CompactError } from "./compact";

export class ClientError extends Error {}
// The connection is gone (closed by either side, or refused).
export class ConnectionLost extends ClientError {}
export class Timeout extends ClientError {}
// An Error message from the server; one naming a subscription has ended it.
export class ServerError extends ClientError {
  constructor(readonly info: ServerErrorInfo) {
    super(info.message || `server error ${info.code}`);
  }
}

export interface JointPose {
  name: string;
  translation: Vec3;
  rotation: Quat;
  scale: Vec3;
}

export interface ModelJoint {
  name: string;
  matrix: number[][];  // the Affine's columns c0..c3, three values each
}

export interface Frame {
  subscriptionId: number;
  sequence: bigint;
  tick: bigint;
  timeNs: bigint;  // the server's monotonic clock at the tick's instant
  clipTime: number;
  joints: JointPose[];  // local space (empty in model space)
  model: ModelJoint[];  // model space (empty in local space)
  floats: number[];
  compactBase: bigint | null;  // Compact: the frame this one is a delta against (null: a key frame)
  subscription: Subscription;
  receivedMs: number;  // the client's clock (nowMs()) when it arrived
}

export interface ClientOptions {
  clientName?: string;
  timeoutMs?: number;  // for the connection and each request's answer
  acknowledgeCompact?: boolean;  // send Ack for every decoded Compact frame (default true)
  maxQueuedFrames?: number;  // frames kept for nextFrame(); beyond, the oldest are dropped
  maxMessageBytes?: number;  // a larger message from the server is a protocol error (64 MiB)
}

export interface ClockSample {
  roundTripMs: number;
  offsetMs: number;  // server clock − client clock, estimated at the round trip's midpoint
}

// The client's monotonic clock in milliseconds (the page's or the process's).
export function nowMs(): number {
  return performance.now();
}

interface Pending {
  expected: string;
  resolve: (d: DecodedEnvelope) => void;
  reject: (e: Error) => void;
  timer: ReturnType<typeof setTimeout>;
}

export class Client {
  welcome!: Welcome;
  readonly subscriptions = new Map<number, Subscription>();
  // Set to take frames as they arrive; when null they queue for nextFrame().
  onFrame: ((frame: Frame) => void) | null = null;
  // Errors nobody asked for: a server Error with request id 0, or the connection's loss.
  onError: ((error: Error) => void) | null = null;
  // The estimate of the least-delayed Ping so far (null before the first Pong).
  clock: ClockSample | null = null;

  private readonly pending = new Map<number, Pending>();
  private readonly histories = new Map<number, CompactHistory>();
  private readonly queue: Frame[] = [];
  private waiters: { resolve: (f: Frame) => void; reject: (e: Error) => void }[] = [];
  private nextRequestId = 1;
  private closedWith: Error | null = null;
  private readonly timeoutMs: number;
  private readonly acknowledgeCompact: boolean;
  private readonly maxQueuedFrames: number;
  private readonly maxMessageBytes: number;
  droppedFromQueue = 0;

  private constructor(private readonly ws: WebSocket, options: ClientOptions) {
    this.timeoutMs = options.timeoutMs ?? 5000;
    this.acknowledgeCompact = options.acknowledgeCompact ?? true;
    this.maxQueuedFrames = options.maxQueuedFrames ?? 4096;
    this.maxMessageBytes = options.maxMessageBytes ?? 64 << 20;
  }

  // Opens the WebSocket (ws://HOST:PORT/ws) and says Hello; rejects with a ClientError naming
  // the URL when either fails within the timeout.
  static async connect(url: string, options: ClientOptions = {}): Promise<Client> {
    if (typeof WebSocket === "undefined") {
      throw new ClientError("this JavaScript runtime has no WebSocket (Node 20 needs " +
                            "--experimental-websocket)");
    }
    let ws: WebSocket;
    try {
      ws = new WebSocket(url);
    } catch (error) {
      throw new ClientError(`cannot connect to ${url}: ${(error as Error).message}`);
    }
    ws.binaryType = "arraybuffer";
    const client = new Client(ws, options);
    const timeoutMs = client.timeoutMs;
    await new Promise<void>((resolve, reject) => {
      const timer = setTimeout(() => {
        ws.close();
        reject(new Timeout(`cannot connect to ${url}: no answer within ${timeoutMs / 1000} s`));
      }, timeoutMs);
      ws.onopen = () => {
        clearTimeout(timer);
        resolve();
      };
      ws.onerror = () => {
        clearTimeout(timer);
        reject(new ConnectionLost(`cannot connect to ${url}`));
      };
      ws.onclose = (event: CloseEvent) => {
        clearTimeout(timer);
        reject(new ConnectionLost(`cannot connect to ${url}: closed (${event.code})`));
      };
    });
    ws.onmessage = (event: MessageEvent) => client.receive(event.data);
    ws.onerror = () => client.fail(new ConnectionLost(`the connection to ${url} failed`));
    ws.onclose = (event: CloseEvent) =>
      client.fail(new ConnectionLost(`the server closed the connection (${event.code}` +
                                     `${event.reason ? `: ${event.reason}` : ""})`));
    try {
      const answer = await client.request(
          (id) => encodeHello(id, options.clientName ?? "inbetween-web/0.1"), "welcome");
      client.welcome = answer.message.value as Welcome;
    } catch (error) {
      client.close();
      throw error;
    }
    return client;
  }

  get isOpen(): boolean {
    return this.closedWith === null;
  }

  close(): void {
    this.fail(new ConnectionLost("the connection is closed"), false);
    try {
      this.ws.close();
    } catch {
      // Already closing.
    }
  }

  async listClips(): Promise<ClipInfo[]> {
    return (await this.request(encodeListClips, "clipList")).message.value as ClipInfo[];
  }

  async subscribe(options: SubscribeOptions): Promise<Subscription> {
    const answer = await this.request((id) => encodeSubscribe(id, options), "subscribed");
    const sub = answer.message.value as Subscription;
    this.addSubscription(sub);
    return sub;
  }

  // Seeks (clip seconds, before loop mapping), sets the rate and pauses or resumes from the
  // next tick on; fields left out keep their value (the server refuses a change of nothing).
  async changePlayback(subscriptionId: number, change: PlaybackChange): Promise<PlaybackState> {
    const answer = await this.request(
        (id) => encodeChangePlayback(id, subscriptionId, change), "playbackChanged");
    return answer.message.value as PlaybackState;
  }

  async unsubscribe(subscriptionId: number): Promise<void> {
    await this.request((id) => encodeUnsubscribe(id, subscriptionId), "unsubscribed");
    this.subscriptions.delete(subscriptionId);
    this.histories.delete(subscriptionId);
    // No frame of it is handed out after the answer, queued ones included.
    for (let i = this.queue.length - 1; i >= 0; --i) {
      if (this.queue[i].subscriptionId === subscriptionId) this.queue.splice(i, 1);
    }
  }

  // One round trip; keeps the clock offset of the fastest one so far (its midpoint is the
  // least uncertain), which latency figures add to the arrival time.
  async ping(): Promise<ClockSample> {
    const sentMs = nowMs();
    const sentNs = BigInt(Math.round(sentMs * 1e6));
    const answer = await this.request((id) => encodePing(id, sentNs), "pong");
    const receivedMs = nowMs();
    const pong = answer.message.value as { clientTimeNs: bigint; clockNs: bigint };
    if (pong.clientTimeNs !== sentNs) throw new ProtocolError("Pong does not echo the Ping's time");
    const sample = { roundTripMs: receivedMs - sentMs,
                     offsetMs: Number(pong.clockNs) / 1e6 - (sentMs + receivedMs) / 2 };
    if (!this.clock || sample.roundTripMs <= this.clock.roundTripMs) this.clock = sample;
    return sample;
  }

  // Milliseconds from a frame's tick instant to its arrival, on the server's clock (null before
  // a Ping has estimated the offset).
  latencyMs(frame: Frame): number | null {
    if (!this.clock) return null;
    return frame.receivedMs + this.clock.offsetMs - Number(frame.timeNs) / 1e6;
  }

  // The next frame of any subscription (when onFrame is not set), within timeoutMs.
  nextFrame(timeoutMs = this.timeoutMs): Promise<Frame> {
    const queued = this.queue.shift();
    if (queued) return Promise.resolve(queued);
    if (this.closedWith) return Promise.reject(this.closedWith);
    return new Promise<Frame>((resolve, reject) => {
      const waiter = {
        resolve: (f: Frame) => {
          clearTimeout(timer);
          resolve(f);
        },
        reject: (e: Error) => {
          clearTimeout(timer);
          reject(e);
        },
      };
      const timer = setTimeout(() => {
        this.waiters = this.waiters.filter((w) => w !== waiter);
        reject(new Timeout(`no frame from the server within ${timeoutMs / 1000} s`));
      }, timeoutMs);
      this.waiters.push(waiter);
    });
  }

  // ------------------------------------------------------------------------------------------

  private send(bytes: Uint8Array): void {
    if (this.closedWith) throw this.closedWith;
    this.ws.send(bytes);
  }

  private request(encode: (requestId: number) => Uint8Array, expected: string): Promise<DecodedEnvelope> {
    const requestId = this.nextRequestId++;
    return new Promise<DecodedEnvelope>((resolve, reject) => {
      if (this.closedWith) {
        reject(this.closedWith);
        return;
      }
      const timer = setTimeout(() => {
        this.pending.delete(requestId);
        reject(new Timeout(`no answer to request ${requestId} within ${this.timeoutMs / 1000} s`));
      }, this.timeoutMs);
      this.pending.set(requestId, { expected, resolve, reject, timer });
      try {
        this.send(encode(requestId));
      } catch (error) {
        clearTimeout(timer);
        this.pending.delete(requestId);
        reject(error);
      }
    });
  }

  private addSubscription(sub: Subscription): void {
    // A reload starts a new history: the new layout's frames never refer to the old ones.
    this.subscriptions.set(sub.id, sub);
    this.histories.set(sub.id, new CompactHistory());
  }

  private receive(data: unknown): void {
    if (this.closedWith) return;
    try {
      if (!(data instanceof ArrayBuffer)) {
        throw new ProtocolError("the server sent a text WebSocket message; the protocol is " +
                                "binary Envelopes only");
      }
      if (data.byteLength > this.maxMessageBytes) {
        throw new ProtocolError(`message of ${data.byteLength} bytes exceeds the client's ` +
                                `maximum of ${this.maxMessageBytes}`);
      }
      this.dispatch(decodeEnvelope(new Uint8Array(data)));
    } catch (error) {
      const reason = error instanceof CompactError ? new ProtocolError(error.message) : error as Error;
      this.fail(reason);
      try {
        this.ws.close();
      } catch {
        // Already closing.
      }
    }
  }

  private dispatch(envelope: DecodedEnvelope): void {
    const { requestId, message } = envelope;
    const waiting = requestId ? this.pending.get(requestId) : undefined;
    if (waiting) {
      this.pending.delete(requestId);
      clearTimeout(waiting.timer);
      if (message.type === "error") {
        this.endedBy(message.value);
        waiting.reject(new ServerError(message.value));
      } else if (message.type !== waiting.expected) {
        waiting.reject(new ProtocolError(`expected ${waiting.expected} in answer to request ` +
                                         `${requestId}, got ${message.type}`));
      } else {
        waiting.resolve(envelope);
      }
      return;
    }
    switch (message.type) {
      case "frame":
        this.deliver(message.value);
        break;
      case "subscribed":  // a reload: the new skeleton from here on
        this.addSubscription(message.value);
        break;
      case "error":
        this.endedBy(message.value);
        this.onError?.(new ServerError(message.value));
        break;
      default:
        // An answer nobody waits for any more (it timed out), or a message type a newer
        // server sends: ignored, as the protocol asks.
        break;
    }
  }

  // A fatal error closes the connection; one naming a subscription has ended it.
  private endedBy(info: ServerErrorInfo): void {
    if (info.subscriptionId) {
      this.subscriptions.delete(info.subscriptionId);
      this.histories.delete(info.subscriptionId);
    }
    if (info.fatal) this.fail(new ServerError(info), false);
  }

  private deliver(raw: RawFrame): void {
    const sub = this.subscriptions.get(raw.subscriptionId);
    if (!sub) return;  // a subscription this client ended
    const frame = decodeFrame(sub, raw, this.histories.get(sub.id)!);
    if (sub.encoding === "compact" && this.acknowledgeCompact) {
      this.send(encodeAck(sub.id, raw.sequence));
    }
    if (this.onFrame) {
      // A bug in the listener is its own: it must not close the connection.
      try {
        this.onFrame(frame);
      } catch (error) {
        this.onError?.(error as Error);
      }
      return;
    }
    const waiter = this.waiters.shift();
    if (waiter) waiter.resolve(frame);
    else {
      this.queue.push(frame);
      if (this.queue.length > this.maxQueuedFrames) {
        this.queue.shift();
        ++this.droppedFromQueue;
      }
    }
  }

  private fail(error: Error, report = true): void {
    if (this.closedWith) return;
    this.closedWith = error;
    for (const [, p] of this.pending) {
      clearTimeout(p.timer);
      p.reject(error);
    }
    this.pending.clear();
    for (const w of this.waiters) w.reject(error);
    this.waiters = [];
    if (report) this.onError?.(error);
  }
}

// A PoseFrame's joints, named by its subscription, whatever the encoding. history keeps the
// subscription's Compact bases. Throws ProtocolError when the frame does not fit.
export function decodeFrame(sub: Subscription, raw: RawFrame, history: CompactHistory): Frame {
  const n = sub.joints.length;
  const name = (i: number) => sub.jointNames[sub.joints[i]] ?? "";
  const joints: JointPose[] = [], model: ModelJoint[] = [];
  if (sub.encoding === "compact") {
    let decoded;
    try {
      decoded = history.decode(sub.compact!, raw.sequence, raw.compact, raw.compactBase);
    } catch (error) {
      throw new ProtocolError(`subscription ${sub.id}: ${(error as Error).message}`);
    }
    decoded.forEach((t, i) => joints.push({ name: name(i), ...t }));
  } else if (sub.space === "local") {
    const local = raw.local ?? [];
    if (local.length !== n) {
      throw new ProtocolError(`frame of subscription ${sub.id} carries ${local.length} local ` +
                              `transforms, expected ${n}`);
    }
    local.forEach((t, i) => joints.push({ name: name(i), ...t }));
  } else {
    const matrices = raw.model ?? [];
    if (matrices.length !== n) {
      throw new ProtocolError(`frame of subscription ${sub.id} carries ${matrices.length} model ` +
                              `matrices, expected ${n}`);
    }
    matrices.forEach((m, i) => model.push({ name: name(i), matrix: m }));
  }
  return {
    subscriptionId: raw.subscriptionId, sequence: raw.sequence, tick: raw.tick,
    timeNs: raw.timeNs, clipTime: raw.clipTime, joints, model, floats: raw.floats,
    compactBase: raw.compactBase, subscription: sub, receivedMs: nowMs(),
  };
}
