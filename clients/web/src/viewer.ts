// The Inbetween browser viewer: lists the server's clips, adds characters (each one
// subscription, laid out side by side), drives each character's three.js nodes with the
// streamed local transforms, matched by joint name, and shows per character its frame rate,
// tick-to-arrival latency (on the server's clock, offset estimated from Ping) and dropped
// frames (sequence gaps). A character whose library file has a mesh is drawn skinned (the file
// from /library/FILE-STEM, through GLTFLoader); one without, as a skeleton.
//
// Page parameters: ?ws=URL (default ws://<page host>/ws), ?encoding=compact (default float32),
// ?clips=A,B (characters to add on load).
//
// Test hook: window.inbetweenViewer.state() is, per character, the last frame applied to its
// nodes, {clip, sequence, clip_time, joints: [{name, translation, rotation, scale}]}, the values
// read back from the three.js objects; window.inbetweenViewer.addCharacter(clip) adds one.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { GLTF, GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

import { Client, EncodingName, Frame, Subscription } from "./client";

const params = new URLSearchParams(location.search);
const wsUrl = params.get("ws") ?? `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`;
const encoding: EncodingName = params.get("encoding") === "compact" ? "compact" : "float32";
// The library files come from the server the WebSocket goes to.
const httpBase = wsUrl.replace(/^ws/, "http").replace(/\/ws$/, "");

const CHARACTER_HEIGHT = 1.8;  // every character is scaled to this height, in scene units
const SPACING = 1.4;  // the narrowest slot a character gets
const GAP = 0.4;
const PALETTE = [0x5fb3ff, 0xffb454, 0x7ee787, 0xff7b72, 0xd2a8ff, 0x56d4dd];

const $ = <T extends HTMLElement>(selector: string) => document.querySelector(selector) as T;
const statusLine = $<HTMLSpanElement>("#status");
const clipSelect = $<HTMLSelectElement>("#clips");
const addButton = $<HTMLButtonElement>("#add");
const panels = $<HTMLElement>("#characters");
const stage = $<HTMLDivElement>("#stage");

function say(text: string, error = false): void {
  statusLine.textContent = text;
  statusLine.classList.toggle("error", error);
}

// ---------------------------------------------------------------------------------------------
// The scene

