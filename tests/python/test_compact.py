"""The cross-check of the Compact decoders: C++ (clients/cpp) and Python (clients/python).

tests/clients/compact_stream_fixture (a ctest fixture that runs first) encodes the demo rig's
walk, sampled with the reference evaluator at 60 Hz, as a 1.3 server sends it (a Subscribed,
key frames and deltas), decodes it with the C++ client's FrameDecoder and writes the stream, the
source transforms and the C++ decoding as float bits. Here the Python client decodes the same
stream, offline and over a socket from a fake server, and must give the C++ floats exactly and
the source within the documented bounds.
"""

import json
import math
import os
import socket
import struct
import subprocess
import sys
import threading
import unittest

import flatbuffers

from inbetween_client import Client, FrameDecoder, ProtocolError, read_subscription
from inbetween_client import _generated as g
from inbetween_client import compact

STREAM_DIR = os.environ["INBETWEEN_COMPACT_STREAM_DIR"]


def messages(data: bytes):
    """(type, table) of each size-prefixed envelope in data."""
    out = []
    at = 0
    while at < len(data):
        (size,) = struct.unpack_from("<I", data, at)
        body = data[at + 4:at + 4 + size]
        envelope = g.Envelope.Envelope.GetRootAs(body, 0)
        out.append((envelope.MessageType(), envelope.Message()))
        at += 4 + size
    return out


def float_bits(x: float) -> int:
    return struct.unpack("<I", struct.pack("<f", x))[0]


def angle_between(a, b) -> float:
    """Rotation angle between quaternions (x, y, z, w), each normalised in double first."""
    na = math.sqrt(sum(v * v for v in a))
    nb = math.sqrt(sum(v * v for v in b))
    dot = abs(sum(x * y for x, y in zip(a, b))) / (na * nb)
    return 2.0 * math.acos(min(1.0, dot))


def load():
    with open(os.path.join(STREAM_DIR, "stream.bin"), "rb") as f:
        stream = f.read()
    with open(os.path.join(STREAM_DIR, "expected.json")) as f:
        expected = json.load(f)
    return stream, expected


def decode_offline(stream: bytes):
    decoder, frames = None, []
    for mtype, table in messages(stream):
        if mtype == g.Message.Message.Subscribed:
            s = g.Subscribed.Subscribed()
            s.Init(table.Bytes, table.Pos)
            decoder = FrameDecoder(read_subscription(s))
        elif mtype == g.Message.Message.PoseFrame:
            f = g.PoseFrame.PoseFrame()
            f.Init(table.Bytes, table.Pos)
            frames.append(decoder.decode(f))
    return decoder, frames


