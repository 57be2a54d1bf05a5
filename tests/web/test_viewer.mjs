// The viewer end to end in real headless Chromium (Debian's /usr/bin/chromium, driven by
// playwright-core): `inbetween serve` with the demo library serves the page; it lists the three
// demo clips; two characters (walk, wave) are added through the page's test hook; the canvas
// changes between two screenshots some frames apart; the transforms applied to the three.js
// nodes equal the reference evaluator (`inbetween sample` on the library file the page loaded)
// at each frame's clip time to 1e-5; the browser is then closed mid-stream and the server still
// serves another client. Bounded: every wait has a deadline, and the whole test 60 s.
import assert from "node:assert/strict";
import { copyFileSync, existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync }
  from "node:fs";
import os from "node:os";
import path from "node:path";
import { after, before, test as nodeTest } from "node:test";

import { INBETWEEN, SOURCE_DIR, run, serverHasWebSocket, startServer } from "./support.mjs";

const CHROMIUM = process.env.INBETWEEN_CHROMIUM ?? "/usr/bin/chromium";
const skip = !existsSync(CHROMIUM) ? `no Chromium at ${CHROMIUM}`
    : !(await serverHasWebSocket()) ? "this build's `inbetween serve` has no --http-listen yet"
    : false;
const test = (name, body) => nodeTest(name, { skip, timeout: 60000 }, body);

let server, browser, tmp;

before(async () => {
  if (skip) return;
  tmp = mkdtempSync(path.join(os.tmpdir(), "inbetween-viewer-"));
  server = await startServer();
  const { chromium } = await import(path.join(SOURCE_DIR, "clients/web/node_modules/playwright-core/index.mjs"));
  browser = await chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    timeout: 20000,
    // Root cannot use Chromium's sandbox; WebGL without a GPU is SwiftShader's.
    args: [...(process.getuid?.() === 0 ? ["--no-sandbox"] : []), "--use-angle=swiftshader",
           "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"],
  });
});

after(async () => {
  await browser?.close().catch(() => undefined);
  await server?.stop();
  if (tmp) rmSync(tmp, { recursive: true, force: true });
});

const gltfJson = (glb) => JSON.parse(glb.subarray(20, 20 + glb.readUInt32LE(12)).toString("utf8"));

// A glTF node's rest transform from the GLB's JSON chunk (glTF's defaults where absent).
function restPoses(glb) {
  const gltf = gltfJson(glb);
  return new Map(gltf.nodes.map((n) => [n.name, {
    translation: n.translation ?? [0, 0, 0], rotation: n.rotation ?? [0, 0, 0, 1],
    scale: n.scale ?? [1, 1, 1] }]));
}

// The reference pose of every node at clipTime: the rest pose, with each animated channel as
// `inbetween sample` evaluates it.
async function referencePose(file, animation, clipTime, rest) {
  const sampled = await run(INBETWEEN, ["sample", file, "--animation", animation,
                                        `--times=${clipTime}`]);
  assert.equal(sampled.code, 0, sampled.stderr);
  const pose = new Map([...rest].map(([name, t]) => [name, structuredClone(t)]));
  for (const channel of JSON.parse(sampled.stdout).samples[0].channels) {
    if (channel.path !== "weights") pose.get(channel.name)[channel.path] = channel.value;
  }
  return pose;
}

function assertClose(actual, expected, what) {
  assert.equal(actual.length, expected.length, what);
  const error = Math.max(...actual.map((v, i) => Math.abs(v - expected[i])));
  assert.ok(error <= 1e-5, `${what}: ${JSON.stringify(actual)} vs ${JSON.stringify(expected)}`);
}

// Keeps the WebGL canvas's pixels (its drawing buffer is preserved) in the page, and returns how
// many differ clearly from the ones kept before (all of them the first time).
const changedPixels = (page) => page.evaluate(() => {
  const gl = document.querySelector("#stage canvas");
  const copy = document.createElement("canvas");
  copy.width = gl.width;
  copy.height = gl.height;
  const context = copy.getContext("2d");
  context.drawImage(gl, 0, 0);
  const now = context.getImageData(0, 0, copy.width, copy.height).data;
  const before = window.keptPixels;
  window.keptPixels = now;
  if (!before || before.length !== now.length) return now.length / 4;
  let changed = 0;
  for (let i = 0; i < now.length; i += 4) {
    const d = Math.abs(now[i] - before[i]) + Math.abs(now[i + 1] - before[i + 1]) +
              Math.abs(now[i + 2] - before[i + 2]);
    if (d > 24) ++changed;
  }
  return changed;
});

