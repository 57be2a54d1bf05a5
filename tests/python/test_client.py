"""Tests of the Python client (clients/python) against the real server over a real socket.

The server is the real `inbetween serve`, started on a free loopback port and serving the demo
rig exported to glTF; expected poses come from `inbetween sample` on that same file, an
independent path (glTF import + the reference evaluator) from the server's batch evaluator.
"""

import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
import unittest

from inbetween_client import (Client, InbetweenError, ReconnectingClient, ServerError,
                              parse_server)

INBETWEEN = os.environ["INBETWEEN_BIN"]
PYTHON_CLIENT = [sys.executable, "-m", "inbetween_client"]
CPP_CLIENT = [INBETWEEN, "client"]


def run(*args):
    return subprocess.run([INBETWEEN, *args], check=True, capture_output=True, text=True,
                          timeout=60).stdout


def free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerFixture:
    def __init__(self, library, listen="127.0.0.1:0"):
        self.process = subprocess.Popen(
            [INBETWEEN, "serve", "--listen", listen, "--library", library,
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
        # clients must print the same lines but for the tick and its instant, which depend on
        # when each subscribed: those must be the server's (consecutive ticks, 1/60 s apart).
        for extra in ([], ["--space", "model"], ["--space", "model", "--joints", "LeftFoot,Hips"],
                      ["--joints", "Head"]):
            args = ["watch", "DemoRig/walk", "--server", self.server.address, "--count", "3",
                    "--json", *extra]
            cpp = [json.loads(line) for line in run("client", *args).splitlines()]
            python = [json.loads(line) for line in subprocess.run(
                [*PYTHON_CLIENT, *args], check=True, capture_output=True, text=True,
                timeout=60).stdout.splitlines()]
            self.assertEqual(len(python), 3)
            for frames in (cpp, python):
                ticks = [f.pop("tick") for f in frames]
                instants = [f.pop("time_ns") for f in frames]
                for k in (1, 2):
                    self.assertEqual(ticks[k] - ticks[k - 1], 1, ticks)
                    self.assertAlmostEqual(instants[k] - instants[k - 1], 1e9 / 60, delta=2)
            self.assertEqual(python, cpp, extra)
            # Key order too: the lines are the same text but for those two values.
            self.assertEqual(list(python[0]), list(cpp[0]))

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

    def test_model_space_frames_carry_one_matrix_per_joint(self):
        # Paused at one time, a local and a model subscription show the same pose; the model
        # matrices must equal the local transforms composed down the parents, here in Python.
        with Client(self.server.address) as client:
            local_sub = client.subscribe("DemoRig/walk", start_time=0.4, paused=True)
            model_sub = client.subscribe("DemoRig/walk", start_time=0.4, paused=True,
                                         space="model")
            self.assertEqual(model_sub.space, "model")
            frames = {}
            while len(frames) < 2:
                frame = client.next_frame()
                frames[frame.subscription_id] = frame
        local, model = frames[local_sub.id], frames[model_sub.id]
        self.assertEqual(local.clip_time, model.clip_time)
        self.assertEqual(len(model.model), 58)
        self.assertEqual(model.joints, [])
        self.assertEqual([m.name for m in model.model], [j.name for j in local.joints])
        composed = []
        for k, joint in enumerate(local.joints):
            m = trs_matrix(joint)
            parent = local_sub.parents[local_sub.joints[k]]
            composed.append(m if parent < 0 else matmul(composed[parent], m))
        for want, got in zip(composed, model.model):
            for r in range(4):
                for c in range(4):
                    self.assertAlmostEqual(got.matrix[r][c], want[r][c], delta=1e-4,
                                           msg=f"{got.name} [{r}][{c}]")

    def test_change_playback_pauses_seeks_and_sets_the_rate(self):
        with Client(self.server.address) as client:
            sub = client.subscribe("DemoRig/walk")
            next(client.frames())
            state = client.change_playback(sub.id, paused=True, seek_time=0.25)
            self.assertEqual((state.subscription_id, state.paused), (sub.id, True))
            self.assertAlmostEqual(state.time, 0.25)
            # Frames from the state's tick on stand still at the seek time.
            later = [f for f in client.frames(count=10) if f.tick >= state.tick]
            self.assertGreater(len(later), 3)
            self.assertTrue(all(abs(f.clip_time - 0.25) < 1e-6 for f in later), later)
            state = client.change_playback(sub.id, paused=False, rate=2.0)
            self.assertEqual((state.paused, state.rate), (False, 2.0))
            later = [f for f in client.frames(count=10) if f.tick > state.tick]
            # At rate 2 each 60 Hz tick advances the clip by 2/60 s.
            steps = [b.clip_time - a.clip_time for a, b in zip(later, later[1:])
                     if b.tick == a.tick + 1 and b.clip_time > a.clip_time]
            self.assertTrue(steps)
            for step in steps:
                self.assertAlmostEqual(step, 2 / 60, delta=1e-5)
            with self.assertRaises(ServerError) as caught:
                client.change_playback(sub.id + 1000, paused=True)
            self.assertEqual(caught.exception.code_name, "UnknownSubscription")

    def test_a_server_without_port_is_refused_with_the_cpp_message(self):
        for bad in ["127.0.0.1", "localhost", "127.0.0.1:", ":7450", "host:notaport",
                    "host:0", "host:65536", "host:+80", "::1:7450", "[::1:7450", "[]:7450"]:
            cpp = subprocess.run([*CPP_CLIENT, "list", "--server", bad], capture_output=True,
                                 text=True, timeout=60)
            python = subprocess.run([*PYTHON_CLIENT, "list", "--server", bad],
                                    capture_output=True, text=True, timeout=60)
            self.assertNotEqual(cpp.returncode, 0, bad)
            self.assertNotEqual(python.returncode, 0, bad)
            self.assertEqual(python.stderr.removeprefix("inbetween_client: "),
                             cpp.stderr.removeprefix("inbetween client: "), bad)
            with self.assertRaises(InbetweenError):
                parse_server(bad)
        self.assertEqual(parse_server("[::1]:80"), ("::1", 80))
        self.assertEqual(parse_server("localhost:1"), ("localhost", 1))

    def test_watch_count_zero_means_until_interrupted_as_in_cpp(self):
        for command in (CPP_CLIENT, PYTHON_CLIENT):
            process = subprocess.Popen(
                [*command, "watch", "DemoRig/walk", "--server", self.server.address,
                 "--count", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            try:
                lines = [process.stdout.readline() for _ in range(30)]
                self.assertIsNone(process.poll(), f"{command[0]} stopped: {lines[-1]!r}")
            finally:
                process.kill()
                process.communicate(timeout=30)
            self.assertTrue(all("DemoRig/walk  seq " in line for line in lines), lines)

    def test_watch_text_matches_the_cpp_client_but_for_the_tick(self):
        def untick(text):  # two subscriptions start at different ticks
            return re.sub(r"  tick \d+  ", "  tick T  ", text)
        for extra in ([], ["--space", "model"], ["--space", "model", "--joints", "LeftFoot,Hips"]):
            args = ["watch", "DemoRig/wave", "--server", self.server.address, "--count", "4",
                    *extra]
            cpp = run("client", *args)
            python = subprocess.run([*PYTHON_CLIENT, *args], check=True, capture_output=True,
                                    text=True, timeout=60).stdout
            self.assertEqual(untick(python), untick(cpp), extra)
            self.assertEqual(len(python.splitlines()), 4)


def trs_matrix(joint):
    x, y, z, w = joint.rotation
    rotation = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m = [[rotation[r][c] * joint.scale[c] for c in range(3)] + [joint.translation[r]]
         for r in range(3)]
    return m + [[0.0, 0.0, 0.0, 1.0]]


def matmul(a, b):
    return [[sum(a[r][k] * b[k][c] for k in range(4)) for c in range(4)] for r in range(4)]


class ReconnectTest(unittest.TestCase):
    """A server stopped and started again on the same port, under both clients."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.glb = run("demo", "--out", cls.tmp.name).strip()

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def setUp(self):
        self.address = f"127.0.0.1:{free_port()}"
        self.server = ServerFixture(self.glb, self.address)

    def tearDown(self):
        self.server.stop()

    def restart(self):
        self.server.stop()
        time.sleep(0.3)  # long enough for a reconnect attempt or two to fail
        self.server = ServerFixture(self.glb, self.address)

    def test_reconnecting_client_resumes_the_clip_where_it_was(self):
        with ReconnectingClient(self.address, timeout_s=10) as client:
            handle = client.subscribe("DemoRig/walk")
            before = [client.next_frame() for _ in range(20)]
            self.assertEqual({h for h, _ in before}, {handle})
            self.restart()
            # Frames that arrived before the stop come first, then the new subscription's.
            last_old, after = before[-1][1], []
            while len(after) < 5:
                h, frame = client.next_frame(10)
                self.assertEqual(h, handle)
                if client.reconnects == 0:
                    last_old = frame
                else:
                    after.append(frame)
            self.assertEqual(client.reconnects, 1)
            self.assertEqual([f.sequence for f in after], list(range(5)))
            # The new subscription starts at the clip time the last old frame showed.
            self.assertAlmostEqual(after[0].clip_time, last_old.clip_time, delta=1e-6)

    def test_watch_reconnect_rides_out_a_restart_in_both_clients(self):
        for command in (CPP_CLIENT, PYTHON_CLIENT):
            process = subprocess.Popen(
                [*command, "watch", "DemoRig/walk", "--server", self.address, "--count", "40",
                 "--json", "--reconnect", "--timeout", "10"],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            # Bounded: a client that hangs is killed, and its output then falls short.
            watchdog = threading.Timer(60, process.kill)
            watchdog.start()
            try:
                first = [process.stdout.readline() for _ in range(5)]
                self.restart()
                # Read on through the same buffered file (communicate() would bypass its buffer).
                rest, err = process.stdout.read(), process.stderr.read()
                process.wait()
            finally:
                watchdog.cancel()
            lines = first + rest.splitlines(keepends=True)
            self.assertEqual(process.returncode, 0, f"{command[0]}: {err}")
            self.assertEqual(len(lines), 40, err)
            self.assertIn(f"the connection was lost; reconnected to {self.address} (1)", err)
            sequences = [json.loads(line)["sequence"] for line in lines]
            self.assertIn(0, sequences[5:], f"{command[0]}: no new subscription after restart")


if __name__ == "__main__":
    unittest.main()
