// How `node cli.mjs watch` prints a frame: tools/frame_json.h's formats, line for line, so its
// output diffs against `inbetween client watch`'s.
//
// JSON (--json): {"clip", "sequence", "clip_time", "joints": [{"name", "translation",
// "rotation", "scale"} or {"name", "matrix"}], "tick", "time_ns", "floats": {NAME: VALUE}}.
// Text: CLIP  seq N  tick N  clip T s  J joints  JOINT t(…) r(…)  floats NAME=V …, showing the
// joint that moved most since the previous line (every joint of a --joints subset).
import type { Frame, JointPose, ModelJoint } from "./client";
import { fixed3, jsonDouble, jsonFloat, jsonString } from "./format";

const floats = (values: number[]) => `[${values.map(jsonFloat).join(",")}]`;

export function frameJsonLine(frame: Frame): string {
  const sub = frame.subscription;
  const joints = frame.model.length
      ? frame.model.map((m) => `{"name":${jsonString(m.name)},"matrix":[${m.matrix.map(floats).join(",")}]}`)
      : frame.joints.map((j) => `{"name":${jsonString(j.name)},"translation":${floats(j.translation)},` +
                                `"rotation":${floats(j.rotation)},"scale":${floats(j.scale)}}`);
  const named: string[] = [];
  const seen = new Map<string, number>();
  for (let k = 0; k < frame.floats.length && k < sub.floatNames.length; ++k) {
    // An object keeps the first position of a repeated key and the last value, as
    // nlohmann::ordered_json's operator[] does.
    const key = sub.floatNames[k];
    const entry = `${jsonString(key)}:${jsonFloat(frame.floats[k])}`;
    const at = seen.get(key);
    if (at === undefined) {
      seen.set(key, named.length);
      named.push(entry);
    } else {
      named[at] = entry;
    }
  }
  return `{"clip":${jsonString(sub.clip)},"sequence":${frame.sequence},` +
         `"clip_time":${jsonDouble(frame.clipTime)},"joints":[${joints.join(",")}],` +
         `"tick":${frame.tick},"time_ns":${frame.timeNs},"floats":{${named.join(",")}}}`;
}

const f = Math.fround;

function length3(a: number[], b: number[]): number {
  const d = [f(a[0] - b[0]), f(a[1] - b[1]), f(a[2] - b[2])];
  return f(Math.sqrt(f(f(f(d[0] * d[0]) + f(d[1] * d[1])) + f(d[2] * d[2]))));
}

// frame_json.h's rough figure of how far a joint moved, in float32 as glm computes it.
function localChange(a: JointPose, b: JointPose): number {
  const q = a.rotation, r = b.rotation;
  const dot = f(Math.min(1, Math.abs(f(f(f(f(q[0] * r[0]) + f(q[1] * r[1])) + f(q[2] * r[2])) + f(q[3] * r[3])))));
  return f(f(f(2 * f(Math.acos(dot))) + length3(a.translation, b.translation)) +
           length3(a.scale, b.scale));
}

function modelChange(a: ModelJoint, b: ModelJoint): number {
  let change = 0;
  for (let c = 0; c < 4; ++c) change = f(change + length3(a.matrix[c], b.matrix[c]));
  return change;
}

function mostChanged<T>(now: T[], before: T[], change: (a: T, b: T) => number): number {
  if (before.length !== now.length) return 0;
  let best = 0, most = -1;
  now.forEach((value, k) => {
    const c = change(value, before[k]);
    if (c > most) {
      most = c;
      best = k;
    }
  });
  return best;
}

export class FramePrinter {
  private previousLocal: JointPose[] = [];
  private previousModel: ModelJoint[] = [];

  constructor(private readonly json: boolean) {}

  line(frame: Frame): string {
    if (this.json) return frameJsonLine(frame);
    const sub = frame.subscription;
    const carried = frame.model.length ? frame.model.length : frame.joints.length;
    let text = `${sub.clip}  seq ${frame.sequence}  tick ${frame.tick}  clip ` +
               `${fixed3(frame.clipTime)} s  ${sub.joints.length} joints`;
    const subset = sub.joints.length < sub.jointNames.length;
    let first = 0, last = 0;
    if (frame.joints.length) {
      first = subset ? 0 : mostChanged(frame.joints, this.previousLocal, localChange);
      last = subset ? frame.joints.length : first + 1;
    } else if (frame.model.length) {
      first = subset ? 0 : mostChanged(frame.model, this.previousModel, modelChange);
      last = subset ? frame.model.length : first + 1;
    }
    for (let k = first; k < last && k < carried; ++k) {
      if (frame.joints.length) {
        const t = frame.joints[k];
        text += `  ${t.name} t(${t.translation.map(fixed3).join(", ")}) ` +
                `r(${t.rotation.map(fixed3).join(", ")})`;
      } else {
        const m = frame.model[k];
        text += `  ${m.name} p(${m.matrix[3].map(fixed3).join(", ")})`;
      }
    }
    if (frame.floats.length) {
      text += "  floats";
      for (let k = 0; k < frame.floats.length && k < sub.floatNames.length; ++k) {
        text += ` ${sub.floatNames[k]}=${fixed3(frame.floats[k])}`;
      }
    }
    this.previousLocal = frame.joints;
    this.previousModel = frame.model;
    return text;
  }
}