// Each character of state (window.inbetweenViewer.state()) is drawn skinned exactly when glb
// (its library file, saved at glbPath) has a mesh, drives a node for every joint, and has the
// reference evaluator's pose at its frame's clip time, to 1e-5.
async function assertPosedAsReference(state, glb, glbPath) {
  const rest = restPoses(glb);
  // Skinned exactly when the file has a mesh (else drawn as a skeleton).
  const hasMesh = (gltfJson(glb).meshes ?? []).length > 0;
  for (const character of state) {
    assert.equal(character.skinned, hasMesh, `${character.clip}: skinned`);
    const nodes = gltfJson(glb).nodes.length;
    assert.ok(character.frame_joints > 0 && character.frame_joints <= nodes,
              `${character.clip}: ${character.frame_joints} joints for ${nodes} nodes`);
    assert.equal(character.joints.length, character.frame_joints,
                 `${character.clip}: every joint drives a node`);
    const reference = await referencePose(glbPath, character.clip.split("/")[1],
                                          character.clip_time, rest);
    for (const joint of character.joints) {
      const want = reference.get(joint.name);
      assert.ok(want, `${joint.name} is not a node of the file`);
      const what = `${character.clip} at ${character.clip_time} s, ${joint.name}`;
      assertClose(joint.translation, want.translation, `${what} translation`);
      // q and -q are one rotation.
      const flipped = want.rotation.map((v) => -v);
      const sameSign = joint.rotation.reduce((s, v, i) => s + v * want.rotation[i], 0) >= 0;
      assertClose(joint.rotation, sameSign ? want.rotation : flipped, `${what} rotation`);
      assertClose(joint.scale, want.scale, `${what} scale`);
    }
  }
}

async function waitFor(page, predicate, arg, what, timeoutMs = 15000) {
  try {
    await page.waitForFunction(predicate, arg, { timeout: timeoutMs, polling: 50 });
  } catch (error) {
    throw new Error(`${what}: ${error.message.split("\n")[0]}`);
  }
}

const DATA_DIR = process.env.INBETWEEN_DATA_DIR ??
    path.join(process.env.INBETWEEN_SHARED_DIR ?? path.join(SOURCE_DIR, "..", "shared"), "data");
const MOCAP = path.join(DATA_DIR, "mocap-gltf", "cmu_02_01.glb");

nodeTest("a file without a mesh is drawn as a skeleton, posed as the reference says",
         { skip: skip || (!existsSync(MOCAP) && `no shared test data at ${MOCAP}`), timeout: 60000 },
         async () => {
  // CMU's walk 02_01 as glTF: 31 joints, no mesh.
  const library = path.join(tmp, "mocap");
  mkdirSync(library);
  copyFileSync(MOCAP, path.join(library, "cmu_02_01.glb"));
  const mocapServer = await startServer(["--library", library]);
  const page = await browser.newPage({ viewport: { width: 800, height: 600 } });
  try {
    await page.goto(`http://${mocapServer.http}/?clips=cmu_02_01/take`, { timeout: 15000 });
    await waitFor(page, () => window.inbetweenViewer.state()[0]?.sequence >= 3, null,
                  "frames of the mocap clip");
    const state = await page.evaluate(() => window.inbetweenViewer.state());
    assert.equal(state[0].skinned, false);
    await assertPosedAsReference(state, readFileSync(MOCAP), MOCAP);
  } finally {
    await page.close();
    await mocapServer.stop();
  }
});