const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
stage.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1b1e24);
const camera = new THREE.PerspectiveCamera(40, 1, 0.05, 200);
camera.position.set(0, 2.4, 5.5);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0.9, 0);
controls.update();
scene.add(new THREE.HemisphereLight(0xdde6ff, 0x202020, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 2.0);
sun.position.set(3, 6, 4);
scene.add(sun);
const grid = new THREE.GridHelper(20, 40, 0x4a5060, 0x2c313a);
scene.add(grid);

function resize(): void {
  const { clientWidth: w, clientHeight: h } = stage;
  if (!w || !h) return;
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}
new ResizeObserver(resize).observe(stage);
resize();

// ---------------------------------------------------------------------------------------------
// Characters

interface Character {
  sub: Subscription;
  group: THREE.Group;  // placed and scaled on the stage; the joints below keep their own units
  byName: Map<string, THREE.Object3D>;  // the model's nodes by the file's (or skeleton's) names
  nodes: (THREE.Object3D | null)[];  // per frame joint (sub.joints order), null if not found
  skinned: boolean;
  latest: Frame | null;  // arrived, not yet applied
  applied: { clip: string; sequence: number; tick: number; clip_time: number } | null;
  arrivals: number[];  // ms, the last second's
  latencies: number[];
  dropped: number;
  lastSequence: bigint | null;
  paused: boolean;
  rate: number;
  changedAtTick: number;  // the first tick of the last PlaybackChanged (0: none yet)
  seeking: boolean;
  panel: HTMLElement;
  width: number;  // along x, after fit()
}

const characters = new Map<number, Character>();
let client: Client | null = null;
const libraryFiles = new Map<string, Promise<ArrayBuffer | null>>();

// The GLB of a library file, once per file; null when the server has none (404) or it fails.
function libraryFile(stem: string): Promise<ArrayBuffer | null> {
  let file = libraryFiles.get(stem);
  if (!file) {
    file = fetch(`${httpBase}/library/${encodeURIComponent(stem)}`)
        .then((r) => (r.ok ? r.arrayBuffer() : null))
        .catch(() => null);
    libraryFiles.set(stem, file);
  }
  return file;
}

function parseGltf(bytes: ArrayBuffer): Promise<GLTF> {
  return new Promise((resolve, reject) => new GLTFLoader().parse(bytes, "", resolve, reject));
}

// A skinned model from the file when it has a mesh; its nodes by their glTF name (the names
// Subscribed carries: GLTFLoader renames objects, so the name comes from the file's JSON).
async function skinnedModel(sub: Subscription): Promise<{ root: THREE.Object3D; byName: Map<string, THREE.Object3D> } | null> {
  const bytes = await libraryFile(sub.clip.split("/")[0]);
  if (!bytes) return null;
  let gltf: GLTF;
  try {
    gltf = await parseGltf(bytes);
  } catch (error) {
    console.warn(`inbetween viewer: ${sub.clip}'s file does not load: ${error}`);
    return null;
  }
  let hasMesh = false;
  gltf.scene.traverse((o) => {
    if ((o as THREE.Mesh).isMesh) hasMesh = true;
  });
  if (!hasMesh) return null;
  const byName = new Map<string, THREE.Object3D>();
  const nodes = (gltf.parser.json.nodes ?? []) as { name?: string }[];
  gltf.scene.traverse((o) => {
    const index = gltf.parser.associations.get(o)?.nodes;
    const name = index !== undefined ? nodes[index]?.name : undefined;
    if (name !== undefined && !byName.has(name)) byName.set(name, o);
  });
  gltf.scene.traverse((o) => {
    // Skinned meshes move with their bones: their bounds at rest would cull them wrongly.
    o.frustumCulled = false;
  });
  return { root: gltf.scene, byName };
}

// Bones built from Subscribed's skeleton (names, parents, rest pose), drawn as lines.
function skeletonModel(sub: Subscription, color: number): { root: THREE.Object3D; byName: Map<string, THREE.Object3D> } {
  const root = new THREE.Group();
  const bones = sub.jointNames.map((name, j) => {
    const bone = new THREE.Bone();
    bone.name = name;
    const rest = sub.restPose[j];
    if (rest) {
      bone.position.fromArray(rest.translation);
      bone.quaternion.fromArray(rest.rotation);
      bone.scale.fromArray(rest.scale);
    }
    return bone;
  });
  bones.forEach((bone, j) => {
    const parent = sub.parents[j];
    (parent >= 0 && parent < bones.length ? bones[parent] : root).add(bone);
  });
  const helper = new THREE.SkeletonHelper(root);
  helper.setColors(new THREE.Color(color), new THREE.Color(color).multiplyScalar(0.6));
  (helper.material as THREE.LineBasicMaterial).linewidth = 2;
  const joints = new THREE.InstancedMesh(new THREE.SphereGeometry(1, 8, 6),
                                         new THREE.MeshStandardMaterial({ color }), bones.length);
  joints.frustumCulled = false;
  const byName = new Map<string, THREE.Object3D>();
  bones.forEach((bone) => byName.has(bone.name) || byName.set(bone.name, bone));
  const group = new THREE.Group();
  group.add(root);
  // The helper and the joint markers draw in world space: they sit beside the bones, not below.
  group.userData.overlay = [helper, joints];
  group.userData.bones = bones;
  return { root: group, byName };
}

function updateJointMarkers(c: Character): void {
  const [, joints] = (c.group.userData.overlay ?? []) as [THREE.SkeletonHelper, THREE.InstancedMesh];
  const bones = c.group.userData.bones as THREE.Bone[] | undefined;
  if (!joints || !bones) return;
  const m = new THREE.Matrix4(), p = new THREE.Vector3();
  const radius = 0.025;
  bones.forEach((bone, i) => {
    bone.getWorldPosition(p);
    m.makeScale(radius, radius, radius).setPosition(p);
    joints.setMatrixAt(i, m);
  });
  joints.instanceMatrix.needsUpdate = true;
}

// Side by side along x, each in a slot as wide as it is (at least SPACING), centred on 0.
function layout(): void {
  const list = [...characters.values()];
  const slots = list.map((c) => Math.max(SPACING, c.width + GAP));
  const width = slots.reduce((a, b) => a + b, 0);
  let x = -width / 2;
  list.forEach((c, i) => {
    c.group.position.x = x + slots[i] / 2;
    x += slots[i];
  });
  const distance = Math.max(4.5, width * 1.1);
  camera.position.set(0, 0.9 + distance * 0.3, distance);
  controls.target.set(0, 0.9, 0);
  controls.update();
}

// Scales the character to CHARACTER_HEIGHT and stands it on the grid (its rest pose's bounds).
function fit(c: Character): void {
  c.group.updateMatrixWorld(true);
  const box = new THREE.Box3();
  const bones = c.group.userData.bones as THREE.Bone[] | undefined;
  if (bones) {
    const p = new THREE.Vector3();
    for (const bone of bones) box.expandByPoint(bone.getWorldPosition(p));
  } else {
    box.setFromObject(c.group, true);
  }
  const size = box.getSize(new THREE.Vector3());
  const height = size.y > 1e-6 ? size.y : Math.max(size.x, size.z, 1e-6);
  const s = CHARACTER_HEIGHT / height;
  c.width = size.x * s;
  const inner = c.group.children[0];
  inner.scale.setScalar(s);
  inner.position.set(-((box.min.x + box.max.x) / 2) * s, -box.min.y * s, -((box.min.z + box.max.z) / 2) * s);
}

function makePanel(sub: Subscription, color: number): HTMLElement {
  const template = $<HTMLTemplateElement>("#character-template");
  const panel = (template.content.firstElementChild as HTMLElement).cloneNode(true) as HTMLElement;
  panel.style.setProperty("--swatch", `#${color.toString(16).padStart(6, "0")}`);
  panel.querySelector(".name")!.textContent = sub.clip;
  panel.dataset.subscription = String(sub.id);
  const seek = panel.querySelector<HTMLInputElement>(".seek")!;
  seek.min = String(sub.startTime);
  seek.max = String(sub.startTime + sub.duration);
  return panel;
}

function wireControls(c: Character): void {
  const panel = c.panel;
  const play = panel.querySelector<HTMLButtonElement>(".play")!;
  const speed = panel.querySelector<HTMLInputElement>(".speed")!;
  const seek = panel.querySelector<HTMLInputElement>(".seek")!;
  const change = async (what: Parameters<Client["changePlayback"]>[1]) => {
    if (!client) return;
    try {
      const state = await client.changePlayback(c.sub.id, what);
      c.paused = state.paused;
      c.rate = state.rate;
      c.changedAtTick = Number(state.tick);
      play.textContent = c.paused ? "Play" : "Pause";
    } catch (error) {
      say(`${c.sub.clip}: ${(error as Error).message}`, true);
    }
  };
  play.addEventListener("click", () => change({ paused: !c.paused }));
  speed.addEventListener("change", () => {
    const rate = Number(speed.value);
    if (Number.isFinite(rate)) change({ rate });
  });
  seek.addEventListener("pointerdown", () => (c.seeking = true));
  seek.addEventListener("pointerup", () => (c.seeking = false));
  // Dragging fires many inputs: one seek in flight at a time, then the latest value.
  let seekInFlight = false, seekPending: number | null = null;
  const seekTo = async (time: number) => {
    if (seekInFlight) {
      seekPending = time;
      return;
    }
    seekInFlight = true;
    await change({ seekTime: time });
    seekInFlight = false;
    if (seekPending !== null) {
      const next = seekPending;
      seekPending = null;
      await seekTo(next);
    }
  };
  seek.addEventListener("input", () => seekTo(Number(seek.value)));
  panel.querySelector(".remove")!.addEventListener("click", () => removeCharacter(c.sub.id));
}

async function addCharacter(clip: string): Promise<number> {
  if (!client) throw new Error("not connected");
  const sub = await client.subscribe({ clip, encoding });
  const color = PALETTE[characters.size % PALETTE.length];
  const model = (await skinnedModel(sub)) ?? skeletonModel(sub, color);
  const group = new THREE.Group();
  group.add(model.root);
  for (const overlay of (model.root.userData.overlay ?? []) as THREE.Object3D[]) scene.add(overlay);
  if (model.root.userData.bones) {
    group.userData.bones = model.root.userData.bones;
    group.userData.overlay = model.root.userData.overlay;
  }
  scene.add(group);
  const nodes = sub.joints.map((j) => model.byName.get(sub.jointNames[j]) ?? null);
  const c: Character = {
    sub, group, byName: model.byName, nodes, skinned: !model.root.userData.bones, latest: null, applied: null,
    arrivals: [], latencies: [], dropped: 0, lastSequence: null, paused: sub.paused,
    rate: sub.rate, changedAtTick: 0, seeking: false, panel: makePanel(sub, color), width: 0,
  };
  const missing = sub.joints.filter((_, k) => !nodes[k]).length;
  if (missing) console.warn(`inbetween viewer: ${missing} joints of ${clip} have no node of that name`);
  panels.appendChild(c.panel);
  wireControls(c);
  characters.set(sub.id, c);
  fit(c);
  layout();
  return sub.id;
}

async function removeCharacter(id: number): Promise<void> {
  const c = characters.get(id);
  if (!c) return;
  characters.delete(id);
  scene.remove(c.group);
  for (const overlay of (c.group.userData.overlay ?? []) as THREE.Object3D[]) scene.remove(overlay);
  c.panel.remove();
  layout();
  await client?.unsubscribe(id).catch(() => undefined);
}

function onFrame(frame: Frame): void {
  const c = characters.get(frame.subscriptionId);
  if (!c) return;
  if (frame.subscription !== c.sub) {
    // A reload: the new skeleton's joints, matched again by name.
    c.sub = frame.subscription;
    c.nodes = c.sub.joints.map((j) => c.byName.get(c.sub.jointNames[j]) ?? null);
    c.lastSequence = null;
  }
  if (c.lastSequence !== null && frame.sequence > c.lastSequence + 1n) {
    c.dropped += Number(frame.sequence - c.lastSequence - 1n);
  }
  c.lastSequence = frame.sequence;
  c.arrivals.push(frame.receivedMs);
  const latency = client?.latencyMs(frame);
  if (latency !== null && latency !== undefined) c.latencies.push(latency);
  c.latest = frame;
}

function apply(c: Character, frame: Frame): void {
  frame.joints.forEach((joint, k) => {
    const node = c.nodes[k];
    if (!node) return;
    node.position.fromArray(joint.translation);
    node.quaternion.fromArray(joint.rotation);
    node.scale.fromArray(joint.scale);
  });
  c.applied = { clip: c.sub.clip, sequence: Number(frame.sequence), tick: Number(frame.tick),
                clip_time: frame.clipTime };
}

function updateReadouts(now: number): void {
  for (const c of characters.values()) {
    while (c.arrivals.length && c.arrivals[0] < now - 1000) {
      c.arrivals.shift();
      c.latencies.shift();
    }
    const text = (selector: string, value: string) => {
      c.panel.querySelector(selector)!.textContent = value;
    };
    text(".fps", `${c.arrivals.length} fps`);
    const mean = c.latencies.length ? c.latencies.reduce((a, b) => a + b, 0) / c.latencies.length : null;
    text(".latency", mean === null ? "latency –" : `latency ${mean.toFixed(1)} ms`);
    text(".dropped", `${c.dropped} dropped`);
    if (c.applied) {
      text(".time", `${c.applied.clip_time.toFixed(3)} s`);
      const seek = c.panel.querySelector<HTMLInputElement>(".seek")!;
      if (!c.seeking) seek.value = String(c.applied.clip_time);
    }
  }
}

let lastReadout = 0;
function render(now: number): void {
  for (const c of characters.values()) {
    if (c.latest) {
      apply(c, c.latest);
      c.latest = null;
      updateJointMarkers(c);
    }
  }
  if (now - lastReadout > 250) {
    updateReadouts(performance.now());
    lastReadout = now;
  }
  controls.update();
  renderer.render(scene, camera);
  requestAnimationFrame(render);
}
requestAnimationFrame(render);

// ---------------------------------------------------------------------------------------------
// The test hook

interface AppliedJoint {
  name: string;
  translation: number[];
  rotation: number[];
  scale: number[];
}

function state() {
  return [...characters.values()].map((c) => ({
    subscription: c.sub.id,
    clip: c.sub.clip,
    skinned: c.skinned,
    frame_joints: c.sub.joints.length,
    sequence: c.applied?.sequence ?? null,
    tick: c.applied?.tick ?? null,
    // The playback's last change: frames from this tick on show it.
    playback: { paused: c.paused, rate: c.rate, tick: c.changedAtTick },
    clip_time: c.applied?.clip_time ?? null,
    dropped: c.dropped,
    joints: c.applied
        ? c.sub.joints.flatMap((j, k): AppliedJoint[] => {
            const node = c.nodes[k];
            if (!node) return [];
            return [{ name: c.sub.jointNames[j], translation: node.position.toArray(),
                      rotation: node.quaternion.toArray(), scale: node.scale.toArray() }];
          })
        : [],
  }));
}

let clipNames: string[] = [];

function showClips(clips: { name: string; duration: number; jointCount: number }[]): void {
  clipNames = clips.map((c) => c.name);
  const chosen = clipSelect.value;
  clipSelect.replaceChildren(...clips.map((c) => {
    const option = document.createElement("option");
    option.value = c.name;
    option.textContent = `${c.name} (${c.duration.toFixed(2)} s, ${c.jointCount} joints)`;
    return option;
  }));
  if (clipNames.includes(chosen)) clipSelect.value = chosen;
  clipSelect.disabled = addButton.disabled = clips.length === 0;
}

// Connects, lists the clips and estimates the clock offset (a few round trips). A connection
// that is lost later is tried again (lost()).
async function connect(): Promise<void> {
  const next = await Client.connect(wsUrl, { clientName: "inbetween-viewer" });
  next.onFrame = onFrame;
  next.onError = (error) => {
    if (next.isOpen) say(error.message, true);  // a non-fatal error, one subscription's say
    else if (client === next) lost(error);
  };
  try {
    showClips(await next.listClips());
    for (let i = 0; i < 3; ++i) await next.ping();
  } catch (error) {
    next.close();
    throw error;
  }
  client = next;
  say(`${wsUrl}: ${clipNames.length} clips, ${next.welcome.tickHz} Hz`);
}

// Tries again every two seconds; then each character subscribes anew, at its last frame's clip
// time with its playback (a restarted server's ids are new ones).
function lost(error: Error): void {
  client = null;
  addButton.disabled = true;
  say(`${error.message}; reconnecting…`, true);
  const retry = async () => {
    try {
      await connect();
    } catch (again) {
      say(`${(again as Error).message}; reconnecting…`, true);
      setTimeout(retry, 2000);
      return;
    }
    const old = [...characters.values()];
    characters.clear();
    for (const c of old) {
      try {
        const sub = await client!.subscribe({ clip: c.sub.clip, encoding, rate: c.rate,
                                              paused: c.paused, startTime: c.applied?.clip_time ?? 0 });
        c.sub = sub;
        c.nodes = sub.joints.map((j) => c.byName.get(sub.jointNames[j]) ?? null);
        c.lastSequence = null;
        c.changedAtTick = 0;
        c.panel.dataset.subscription = String(sub.id);
        characters.set(sub.id, c);
      } catch (failed) {
        say(`${c.sub.clip}: ${(failed as Error).message}`, true);
        scene.remove(c.group);
        for (const overlay of (c.group.userData.overlay ?? []) as THREE.Object3D[]) scene.remove(overlay);
        c.panel.remove();
      }
    }
    layout();
  };
  setTimeout(retry, 1000);
}

async function connectUntilConnected(): Promise<void> {
  for (;;) {
    try {
      return await connect();
    } catch (error) {
      say(`${(error as Error).message}; trying again…`, true);
      await new Promise((resolve) => setTimeout(resolve, 2000));
    }
  }
}

const ready = (async () => {
  await connectUntilConnected();
  // The clock offset kept fresh: a round trip every two seconds.
  setInterval(() => client?.isOpen && client.ping().catch(() => undefined), 2000);
  for (const clip of (params.get("clips") ?? "").split(",").filter(Boolean)) await addCharacter(clip);
})();

addButton.addEventListener("click", () => {
  addCharacter(clipSelect.value).catch((error) => say(`${clipSelect.value}: ${error.message}`, true));
});

declare global {
  interface Window {
    inbetweenViewer: unknown;
  }
}
window.inbetweenViewer = {
  ready,
  clips: () => clipNames,
  addCharacter,
  removeCharacter,
  state,
  clock: () => client?.clock ?? null,
};