class CompactCrossCheck(unittest.TestCase):
    def check_frames(self, frames, expected):
        self.assertEqual(len(frames), len(expected["frames"]))
        rotation_bound = expected["rotation_bound_rad"]
        self.assertLessEqual(rotation_bound, math.radians(0.05))
        keys = 0
        for frame, want in zip(frames, expected["frames"]):
            self.assertEqual(frame.sequence, want["sequence"])
            keys += want["key"]
            self.assertEqual(len(frame.joints), expected["joints"])
            for k, joint in enumerate(frame.joints):
                mine = [*joint.translation, *joint.rotation, *joint.scale]
                # The same floats as the C++ decoder, bit for bit.
                self.assertEqual([float_bits(v) for v in mine], want["cpp_bits"][k],
                                 f"frame {frame.sequence} joint {k}")
                source = want["source"][k]
                self.assertLessEqual(angle_between(joint.rotation, source[3:7]),
                                     rotation_bound + 1e-6)
                self.assertLessEqual(math.dist(joint.translation, source[0:3]),
                                     expected["translation_bound_m"][k] + 1e-6)
                self.assertLessEqual(math.dist(joint.scale, source[7:10]),
                                     expected["scale_bound"][k] + 1e-6)
        # Both kinds of frame were exercised.
        self.assertGreater(keys, 0)
        self.assertLess(keys, len(frames))

    def test_offline_decoding_equals_cpp_and_stays_within_the_bounds(self):
        stream, expected = load()
        decoder, frames = decode_offline(stream)
        self.assertEqual(decoder.subscription.encoding, "compact")
        self.assertEqual(decoder.subscription.compact.rotation_bits, 13)
        # The walk leaves most joints' rotations alone: both kinds of joint are exercised.
        fixed = decoder.subscription.compact.fixed_rotations
        self.assertIsNotNone(fixed)
        self.assertTrue(any(q is None for q in fixed) and any(q is not None for q in fixed))
        self.check_frames(frames, expected)

    def test_the_client_decodes_and_acknowledges_a_stream_from_a_socket(self):
        stream, expected = load()
        acks = []
        listener = socket.socket()
        listener.bind(("127.0.0.1", 0))
        listener.listen(1)
        listener.settimeout(10)

        def serve():
            conn, _ = listener.accept()
            conn.settimeout(10)
            buffer = bytearray()

            def read_message():
                while True:
                    if len(buffer) >= 4:
                        (size,) = struct.unpack_from("<I", buffer)
                        if len(buffer) >= 4 + size:
                            body = bytes(buffer[4:4 + size])
                            del buffer[:4 + size]
                            return g.Envelope.Envelope.GetRootAs(body, 0)
                    chunk = conn.recv(65536)
                    if not chunk:
                        return None
                    buffer.extend(chunk)

            hello = read_message()
            b = flatbuffers.Builder(128)
            name = b.CreateString("fake")
            g.Welcome.Start(b)
            g.Welcome.AddProtocolMajor(b, 1)
            g.Welcome.AddProtocolMinor(b, 3)
            g.Welcome.AddServerName(b, name)
            g.Welcome.AddTickHz(b, 60.0)
            welcome = g.Welcome.End(b)
            g.Envelope.Start(b)
            g.Envelope.AddRequestId(b, hello.RequestId())
            g.Envelope.AddMessageType(b, g.Message.Message.Welcome)
            g.Envelope.AddMessage(b, welcome)
            b.FinishSizePrefixed(g.Envelope.End(b), file_identifier=b"INBT")
            conn.sendall(b.Output() + stream)
            while True:
                envelope = read_message()
                if envelope is None:
                    break
                if envelope.MessageType() == g.Message.Message.Ack:
                    ack = g.Ack.Ack()
                    table = envelope.Message()
                    ack.Init(table.Bytes, table.Pos)
                    acks.append((ack.SubscriptionId(), ack.Sequence()))
            conn.close()

        server = threading.Thread(target=serve)
        server.start()
        try:
            with Client(f"127.0.0.1:{listener.getsockname()[1]}", timeout_s=10) as client:
                frames = [client.next_frame() for _ in expected["frames"]]
        finally:
            server.join(20)
            listener.close()
        self.check_frames(frames, expected)
        # One Ack per decoded frame, in order, for the subscription the stream announced.
        self.assertEqual(acks, [(1, f["sequence"]) for f in expected["frames"]])

    def test_a_delta_without_its_base_and_a_cut_stream_are_errors(self):
        stream, _ = load()
        parsed = messages(stream)
        s = g.Subscribed.Subscribed()
        s.Init(parsed[0][1].Bytes, parsed[0][1].Pos)
        sub = read_subscription(s)
        frames = []
        for _, table in parsed[1:]:
            f = g.PoseFrame.PoseFrame()
            f.Init(table.Bytes, table.Pos)
            frames.append(f)
        delta = next(f for f in frames if f.CompactBase() is not None)
        with self.assertRaisesRegex(ProtocolError, "does not keep"):
            FrameDecoder(sub).decode(delta)
        key = bytes(frames[0].Compact(j) for j in range(frames[0].CompactLength()))
        self.assertEqual(len(compact.decode_joints(sub.compact, key)), len(sub.joints))
        for cut in (key[:-1], key[:len(key) // 2], b""):
            with self.assertRaisesRegex(compact.CompactError, "ends inside"):
                compact.decode_joints(sub.compact, cut)
        with self.assertRaisesRegex(compact.CompactError, "bytes"):
            compact.decode_joints(sub.compact, key + b"\0")


INBETWEEN = os.environ.get("INBETWEEN_BIN")


class DemoServerTestCase(unittest.TestCase):
    """A test against the real server, serving its demo rig on a free loopback port (address)."""

    def setUp(self):
        self.server = subprocess.Popen([INBETWEEN, "serve", "--listen", "127.0.0.1:0",
                                        "--log-level", "warn"],
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.server.stdout.readline()
        if "listening on" not in line:
            self.server.kill()
            self.fail(f"server did not start: {line!r}")
        self.address = line.split("listening on ")[1].split()[0]

    def tearDown(self):
        self.server.terminate()
        self.server.communicate(timeout=30)


@unittest.skipUnless(INBETWEEN, "INBETWEEN_BIN (the inbetween executable) is not set")
class CompactAgainstTheServer(DemoServerTestCase):
    """`watch --encoding compact` of both clients against the real server (demo rig)."""

    def watch(self, client, encoding, count=30):
        out = subprocess.run([*client, "watch", "DemoRig/walk", "--server", self.address,
                              "--count", str(count), "--json", "--encoding", encoding],
                             check=True, capture_output=True, text=True, timeout=60).stdout
        return [json.loads(line) for line in out.splitlines()]

    def test_both_clients_decode_the_same_floats_within_the_bounds_of_float32(self):
        cpp = [INBETWEEN, "client"]
        python = [sys.executable, "-m", "inbetween_client"]
        compact_cpp = self.watch(cpp, "compact")
        compact_python = self.watch(python, "compact")
        float32 = self.watch(cpp, "float32")
        self.assertEqual(len(compact_cpp), 30)
        # Three subscriptions on different ticks, each of which may skip a frame on a busy
        # machine: frames are matched by the clip time they sampled.
        by_time = [{f["clip_time"]: f for f in frames}
                   for frames in (compact_cpp, compact_python, float32)]
        common = sorted(set(by_time[0]) & set(by_time[1]) & set(by_time[2]))
        self.assertGreaterEqual(len(common), 10)
        rotation_bound = 4.0 * math.asin(math.sqrt(3.0) / (math.sqrt(2.0) * (2 ** 13 - 1)))
        for t in common:
            c, p, f = (frames[t] for frames in by_time)
            # The same clip time decodes to the same floats in both clients (the tick and the
            # sequence are each subscription's own).
            for key in ("tick", "time_ns", "sequence"):
                del c[key], p[key]
            self.assertEqual(c, p)
            # The float32 frame is the server's own sample, the source the compact one was
            # quantised from.
            for cj, fj in zip(c["joints"], f["joints"]):
                self.assertEqual(cj["name"], fj["name"])
                self.assertLessEqual(angle_between(cj["rotation"], fj["rotation"]),
                                     rotation_bound + 1e-6, cj["name"])
                self.assertLessEqual(math.dist(cj["translation"], fj["translation"]), 1e-4,
                                     cj["name"])
                self.assertLessEqual(math.dist(cj["scale"], fj["scale"]), 1e-4, cj["name"])

class RecordingProxy:
    """Forwards one loopback connection to the server, keeping what the server sent. Ends when
    either side closes, or after 60 s."""

    def __init__(self, server_address: str):
        host, port = server_address.rsplit(":", 1)
        self.upstream = (host, int(port))
        self.listener = socket.socket()
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(1)
        self.listener.settimeout(20)
        self.address = f"127.0.0.1:{self.listener.getsockname()[1]}"
        self.recorded = bytearray()
        self.thread = threading.Thread(target=self._run)
        self.thread.start()

    def _run(self):
        import select
        import time
        try:
            client, _ = self.listener.accept()
        except OSError:
            return
        server = socket.create_connection(self.upstream, timeout=10)
        for s in (client, server):  # as the clients and the server do: no Nagle delay
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        deadline = time.monotonic() + 60
        try:
            while time.monotonic() < deadline:
                ready, _, _ = select.select([client, server], [], [], 0.05)
                for s in ready:
                    data = s.recv(65536)
                    if not data:
                        return
                    if s is server:
                        self.recorded.extend(data)
                        client.sendall(data)
                    else:
                        server.sendall(data)
        finally:
            client.close()
            server.close()

    def close(self):
        self.thread.join(70)
        self.listener.close()


@unittest.skipUnless(INBETWEEN, "INBETWEEN_BIN (the inbetween executable) is not set")
class CompactDeltasFromTheServer(DemoServerTestCase):
    """One stream of the real server's deltas, decoded by both clients: the C++ client watches
    through a proxy (acknowledging every frame, so the server sends deltas) and the Python client
    decodes the bytes the proxy saw."""

    def test_python_decodes_the_servers_deltas_to_the_cpp_clients_floats(self):
        proxy = RecordingProxy(self.address)
        try:
            out = subprocess.run([INBETWEEN, "client", "watch", "DemoRig/walk", "--server",
                                  proxy.address, "--count", "200", "--json", "--encoding",
                                  "compact"],
                                 check=True, capture_output=True, text=True, timeout=60).stdout
        finally:
            proxy.close()
        cpp = {f["sequence"]: f for f in map(json.loads, out.splitlines())}
        self.assertEqual(len(cpp), 200)
        decoder, decoded, deltas = None, {}, 0
        for mtype, table in messages(bytes(proxy.recorded)):
            if mtype == g.Message.Message.Subscribed:
                s = g.Subscribed.Subscribed()
                s.Init(table.Bytes, table.Pos)
                decoder = FrameDecoder(read_subscription(s))
            elif mtype == g.Message.Message.PoseFrame:
                f = g.PoseFrame.PoseFrame()
                f.Init(table.Bytes, table.Pos)
                if f.CompactBase() is not None:
                    deltas += 1
                    self.assertLess(f.Sequence() - f.CompactBase(), 32)
                frame = decoder.decode(f)
                decoded[frame.sequence] = frame
        # Most of the stream is deltas (the first frames, before the first Acks, are keys).
        self.assertGreaterEqual(deltas, 150, f"{deltas} deltas in {len(decoded)} frames")
        for sequence, want in cpp.items():
            mine = decoded[sequence]
            self.assertEqual(len(mine.joints), len(want["joints"]))
            for joint, printed in zip(mine.joints, want["joints"]):
                for field in ("translation", "rotation", "scale"):
                    self.assertEqual([float_bits(v) for v in getattr(joint, field)],
                                     [float_bits(v) for v in printed[field]],
                                     f"frame {sequence} joint {printed['name']} {field}")


if __name__ == "__main__":
    unittest.main()