test("the page shows two streamed characters posed as the reference evaluator says", async () => {
  const page = await browser.newPage({ viewport: { width: 1100, height: 650 } });
  const errors = [];
  page.on("pageerror", (error) => errors.push(error.message));
  await page.goto(`http://${server.http}/`, { timeout: 15000 });
  await page.evaluate(() => window.inbetweenViewer.ready);
  const options = await page.locator("#clips option").evaluateAll((o) => o.map((e) => e.value));
  assert.deepEqual(options, ["DemoRig/idle", "DemoRig/walk", "DemoRig/wave"]);

  await page.evaluate(async () => {
    await window.inbetweenViewer.addCharacter("DemoRig/walk");
    await window.inbetweenViewer.addCharacter("DemoRig/wave");
  });
  await waitFor(page, () => window.inbetweenViewer.state().every((c) => c.sequence !== null),
                null, "the characters' first frames");
  const first = await page.locator("#stage canvas").screenshot();
  await changedPixels(page);
  const [walk] = await page.evaluate(() => window.inbetweenViewer.state());
  // Some frames later (at least 12 ticks, 0.2 s at 60 Hz).
  await waitFor(page, (s) => window.inbetweenViewer.state()[0].sequence >= s + 12, walk.sequence,
                "twelve more frames");
  const second = await page.locator("#stage canvas").screenshot();
  const changed = await changedPixels(page);
  assert.ok(!second.equals(first), "the canvas's screenshots are the same");
  // Two characters moving: hundreds of pixels, not a readout's digit.
  assert.ok(changed > 200, `only ${changed} pixels changed`);

  // The library file the page drew, as the reference's input.
  const glbPath = path.join(tmp, "DemoRig.glb");
  const glb = Buffer.from(await (await fetch(`http://${server.http}/library/DemoRig`)).arrayBuffer());
  writeFileSync(glbPath, glb);
  const state = await page.evaluate(() => window.inbetweenViewer.state());
  assert.deepEqual(state.map((c) => c.clip), ["DemoRig/walk", "DemoRig/wave"]);
  await assertPosedAsReference(state, glb, glbPath);
  const walkPanel = page.locator(".character").first();
  assert.match(await walkPanel.locator(".fps").textContent(), /^\d+ fps$/);
  const latency = await walkPanel.locator(".latency").textContent();
  const latencyMs = Number(latency.match(/^latency (-?[\d.]+) ms$/)?.[1]);
  assert.ok(latencyMs > -50 && latencyMs < 1000, latency);

  // The walk's controls: pause holds the clip time while frames go on; seek jumps; speed 2
  // plays two clip seconds a second.
  const walkState = () => page.evaluate(() => window.inbetweenViewer.state()[0]);
  await walkPanel.locator(".play").click();
  await waitFor(page, () => document.querySelector(".character .play").textContent === "Play",
                null, "the pause's answer");
  // Frames of ticks before the answer's may still be on their way.
  await waitFor(page, () => {
    const walk = window.inbetweenViewer.state()[0];
    return walk.tick >= walk.playback.tick;
  }, null, "a frame of the paused playback");
  let before = await walkState();
  await waitFor(page, (s) => window.inbetweenViewer.state()[0].sequence >= s + 5, before.sequence,
                "frames while paused");
  let later = await walkState();
  assert.equal(later.clip_time, before.clip_time, "paused, the clip time moved");
  await walkPanel.locator(".seek").evaluate((input) => {
    input.value = "0.25";
    input.dispatchEvent(new Event("input"));
  });
  await waitFor(page, () => window.inbetweenViewer.state()[0].clip_time === 0.25, null, "the seek");
  await walkPanel.locator(".speed").fill("2");
  await walkPanel.locator(".speed").dispatchEvent("change");
  await walkPanel.locator(".play").click();
  await waitFor(page, () => document.querySelector(".character .play").textContent === "Pause",
                null, "the resume's answer");
  await waitFor(page, () => {
    const walk = window.inbetweenViewer.state()[0];
    return walk.tick >= walk.playback.tick;
  }, null, "a frame of the resumed playback");
  before = await walkState();
  await waitFor(page, (s) => window.inbetweenViewer.state()[0].sequence >= s + 10, before.sequence,
                "frames at speed 2");
  later = await walkState();
  const duration = 1.0;  // the demo walk's (`inbetween client list`)
  const played = (later.clip_time - before.clip_time + duration) % duration;
  // Ticks, not sequences: a busy server may skip a tick, which advances the clip but sends none.
  const expected = ((2 * (later.tick - before.tick)) / 60) % duration;
  assert.ok(Math.abs(played - expected) < 1e-6, `speed 2: ${played} s for ${expected} s`);

  // A server restart: the page reconnects, and each character streams again (a new
  // subscription, its sequence from 0).
  const sequences = (await page.evaluate(() => window.inbetweenViewer.state())).map((c) => c.sequence);
  const ports = server.ports;
  await server.stop();
  server = await startServer([], ports);
  await waitFor(page, (old) => {
    const now = window.inbetweenViewer.state();
    return now.length === 2 && now.every((c, i) => c.sequence !== null && c.sequence < old[i] &&
                                                   c.sequence >= 3);
  }, sequences, "frames after the server's restart");
  assert.deepEqual(errors, []);

  // Closed mid-stream: the server drops the connection and goes on serving.
  await browser.close();
  browser = null;
  const list = await run(INBETWEEN, ["client", "list", "--server", server.address]);
  assert.equal(list.code, 0, list.stderr);
  assert.equal(list.stdout.split("\n").filter(Boolean).length, 3);
  const watch = await run(process.execPath, [path.join(SOURCE_DIR, "clients/web/cli.mjs"), "watch",
                                             "DemoRig/walk", "--url", server.url, "--count", "5"]);
  assert.equal(watch.code, 0, watch.stderr);
  assert.ok(server.running(), "the server exited");
});
