// `node clients/web/cli.mjs list|watch` (the JavaScript client over the server's WebSocket)
// against `inbetween client list|watch` (the C++ client over TCP) on one real `inbetween serve`
// with the demo library: the same bytes for list, the same lines for frames of the same clip
// time (sequence, tick and time_ns are each subscription's own), in float32, compact and model
// space; and the client library's ChangePlayback, Ping and errors.
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import path from "node:path";
import { after, before, test as nodeTest } from "node:test";

import { INBETWEEN, SOURCE_DIR, loadClient, run, serverHasWebSocket, startServer } from "./support.mjs";

const CLI = path.join(SOURCE_DIR, "clients", "web", "cli.mjs");
const web = await loadClient();
let server;

const skip = (await serverHasWebSocket()) ? false
    : "this build's `inbetween serve` has no --http-listen (WebSocket) yet";
const test = (name, body) => nodeTest(name, { skip }, body);

before(async () => {
  if (!skip) server = await startServer();
});
after(async () => {
  await server?.stop();
});

// Runs the node CLI without the WebSocket flag: it must add it for itself.
const node = (...args) => run(process.execPath, [CLI, ...args]);
const cpp = (...args) => run(INBETWEEN, ["client", ...args]);

function byClipTime(stdout) {
  const frames = new Map();
  for (const line of stdout.trimEnd().split("\n")) {
    const clipTime = JSON.parse(line).clip_time;
    // The line without the subscription's own counters: the rest must match byte for byte.
    frames.set(clipTime, line.replace(/"sequence":\d+,/, "").replace(/,"tick":\d+,"time_ns":-?\d+/, ""));
  }
  return frames;
}

async function compareWatch(args, count = 40) {
  // Node starts slower than the C++ client (more so under the sanitizers), so it watches 1.5 s
  // more: its window then covers the C++ client's, and their frames share clip times.
  const longer = count + 90;
  const [mine, theirs] = await Promise.all([
    node("watch", ...args, "--url", server.url, "--count", String(longer), "--json"),
    cpp("watch", ...args, "--server", server.address, "--count", String(count), "--json"),
  ]);
  assert.equal(mine.code, 0, mine.stderr);
  assert.equal(theirs.code, 0, theirs.stderr);
  const a = byClipTime(mine.stdout), b = byClipTime(theirs.stdout);
  assert.equal(mine.stdout.trimEnd().split("\n").length, longer);
  const common = [...a.keys()].filter((t) => b.has(t));
  // Both start at clip time 0 and play at the tick rate; a busy machine may drop a frame or two.
  assert.ok(common.length >= count / 2, `only ${common.length} common clip times`);
  for (const t of common) assert.equal(a.get(t), b.get(t), `clip_time ${t}`);
  return common.length;
}

test("list prints exactly what the C++ client prints", async () => {
  const [mine, theirs] = await Promise.all([node("list", "--url", server.url),
                                            cpp("list", "--server", server.address)]);
  assert.equal(mine.code, 0, mine.stderr);
  assert.equal(mine.stdout, theirs.stdout);
  assert.deepEqual(mine.stdout.trimEnd().split("\n").map((l) => l.split("\t")[0]),
                   ["DemoRig/idle", "DemoRig/walk", "DemoRig/wave"]);
  // --server names the HTTP listener, the same server.
  const byServer = await node("list", "--server", server.http);
  assert.equal(byServer.stdout, theirs.stdout);
});

test("watch --json, float32: the C++ client's lines", async () => {
  await compareWatch(["DemoRig/walk"]);
});

// Both clients acknowledge, so the server sends both deltas (test_decoding.mjs also decodes a
// recorded stream against the C++ decoder).
test("watch --json --encoding compact: the C++ client's decoded floats", async () => {
  await compareWatch(["DemoRig/walk", "--encoding", "compact"], 90);
});

// The JavaScript client acknowledges every Compact frame, so the server sends it deltas: they
// decode to exactly the key frames a client that does not acknowledge gets at that clip time.
test("the server's Compact deltas decode to its key frames, bit for bit", async () => {
  const acking = await web.Client.connect(server.url, { timeoutMs: 5000 });
  const plain = await web.Client.connect(server.url, { timeoutMs: 5000,
                                                       acknowledgeCompact: false });
  try {
    await acking.subscribe({ clip: "DemoRig/walk", encoding: "compact" });
    await plain.subscribe({ clip: "DemoRig/walk", encoding: "compact" });
    const frames = [], keys = new Map();
    for (let n = 0; n < 150; ++n) {
      const [a, p] = await Promise.all([acking.nextFrame(), plain.nextFrame()]);
      frames.push(a);
      assert.equal(p.compactBase, null, `the non-acknowledging client's frame ${p.sequence}`);
      keys.set(p.clipTime, p);
    }
    const deltas = frames.filter((f) => f.compactBase !== null);
    assert.ok(deltas.length >= 120, `${deltas.length} deltas in ${frames.length} frames`);
    let compared = 0;
    for (const f of deltas) {
      assert.ok(f.compactBase < f.sequence && f.sequence - f.compactBase < 32n);
      const key = keys.get(f.clipTime);
      if (key === undefined) continue;
      ++compared;
      assert.equal(JSON.stringify(f.joints), JSON.stringify(key.joints), `clip time ${f.clipTime}`);
    }
    assert.ok(compared >= 60, `${compared} deltas met a key frame of the same clip time`);
  } finally {
    acking.close();
    plain.close();
  }
});

test("watch --json --space model and --joints", async () => {
  await compareWatch(["DemoRig/wave", "--space", "model"]);
  await compareWatch(["DemoRig/wave", "--joints", "Hips,Spine,LeftUpperArm", "--encoding", "compact"]);
});

