"""Tests of the Python client (clients/python) against the real server over a real socket.

The server is the real `inbetween serve`, started on a free loopback port and serving the demo
rig exported to glTF; expected poses come from `inbetween sample` on that same file, an
independent path (glTF import + the reference evaluator) from the server's batch evaluator.
"""

import json
import os
import subprocess
import sys
import tempfile
import time
import unittest

from inbetween_client import Client, InbetweenError, ServerError, parse_server

INBETWEEN = os.environ["INBETWEEN_BIN"]


def run(*args):
    return subprocess.run([INBETWEEN, *args], check=True, capture_output=True, text=True,
                          timeout=60).stdout


class ServerFixture:
    def __init__(self, library):
        self.process = subprocess.Popen(
            [INBETWEEN, "serve", "--listen", "127.0.0.1:0", "--library", library,
             "--log-level", "warn"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.process.stdout.readline()  # "inbetween serve: listening on HOST:PORT (…)"
        if "listening on" not in line:
            self.process.kill()
            raise RuntimeError(f"server did not start: {line!r} {self.process.stderr.read()}")
        self.address = line.split("listening on ")[1].split()[0]

    def stop(self):
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
        self.process.stdout.close()
        self.process.stderr.close()


class PythonClientTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.glb = run("demo", "--out", cls.tmp.name).strip()
        cls.server = ServerFixture(cls.glb)

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()
        cls.tmp.cleanup()

    def test_list_matches_the_cpp_client_byte_for_byte(self):
        cpp = run("client", "list", "--server", self.server.address)
        python = subprocess.run(
            [sys.executable, "-m", "inbetween_client", "list", "--server", self.server.address],
            check=True, capture_output=True, text=True, timeout=60).stdout
        self.assertEqual(python, cpp)
        names = [line.split("\t")[0] for line in python.splitlines()]
        self.assertEqual(names, ["DemoRig/idle", "DemoRig/walk", "DemoRig/wave"])

    def test_watch_json_matches_the_cpp_client(self):
        # A new subscription's first frames show clip times 0, 1/60, … whoever asks, so the two
        # clients must print the same lines.
        args = ["watch", "DemoRig/walk", "--server", self.server.address, "--count", "2",
                "--json"]
        cpp = run("client", *args)
        python = subprocess.run([sys.executable, "-m", "inbetween_client", *args], check=True,
                                capture_output=True, text=True, timeout=60).stdout
        self.assertEqual(python, cpp)
        self.assertEqual(len(python.splitlines()), 2)

    def test_frames_equal_the_reference_sampled_from_the_file(self):
        with Client(self.server.address) as client:
            self.assertEqual(client.welcome["protocol_major"], 1)
            sub = client.subscribe("DemoRig/walk")
            self.assertEqual(len(sub.joint_names), 58)
            frames = list(client.frames(count=5))
        self.assertEqual([f.sequence for f in frames], list(range(5)))
        times = ",".join(repr(f.clip_time) for f in frames)
        expected = json.loads(run("sample", self.glb, "--animation", "walk",
                                  f"--times={times}", "--loop", "loop"))
        for frame, sample in zip(frames, expected["samples"]):
            self.assertEqual(len(frame.joints), 58)
            for channel in sample["channels"]:
                joint = frame.joints[channel["node"]]
                self.assertEqual(joint.name, channel["name"])
                got = getattr(joint, channel["path"])
                want = channel["value"]
                if channel["path"] == "rotation":  # q and -q are the same rotation
                    dot = sum(a * b for a, b in zip(got, want))
                    if dot < 0:
                        want = [-v for v in want]
                for g, w in zip(got, want):
                    self.assertAlmostEqual(g, w, delta=5e-5, msg=f"{channel['name']} "
                                           f"{channel['path']} at {frame.clip_time}")

    def test_unknown_clip_is_an_error_and_the_connection_stays_usable(self):
        with Client(self.server.address) as client:
            with self.assertRaises(ServerError) as caught:
                client.subscribe("DemoRig/nope")
            self.assertEqual(caught.exception.code_name, "UnknownClip")
            self.assertIn("DemoRig/nope", caught.exception.message)
            self.assertFalse(caught.exception.fatal)
            self.assertGreater(len(client.list_clips()), 0)
            self.assertGreater(client.ping(), 0)

    def test_unknown_joint_and_bad_rate_are_errors(self):
        with Client(self.server.address) as client:
            with self.assertRaises(ServerError) as caught:
                client.subscribe("DemoRig/walk", joints=["Hips", "NoSuchJoint"])
            self.assertEqual(caught.exception.code_name, "UnknownJoint")
            with self.assertRaises(ServerError) as caught:
                client.subscribe("DemoRig/walk", rate=float("nan"))
            self.assertEqual(caught.exception.code_name, "BadRate")

    def test_joint_subset_and_unsubscribe(self):
        with Client(self.server.address) as client:
            sub = client.subscribe("DemoRig/walk", joints=["LeftFoot", "Hips"])
            self.assertEqual([sub.joint_names[j] for j in sub.joints], ["LeftFoot", "Hips"])
            frame = next(client.frames())
            self.assertEqual([j.name for j in frame.joints], ["LeftFoot", "Hips"])
            client.unsubscribe(sub.id)
            with self.assertRaises(ServerError) as caught:
                client.unsubscribe(sub.id)
            self.assertEqual(caught.exception.code_name, "UnknownSubscription")

    def test_connection_errors_are_clear(self):
        with self.assertRaises(InbetweenError) as caught:
            parse_server("localhost:notaport")
        self.assertIn("notaport", str(caught.exception))
        # A port nothing listens on: bind one, close it, connect to it.
        import socket
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.close()
        with self.assertRaises(InbetweenError) as caught:
            Client(f"127.0.0.1:{port}", timeout_s=2)
        self.assertIn("cannot connect", str(caught.exception))


if __name__ == "__main__":
    unittest.main()
