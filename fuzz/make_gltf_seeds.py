#!/usr/bin/python3
# Writes the hand-made glTF seeds of fuzz/corpus/gltf (every path, interpolation, sparse and
# normalized accessors, byteStride, morph weights, a GLB): fuzz/make_gltf_seeds.py fuzz/corpus/gltf
import base64, json, os, struct, sys
out = sys.argv[1]
os.makedirs(out, exist_ok=True)

class Doc:
    def __init__(self):
        self.bin = bytearray(); self.views = []; self.accessors = []
    def view(self, data, stride=None):
        while len(self.bin) % 4: self.bin.append(0)
        v = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if stride: v["byteStride"] = stride
        self.bin += data; self.views.append(v); return len(self.views) - 1
    def floats(self, values, type_, comps):
        v = self.view(struct.pack("<%df" % len(values), *values))
        self.accessors.append({"bufferView": v, "componentType": 5126, "count": len(values) // comps, "type": type_})
        return len(self.accessors) - 1
    def ints(self, values, fmt, ctype, type_, comps, normalized=True):
        v = self.view(struct.pack("<%d%s" % (len(values), fmt), *values))
        self.accessors.append({"bufferView": v, "componentType": ctype, "normalized": normalized, "count": len(values) // comps, "type": type_})
        return len(self.accessors) - 1
    def json(self, extra, glb=False):
        d = {"asset": {"version": "2.0"}, "bufferViews": self.views, "accessors": self.accessors}
        d.update(extra)
        if glb:
            d["buffers"] = [{"byteLength": len(self.bin)}]
        else:
            d["buffers"] = [{"byteLength": len(self.bin), "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(self.bin)).decode()}]
        return d
    def glb(self, extra):
        text = json.dumps(self.json(extra, glb=True), separators=(",", ":")).encode()
        while len(text) % 4: text += b" "
        b = bytes(self.bin) + b"\0" * ((4 - len(self.bin) % 4) % 4)
        total = 12 + 8 + len(text) + 8 + len(b)
        return struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(b), 0x004E4942) + b

def write(name, data):
    if isinstance(data, dict): data = json.dumps(data, separators=(",", ":")).encode()
    open(os.path.join(out, name), "wb").write(data)

# 1. One node, LINEAR translation.
d = Doc(); t = d.floats([0, 0.5, 1], "SCALAR", 1); v = d.floats([0,0,0, 1,2,3, 0,0,1], "VEC3", 3)
extra = {"nodes": [{"name": "root"}], "animations": [{"name": "move", "samplers": [{"input": t, "output": v}],
          "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]}]}
write("translation.gltf", d.json(extra)); write("translation.glb", d.glb(extra))

# 2. Hierarchy: STEP rotation, CUBICSPLINE scale, a matrix node, an unsupported pointer channel.
d = Doc(); t = d.floats([0, 1], "SCALAR", 1)
r = d.floats([0,0,0,1, 0,0.7071068,0,0.7071068], "VEC4", 4)
s = d.floats([0,0,0, 1,1,1, 0,0,0,  0,0,0, 2,2,2, 0,0,0], "VEC3", 3)
extra = {"nodes": [{"name": "hips", "children": [1, 2]}, {"name": "spine", "rotation": [0, 0, 0.3826834, 0.9238795]},
                   {"matrix": [2,0,0,0, 0,2,0,0, 0,0,2,0, 1,2,3,1]}],
         "animations": [{"samplers": [{"input": t, "output": r, "interpolation": "STEP"},
                                      {"input": t, "output": s, "interpolation": "CUBICSPLINE"}],
                         "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}},
                                      {"sampler": 1, "target": {"node": 2, "path": "scale"}},
                                      {"sampler": 0, "target": {"path": "pointer", "extensions": {"KHR_animation_pointer": {"pointer": "/nodes/0/rotation"}}}}]}]}
write("hierarchy.gltf", d.json(extra))

# 3. Morph weights on a mesh with two targets, normalized UNSIGNED_BYTE weights.
d = Doc(); t = d.floats([0, 0.25, 0.5], "SCALAR", 1); w = d.ints([0, 255, 128, 64, 255, 0], "B", 5121, "SCALAR", 1)
extra = {"meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "targets": [{}, {}]}], "weights": [0, 0]}],
         "nodes": [{"name": "face", "mesh": 0}],
         "animations": [{"name": "blink", "samplers": [{"input": t, "output": w}],
                         "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}]}
write("weights.gltf", d.json(extra))

# 4. A sparse accessor over a zero-filled one; normalized SHORT rotations.
d = Doc(); t = d.floats([0, 1, 2, 3], "SCALAR", 1)
idx = d.view(struct.pack("<2H", 1, 3)); vals = d.view(struct.pack("<6f", 1, 1, 1, 2, 2, 2))
d.accessors.append({"componentType": 5126, "count": 4, "type": "VEC3",
                    "sparse": {"count": 2, "indices": {"bufferView": idx, "componentType": 5123}, "values": {"bufferView": vals}}})
sp = len(d.accessors) - 1
q = d.ints([0,0,0,32767, 0,0,0,32767, 0,32767,0,0, 0,0,0,32767], "h", 5122, "VEC4", 4)
extra = {"nodes": [{"name": "a"}], "animations": [{"samplers": [{"input": t, "output": sp}, {"input": t, "output": q}],
          "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}, {"sampler": 1, "target": {"node": 0, "path": "rotation"}}]}]}
write("sparse.gltf", d.json(extra))

# 5. Interleaved bufferView with byteStride.
d = Doc(); t = d.floats([0, 1], "SCALAR", 1)
vi = d.view(struct.pack("<8f", 0,0,0,9, 1,1,1,9), stride=16)
d.accessors.append({"bufferView": vi, "componentType": 5126, "count": 2, "type": "VEC3"})
extra = {"nodes": [{}], "animations": [{"samplers": [{"input": t, "output": len(d.accessors) - 1}],
          "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]}]}
write("stride.gltf", d.json(extra))