test("watch's text lines with --joints equal the C++ client's", async () => {
  const args = ["watch", "DemoRig/walk", "--joints", "Hips,LeftUpperLeg", "--count", "30"];
  const [mine, theirs] = await Promise.all([node(...args, "--url", server.url),
                                            cpp(...args, "--server", server.address)]);
  assert.equal(mine.code, 0, mine.stderr);
  const strip = (out) => new Map(out.trimEnd().split("\n").map((l) => {
    const rest = l.replace(/ {2}seq \d+ {2}tick \d+/, "");
    return [rest.match(/clip (\S+) s/)[1], rest];
  }));
  const a = strip(mine.stdout), b = strip(theirs.stdout);
  const common = [...a.keys()].filter((t) => b.has(t));
  assert.ok(common.length >= 15);
  for (const t of common) assert.equal(a.get(t), b.get(t));
});

test("errors are one line naming what was wrong, exit status 1", async () => {
  const unknown = await node("watch", "DemoRig/nope", "--url", server.url, "--count", "1");
  assert.equal(unknown.code, 1);
  assert.match(unknown.stderr, /^inbetween client: .*DemoRig\/nope/);
  const badServer = await node("list", "--server", "127.0.0.1");
  assert.equal(badServer.code, 1);
  assert.match(badServer.stderr, /--server: '127.0.0.1' is not HOST:PORT/);
  const badOption = await node("watch", "DemoRig/walk", "--encoding", "zip");
  assert.equal(badOption.code, 1);
  assert.match(badOption.stderr, /--encoding: zip not in/);
  // Nothing listens on port 1.
  const refused = await node("list", "--url", "ws://127.0.0.1:1/ws", "--timeout", "2");
  assert.equal(refused.code, 1);
  assert.match(refused.stderr, /cannot connect to ws:\/\/127.0.0.1:1\/ws/);
});

test("the client library: paused start, seek, rate, ping and latency, unsubscribe", async () => {
  const client = await web.Client.connect(server.url, { timeoutMs: 5000 });
  try {
    assert.equal(client.welcome.protocolMajor, 1);
    assert.ok(client.welcome.tickHz > 0);
    const sub = await client.subscribe({ clip: "DemoRig/walk", startTime: 0.25, paused: true,
                                         encoding: "compact" });
    assert.equal(sub.paused, true);
    assert.equal((await client.nextFrame()).clipTime, 0.25);
    const seek = await client.changePlayback(sub.id, { seekTime: 0 });
    assert.equal(seek.time, 0);
    assert.equal(seek.paused, true);
    // Frames evaluated from the answer's tick on show the new time.
    let frame;
    do frame = await client.nextFrame(); while (frame.tick < seek.tick);
    assert.equal(frame.clipTime, 0);
    const resumed = await client.changePlayback(sub.id, { paused: false, rate: 2 });
    assert.equal(resumed.paused, false);
    assert.equal(resumed.rate, 2);
    do frame = await client.nextFrame(); while (frame.tick < resumed.tick + 6n);
    // Rate 2 from the resume tick: clip seconds = 2 × ticks / tick_hz.
    const expected = (2 * Number(frame.tick - resumed.tick)) / client.welcome.tickHz;
    assert.ok(Math.abs(frame.clipTime - expected) < 1e-9, `${frame.clipTime} vs ${expected}`);
    for (let i = 0; i < 5; ++i) await client.ping();
    assert.ok(client.clock.roundTripMs >= 0 && client.clock.roundTripMs < 1000);
    const latest = await client.nextFrame();
    const latency = client.latencyMs(latest);
    // Tick to arrival on one machine: more than nothing (less a round trip's uncertainty),
    // less than a second.
    assert.ok(latency > -client.clock.roundTripMs && latency < 1000, `latency ${latency} ms`);
    await client.unsubscribe(sub.id);
    await assert.rejects(client.nextFrame(300), /no frame/);
    await assert.rejects(client.changePlayback(sub.id, { paused: true }),
                         (e) => e instanceof web.ServerError && e.info.code === 12);
  } finally {
    client.close();
  }
});

test("watch --reconnect rides out a server restart and resumes the clip where it was", async () => {
  const first = await startServer();
  let second = null;
  // 150 frames: the server is stopped after the 10th, and the 140 left (2.3 s of ticks) must
  // outlast the stop on a busy machine, or the watch ends before the restart it is to ride out.
  const child = spawn(process.execPath, [CLI, "watch", "DemoRig/walk", "--url", first.url,
                                         "--count", "150", "--json", "--reconnect", "--timeout", "10"]);
  let stdout = "", stderr = "";
  child.stderr.on("data", (d) => (stderr += d));
  const exited = new Promise((resolve) => child.once("exit", resolve));
  const killer = setTimeout(() => child.kill("SIGKILL"), 45000);
  try {
    await new Promise((resolve) => child.stdout.on("data", (d) => {
      stdout += d;
      if (stdout.split("\n").length > 10) resolve();
    }));
    await first.stop();
    second = await startServer([], first.ports);
    const code = await exited;
    assert.equal(code, 0, stderr);
  } finally {
    clearTimeout(killer);
    child.kill();
    await second?.stop();
  }
  const frames = stdout.trimEnd().split("\n").map((l) => JSON.parse(l));
  assert.equal(frames.length, 150);
  assert.match(stderr, /the connection was lost; reconnected to .* \(1\)/);
  // The new subscription starts at sequence 0, at the clip time the last frame showed.
  const restart = frames.findIndex((f, i) => i > 0 && f.sequence === 0);
  assert.ok(restart > 0, "no frame of a second subscription");
  assert.equal(frames[restart].clip_time, frames[restart - 1].clip_time);
});
