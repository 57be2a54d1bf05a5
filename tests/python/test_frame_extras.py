"""The Python client's root motion and events (protocol 1.5) against the real `inbetween serve`.

Root motion is checked against `inbetween sample --root-motion` at the frames' playback times on
the same glTF file (glTF import and the reference evaluator: an independent path from the
server's batch pass); events come from a FILE-STEM.events.json sidecar beside the file and are
counted independently: each instant e + k·D between the first and the last frame, once.
"""

import json
import math
import os
import tempfile
import unittest

from inbetween_client import Client, ServerError

from test_client import ServerFixture, run

TOLERANCE = 1e-5
STEPS = {"step_left": 0.25, "step_right": 0.75}


class FrameExtrasTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.glb = run("demo", "--out", cls.tmp.name).strip()
        stem = os.path.splitext(os.path.basename(cls.glb))[0]
        with open(os.path.join(cls.tmp.name, stem + ".events.json"), "w") as f:
            json.dump({"walk": [{"time": t, "name": n} for n, t in STEPS.items()]}, f)
        cls.clip = stem + "/walk"
        cls.server = ServerFixture(cls.glb)

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()
        cls.tmp.cleanup()

    def test_root_motion_equals_sample_root_motion_and_the_root_plays_in_place(self):
        with Client(self.server.address) as client:
            hz = client.welcome["tick_hz"]
            sub = client.subscribe(self.clip, rate=1.0, loop="loop", root_motion="")
            self.assertGreaterEqual(sub.root_motion_joint, 0)
            frames = list(client.frames(count=40))
        self.assertEqual([f.sequence for f in frames], list(range(40)), "no frame dropped")
        times = [(f.tick - sub.tick) / hz for f in frames]
        samples = json.loads(run("sample", self.glb, "--animation", "walk", "--loop", "loop",
                                 "--root-motion",
                                 "--times=" + ",".join(repr(t) for t in times)))["samples"]
        root_name = sub.joint_names[sub.root_motion_joint]
        total_x = total_z = 0.0
        for frame, sample in zip(frames, samples):
            want = sample["root_motion"]
            self.assertEqual(want["joint"], root_name)
            got = frame.root_motion
            self.assertIsNotNone(got)
            for g, w in zip(got.translation, want["translation"]):
                self.assertAlmostEqual(g, w, delta=TOLERANCE)
            self.assertAlmostEqual(got.yaw, want["yaw"], delta=TOLERANCE)
            # The totals are the deltas summed, each turned into the facing so far.
            c, s = math.cos(got.heading - got.yaw), math.sin(got.heading - got.yaw)
            total_x += c * got.translation[0] + s * got.translation[2]
            total_z += -s * got.translation[0] + c * got.translation[2]
            self.assertAlmostEqual(got.position_x, total_x, delta=1e-4)
            self.assertAlmostEqual(got.position_z, total_z, delta=1e-4)
            # The root's channels print in place, as the frame carries them.
            for channel in sample["channels"]:
                if channel["name"] != root_name:
                    continue
                joint = frame.joints[channel["node"]]
                value = getattr(joint, channel["path"])
                want_value = channel["value"]
                if channel["path"] == "rotation" and sum(a * b for a, b in zip(value, want_value)) < 0:
                    want_value = [-v for v in want_value]
                for g, w in zip(value, want_value):
                    self.assertAlmostEqual(g, w, delta=TOLERANCE)

    def test_events_arrive_once_each_in_the_frame_that_crossed_them(self):
        with Client(self.server.address) as client:
            hz = client.welcome["tick_hz"]
            sub = client.subscribe(self.clip, rate=1.5, loop="loop")
            self.assertEqual(sub.root_motion_joint, -1)
            frames = list(client.frames(count=150))
        self.assertEqual([f.sequence for f in frames], list(range(150)), "no frame dropped")
        self.assertEqual(frames[0].events, [], "the first frame crosses nothing")
        first = 1.5 * (frames[0].tick - sub.tick) / hz
        last = 1.5 * (frames[-1].tick - sub.tick) / hz
        expected = sorted((t + k * sub.duration, name) for name, t in STEPS.items()
                          for k in range(-2, 10) if first < t + k * sub.duration <= last)
        got = []
        before = None
        for frame in frames:
            self.assertIsNone(frame.root_motion)
            now = 1.5 * (frame.tick - sub.tick) / hz
            for event in frame.events:
                self.assertAlmostEqual(event.time, STEPS[event.name], delta=1e-6)
                self.assertEqual(event.layer, 0)
                # Crossed in this frame's interval: an instant of it in (previous frame, this].
                self.assertTrue(any(before < STEPS[event.name] + k * sub.duration <= now
                                    for k in range(-2, 10)), f"{event.name} at {now}")
                got.append(event.name)
            before = now
        self.assertEqual(got, [name for _, name in expected])
        self.assertGreater(len(got), 4)

    def test_an_unknown_motion_root_is_an_error_and_the_connection_stays_usable(self):
        with Client(self.server.address) as client:
            with self.assertRaises(ServerError) as caught:
                client.subscribe(self.clip, root_motion="Tail")
            self.assertIn("'Tail'", str(caught.exception))
            self.assertIsNotNone(client.subscribe(self.clip, root_motion="Hips"))


if __name__ == "__main__":
    unittest.main()
