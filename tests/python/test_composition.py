"""The Python client's compositions (protocol 1.4) against the real `inbetween serve`.

Expected poses come from `inbetween sample --composition` on the same glTF file: glTF import, the
reference evaluator and the scalar reference blend, an independent path from the server's batch
sampler and BlendJob.
"""

import json
import os
import tempfile
import unittest

from inbetween_client import Client, InbetweenError, ServerError

from test_client import ServerFixture, run

TOLERANCE = 1e-5


def sample_composition(glb, layers, times):
    """`inbetween sample --composition` of layers (server clip names turned into the file's)."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        file_layers = []
        for layer in layers:
            entry = {("animation" if k == "clip" else k): v for k, v in layer.items()}
            entry["animation"] = entry["animation"].split("/", 1)[1]
            file_layers.append(entry)
        json.dump({"layers": file_layers}, f)
    try:
        return json.loads(run("sample", glb, "--composition", f.name, "--loop", "loop",
                              "--times=" + ",".join(repr(t) for t in times)))["samples"]
    finally:
        os.unlink(f.name)


class CompositionTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.glb = run("demo", "--out", cls.tmp.name).strip()
        cls.server = ServerFixture(cls.glb)

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()
        cls.tmp.cleanup()

    def assert_frames_equal_sample(self, frames, layers):
        samples = sample_composition(self.glb, layers, [f.clip_time for f in frames])
        self.assertEqual(len(samples), len(frames))
        for frame, sample in zip(frames, samples):
            self.assertGreater(len(sample["channels"]), 10)
            for channel in sample["channels"]:
                joint = frame.joints[channel["node"]]
                self.assertEqual(joint.name, channel["name"])
                got = getattr(joint, channel["path"])
                want = channel["value"]
                if channel["path"] == "rotation" and sum(a * b for a, b in zip(got, want)) < 0:
                    want = [-v for v in want]  # q and -q are one rotation
                for g, w in zip(got, want):
                    self.assertAlmostEqual(g, w, delta=TOLERANCE,
                                           msg=f"{channel['name']} {channel['path']} at "
                                               f"{frame.clip_time}")

    def test_frames_of_a_composition_equal_sample_composition(self):
        layers = [{"clip": "DemoRig/walk", "weight": 0.7},
                  {"clip": "DemoRig/wave", "weight": 0.3, "time_offset": 0.1, "rate": 1.5},
                  {"clip": "DemoRig/idle", "mode": "additive", "weight": 0.5,
                   "mask": {"root": "Chest"}},
                  {"clip": "DemoRig/wave", "weight": 0.5,
                   "mask": {"joints": {"Head": 1.0, "Neck": 0.25}}}]
        with Client(self.server.address) as client:
            sub = client.subscribe(composition=layers, rate=0.75, start_time=0.2)
            self.assertEqual(sub.clip, "DemoRig/walk")
            self.assertEqual([l["clip"] for l in sub.composition],
                             [l["clip"] for l in layers])
            self.assertEqual(sub.composition[2]["mode"], "additive")
            self.assertEqual(sub.composition[2]["mask"], {"root": "Chest"})
            self.assertEqual(sub.float_names, [])
            frames = list(client.frames(count=10))
        self.assertAlmostEqual(frames[0].clip_time, 0.2, delta=1e-9)
        self.assert_frames_equal_sample(frames, layers)

    def test_change_composition_weight_and_crossfade(self):
        with Client(self.server.address) as client:
            sub = client.subscribe(composition=[{"clip": "DemoRig/walk"},
                                                {"clip": "DemoRig/wave", "weight": 0.0}])
            client.next_frame()
            state = client.change_composition(sub.id, set_weight=(1, 0.25))
            self.assertEqual(state.layers[1]["weight"], 0.25)
            frames = [f for f in client.frames(count=20) if f.tick >= state.tick][:5]
            self.assertEqual(len(frames), 5)
            self.assert_frames_equal_sample(
                frames, [{"clip": "DemoRig/walk"}, {"clip": "DemoRig/wave", "weight": 0.25}])

            # A crossfade to idle over 0.2 s: both override layers fade out from their weight.
            fade = client.change_composition(sub.id, crossfade_to={"clip": "DemoRig/idle"},
                                             duration=0.2, curve="smoothstep")
            self.assertEqual([l["clip"] for l in fade.layers],
                             ["DemoRig/walk", "DemoRig/wave", "DemoRig/idle"])
            t0 = fade.time
            self.assertEqual(fade.layers[2]["fade"],
                             {"start": t0, "duration": 0.2, "from": 0.0, "to": 1.0,
                              "curve": "smoothstep"})
            self.assertEqual(fade.layers[0]["fade"]["from"], 1.0)
            self.assertEqual(fade.layers[1]["fade"]["to"], 0.0)
            # 30 frames from the change on (a slow reader, under a sanitizer, may still have a
            # backlog of earlier ones to read first).
            frames = []
            for f in client.frames(count=400):
                if f.tick >= fade.tick:
                    frames.append(f)
                if len(frames) == 30:
                    break
            self.assertEqual(len(frames), 30)
            self.assertGreater(frames[-1].clip_time, t0 + 0.2)
            self.assert_frames_equal_sample(frames, fade.layers)

    def test_malformed_compositions_are_errors_and_the_connection_stays_usable(self):
        with Client(self.server.address) as client:
            with self.assertRaises(ServerError) as raised:
                client.subscribe(composition=[{"clip": "DemoRig/walk"},
                                              {"clip": "DemoRig/run"}])
            self.assertIn("layer 2: no clip named 'DemoRig/run'", str(raised.exception))
            with self.assertRaises(ServerError) as raised:
                client.subscribe(composition=[{"clip": "DemoRig/walk", "weight": 2.0}])
            self.assertIn("weight 2 is outside [0, 1]", str(raised.exception))
            with self.assertRaises(ServerError) as raised:
                client.subscribe(composition=[{"clip": "DemoRig/walk",
                                               "mask": {"root": "Tail"}}])
            self.assertIn("no joint 'Tail'", str(raised.exception))
            with self.assertRaises(InbetweenError):
                client.subscribe(composition=[{"clip": "DemoRig/walk", "wieght": 0.5}])
            sub = client.subscribe(composition=[{"clip": "DemoRig/walk"}])
            with self.assertRaises(ServerError) as raised:
                client.change_composition(sub.id, remove_layer=0)
            self.assertIn("the last layer cannot be removed", str(raised.exception))
            with self.assertRaises(ServerError) as raised:
                client.change_composition(sub.id, set_weight=(4, 0.5))
            self.assertIn("there is no layer 4", str(raised.exception))
            with self.assertRaises(InbetweenError):
                client.change_composition(sub.id)  # no change named
            self.assertEqual(client.next_frame().subscription_id, sub.id)


if __name__ == "__main__":
    unittest.main()
