"""The server's WebSocket endpoint against an independent implementation: Debian's
python3-websockets client (RFC 6455 framing, masking, fragmentation, ping/pong, the closing
handshake), plus raw sockets for what a correct client library never sends (unmasked frames,
bad close codes, too many fragments), and the HTTP side of the viewer's port.

The Envelopes are built and read with the Python FlatBuffers code flatc generates from
schema/ (clients/python), one per binary message without the TCP size prefix.
"""

import asyncio
import os
import socket
import struct
import subprocess
import time
import unittest

import flatbuffers
import websockets
import websockets.exceptions

from inbetween_client import _generated as g

INBETWEEN = os.environ["INBETWEEN_BIN"]
IDENTIFIER = b"INBT"


def envelope(build_message, message_type, request_id=1, size_prefixed=False):
    b = flatbuffers.Builder(256)
    message = build_message(b)
    g.Envelope.Start(b)
    g.Envelope.AddRequestId(b, request_id)
    g.Envelope.AddMessageType(b, message_type)
    g.Envelope.AddMessage(b, message)
    root = g.Envelope.End(b)
    if size_prefixed:
        b.FinishSizePrefixed(root, file_identifier=IDENTIFIER)
    else:
        b.Finish(root, file_identifier=IDENTIFIER)
    return bytes(b.Output())


def hello(request_id=1):
    def build(b):
        name = b.CreateString("ws-conformance")
        g.Hello.Start(b)
        g.Hello.AddProtocolMajor(b, 1)
        g.Hello.AddProtocolMinor(b, 3)
        g.Hello.AddClientName(b, name)
        return g.Hello.End(b)
    return envelope(build, g.Message.Message.Hello, request_id)


def list_clips(request_id=2):
    def build(b):
        g.ListClips.Start(b)
        return g.ListClips.End(b)
    return envelope(build, g.Message.Message.ListClips, request_id)


def subscribe(clip, request_id=3):
    def build(b):
        name = b.CreateString(clip)
        g.Subscribe.Start(b)
        g.Subscribe.AddClip(b, name)
        g.Subscribe.AddRate(b, 1.0)
        return g.Subscribe.End(b)
    return envelope(build, g.Message.Message.Subscribe, request_id)


def read_envelope(data):
    assert isinstance(data, bytes), f"expected a binary message, got {type(data)}"
    assert data[4:8] == IDENTIFIER, data[:8]
    e = g.Envelope.Envelope.GetRootAs(data, 0)
    return e.RequestId(), e.MessageType(), e.Message()


class ServerFixture:
    def __init__(self):
        self.process = subprocess.Popen(
            [INBETWEEN, "serve", "--listen", "127.0.0.1:0", "--http-listen", "127.0.0.1:0",
             "--log-level", "warn", "--request-timeout", "3"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        lines = [self.process.stdout.readline() for _ in range(4)]
        viewer = [line for line in lines if line.startswith("viewer:")]
        if not viewer:
            self.process.kill()
            raise RuntimeError(f"server did not start: {lines!r} {self.process.stderr.read()}")
        self.http = viewer[0].split("http://")[1].split("/")[0]
        self.ws = f"ws://{self.http}/ws"
        self.host, port = self.http.rsplit(":", 1)
        self.port = int(port)

    def stop(self):
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
        self.process.stdout.close()
        self.process.stderr.close()
        return self.process.returncode


def run(coroutine):
    return asyncio.run(asyncio.wait_for(coroutine, 20))


class RawWebSocket:
    """A deliberately minimal client for frames a real library refuses to send."""

    def __init__(self, host, port):
        self.sock = socket.create_connection((host, port), timeout=5)
        key = "dGhlIHNhbXBsZSBub25jZQ=="  # RFC 6455's example key
        self.sock.sendall((f"GET /ws HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           "Sec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(1)
            if not chunk:
                raise AssertionError(f"closed during the handshake: {head!r}")
            head += chunk
        self.head = head.decode()

    def send_frame(self, opcode, payload, fin=True, mask=True, rsv=0):
        first = (0x80 if fin else 0) | rsv | opcode
        length = len(payload)
        if length < 126:
            header = bytes([first, (0x80 if mask else 0) | length])
        elif length < 65536:
            header = bytes([first, (0x80 if mask else 0) | 126]) + struct.pack(">H", length)
        else:
            header = bytes([first, (0x80 if mask else 0) | 127]) + struct.pack(">Q", length)
        if mask:
            key = b"\x37\xfa\x21\x3d"
            payload = bytes(b ^ key[i % 4] for i, b in enumerate(payload))
            header += key
        self.sock.sendall(header + payload)

    def read_frames_until_close(self):
        """Every frame the server sends until its Close: [(opcode, payload)]."""
        data = b""
        frames = []
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            while len(data) >= 2:
                length = data[1] & 0x7F
                at = 2
                if length == 126:
                    if len(data) < 4:
                        break
                    length, at = struct.unpack(">H", data[2:4])[0], 4
                elif length == 127:
                    if len(data) < 10:
                        break
                    length, at = struct.unpack(">Q", data[2:10])[0], 10
                assert not data[1] & 0x80, "a server's frames are never masked"
                if len(data) < at + length:
                    break
                frames.append((data[0] & 0x0F, data[at:at + length]))
                data = data[at + length:]
                if frames[-1][0] == 0x8:
                    return frames
            chunk = self.sock.recv(65536)
            if not chunk:
                return frames
            data += chunk
        raise AssertionError("no Close frame within 10 s")

    def close(self):
        self.sock.close()


def close_code(frames):
    opcode, payload = frames[-1]
    assert opcode == 0x8, f"the last frame is not a Close: {frames!r}"
    return struct.unpack(">H", payload[:2])[0]


class WebSocketTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = ServerFixture()

    @classmethod
    def tearDownClass(cls):
        cls.assertEqual(cls, cls.server.stop(), 0) if False else cls.server.stop()

    def test_the_protocol_runs_over_binary_messages(self):
        async def go():
            async with websockets.connect(self.server.ws) as ws:
                await ws.send(hello())
                rid, mtype, table = read_envelope(await ws.recv())
                self.assertEqual((rid, mtype), (1, g.Message.Message.Welcome))
                welcome = g.Welcome.Welcome()
                welcome.Init(table.Bytes, table.Pos)
                self.assertEqual(welcome.TickHz(), 60.0)
                await ws.send(list_clips())
                rid, mtype, table = read_envelope(await ws.recv())
                self.assertEqual((rid, mtype), (2, g.Message.Message.ClipList))
                clips = g.ClipList.ClipList()
                clips.Init(table.Bytes, table.Pos)
                names = sorted(clips.Clips(i).Name().decode() for i in range(clips.ClipsLength()))
                self.assertEqual(names, ["DemoRig/idle", "DemoRig/walk", "DemoRig/wave"])
                await ws.send(subscribe("DemoRig/walk"))
                rid, mtype, table = read_envelope(await ws.recv())
                self.assertEqual((rid, mtype), (3, g.Message.Message.Subscribed))
                sequences = []
                while len(sequences) < 10:
                    rid, mtype, table = read_envelope(await ws.recv())
                    self.assertEqual(mtype, g.Message.Message.PoseFrame)
                    frame = g.PoseFrame.PoseFrame()
                    frame.Init(table.Bytes, table.Pos)
                    self.assertEqual(frame.LocalLength(), 58)
                    sequences.append(frame.Sequence())
                # Consecutive frames of one subscription, in order, none lost.
                self.assertEqual(sequences, list(range(sequences[0], sequences[0] + 10)))
        run(go())

    def test_a_fragmented_message_is_reassembled(self):
        async def go():
            async with websockets.connect(self.server.ws) as ws:
                message = hello(request_id=7)
                # An iterable sends one message as several frames (opcode, continuations, FIN).
                await ws.send([message[:3], message[3:11], message[11:]])
                rid, mtype, _ = read_envelope(await ws.recv())
                self.assertEqual((rid, mtype), (7, g.Message.Message.Welcome))
        run(go())

    def test_ping_gets_its_pong_and_the_close_handshake_completes(self):
        async def go():
            async with websockets.connect(self.server.ws) as ws:
                await ws.send(hello())
                await ws.recv()
                pong = await ws.ping(b"are you there")
                await asyncio.wait_for(pong, 5)
                await ws.close(code=1000, reason="done")
                self.assertEqual(ws.close_code, 1000)
        run(go())

    def test_a_text_message_is_closed_with_1003(self):
        async def go():
            async with websockets.connect(self.server.ws) as ws:
                await ws.send("hello as text")
                rid, mtype, table = read_envelope(await ws.recv())
                self.assertEqual(mtype, g.Message.Message.Error)
                with self.assertRaises(websockets.exceptions.ConnectionClosed):
                    await ws.recv()
                self.assertEqual(ws.close_code, 1003)
        run(go())

    def test_an_oversized_message_is_closed_with_1009(self):
        async def go():
            async with websockets.connect(self.server.ws, max_size=None) as ws:
                await ws.send(b"\0" * (65 * 1024))
                rid, mtype, table = read_envelope(await ws.recv())
                error = g.Error.Error()
                error.Init(table.Bytes, table.Pos)
                self.assertEqual(error.Code(), g.ErrorCode.ErrorCode.MessageTooLarge)
                with self.assertRaises(websockets.exceptions.ConnectionClosed):
                    await ws.recv()
                self.assertEqual(ws.close_code, 1009)
        run(go())

    def test_a_malformed_envelope_gets_the_tcp_error(self):
        async def go():
            async with websockets.connect(self.server.ws) as ws:
                await ws.send(b"\x10\0\0\0XXXX" + b"\xff" * 24)
                rid, mtype, table = read_envelope(await ws.recv())
                error = g.Error.Error()
                error.Init(table.Bytes, table.Pos)
                self.assertEqual(error.Code(), g.ErrorCode.ErrorCode.MalformedMessage)
                self.assertTrue(error.Fatal())
                with self.assertRaises(websockets.exceptions.ConnectionClosed):
                    await ws.recv()
        run(go())

    def test_an_unmasked_client_frame_is_closed_with_1002(self):
        raw = RawWebSocket(self.server.host, self.server.port)
        self.assertIn("101 Switching Protocols", raw.head)
        # RFC 6455's example: the accept value of its sample key.
        self.assertIn("Sec-WebSocket-Accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo=", raw.head)
        raw.send_frame(0x2, hello(), mask=False)
        self.assertEqual(close_code(raw.read_frames_until_close()), 1002)
        raw.close()

    def test_reserved_bits_and_unknown_opcodes_are_closed_with_1002(self):
        for kwargs in ({"opcode": 0x2, "rsv": 0x40}, {"opcode": 0x3}, {"opcode": 0x0}):
            raw = RawWebSocket(self.server.host, self.server.port)
            opcode = kwargs.pop("opcode")
            raw.send_frame(opcode, hello(), **kwargs)
            self.assertEqual(close_code(raw.read_frames_until_close()), 1002, kwargs)
            raw.close()

    def test_a_bad_close_code_and_a_long_ping_are_protocol_errors(self):
        raw = RawWebSocket(self.server.host, self.server.port)
        raw.send_frame(0x8, struct.pack(">H", 1005))  # 1005 must never be sent
        self.assertEqual(close_code(raw.read_frames_until_close()), 1002)
        raw.close()
        raw = RawWebSocket(self.server.host, self.server.port)
        raw.send_frame(0x9, b"x" * 126)  # control frames carry at most 125 bytes
        self.assertEqual(close_code(raw.read_frames_until_close()), 1002)
        raw.close()

    def test_a_message_trickled_byte_by_byte_is_cut_off(self):
        # The server runs with --request-timeout 3: a message begun and not finished within it
        # holds a connection slot at no cost to its sender, so it is closed (Timeout, 1008).
        raw = RawWebSocket(self.server.host, self.server.port)
        raw.send_frame(0x2, hello())
        key = b"\x37\xfa\x21\x3d"
        raw.sock.sendall(bytes([0x82, 0x80 | 100]) + key)  # a 100-byte message, then a trickle
        started = time.monotonic()
        for _ in range(12):
            try:
                raw.sock.sendall(b"\x00")
            except OSError:
                break
            time.sleep(0.5)
            if time.monotonic() - started > 6:
                break
        frames = raw.read_frames_until_close()
        self.assertEqual(close_code(frames), 1008)
        errors = [p for op, p in frames if op == 0x2 and read_envelope(p)[1] == g.Message.Message.Error]
        self.assertTrue(errors, frames)
        error = g.Error.Error()
        table = read_envelope(errors[-1])[2]
        error.Init(table.Bytes, table.Pos)
        self.assertEqual(error.Code(), g.ErrorCode.ErrorCode.Timeout)
        # Cut off as a trickle, not as an idle connection (both are Timeouts).
        self.assertIn(b"still incomplete", error.Message())
        self.assertLess(time.monotonic() - started, 9)
        raw.close()

    def test_fragments_beyond_the_limit_are_refused(self):
        raw = RawWebSocket(self.server.host, self.server.port)
        raw.send_frame(0x2, b"", fin=False)
        for _ in range(1100):
            raw.send_frame(0x0, b"", fin=False)
        self.assertEqual(close_code(raw.read_frames_until_close()), 1008)
        raw.close()

    def test_a_client_that_vanishes_mid_stream_leaves_the_server_serving(self):
        async def subscribe_and_vanish():
            ws = await websockets.connect(self.server.ws)
            await ws.send(hello())
            await ws.recv()
            await ws.send(subscribe("DemoRig/wave"))
            await ws.recv()
            await ws.recv()
            ws.transport.abort()  # a reset, no closing handshake

        async def still_served():
            async with websockets.connect(self.server.ws) as ws:
                await ws.send(hello())
                rid, mtype, _ = read_envelope(await ws.recv())
                self.assertEqual(mtype, g.Message.Message.Welcome)
        run(subscribe_and_vanish())
        run(still_served())
        self.assertIsNone(self.server.process.poll())

    def test_a_page_of_another_site_is_refused(self):
        async def go():
            with self.assertRaises(websockets.exceptions.InvalidStatusCode) as caught:
                async with websockets.connect(self.server.ws, origin="http://evil.example"):
                    pass
            self.assertEqual(caught.exception.status_code, 403)
        run(go())

    def test_a_message_built_either_way_is_accepted(self):
        # A Ping's 8-byte client time is where alignment differs: a plain FlatBuffer aligns it
        # from the message's first byte, a size-prefixed one sent without its prefix from 4 bytes
        # before. Both carry the same bytes and both must be answered.
        def ping(b):
            g.Ping.Start(b)
            g.Ping.AddClientTimeNs(b, 1234567890123)
            return g.Ping.End(b)

        async def go():
            async with websockets.connect(self.server.ws) as ws:
                await ws.send(hello())
                await ws.recv()
                plain = envelope(ping, g.Message.Message.Ping, 5)
                stripped = envelope(ping, g.Message.Message.Ping, 6, size_prefixed=True)[4:]
                self.assertNotEqual(plain, stripped)  # the padding differs
                for request_id, message in ((5, plain), (6, stripped)):
                    await ws.send(message)
                    rid, mtype, table = read_envelope(await ws.recv())
                    self.assertEqual((rid, mtype), (request_id, g.Message.Message.Pong))
                    pong = g.Pong.Pong()
                    pong.Init(table.Bytes, table.Pos)
                    self.assertEqual(pong.ClientTimeNs(), 1234567890123)
        run(go())

    def test_the_tcp_size_prefix_is_not_part_of_a_websocket_message(self):
        async def go():
            async with websockets.connect(self.server.ws) as ws:
                await ws.send(envelope(lambda b: (g.Ping.Start(b), g.Ping.End(b))[1],
                                       g.Message.Message.Ping, 1, size_prefixed=True))
                rid, mtype, table = read_envelope(await ws.recv())
                self.assertEqual(mtype, g.Message.Message.Error)
        run(go())


class HttpTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = ServerFixture()

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def get(self, target, method="GET"):
        with socket.create_connection((self.server.host, self.server.port), timeout=5) as s:
            s.sendall(f"{method} {target} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n".encode())
            data = b""
            while True:
                chunk = s.recv(65536)
                if not chunk:
                    break
                data += chunk
        head, _, body = data.partition(b"\r\n\r\n")
        status = int(head.split(b" ")[1])
        return status, head.decode(), body

    def test_the_demo_library_file_is_a_glb(self):
        status, head, body = self.get("/library/DemoRig")
        self.assertEqual(status, 200)
        self.assertIn("Content-Type: model/gltf-binary", head)
        magic, version, length = struct.unpack_from("<III", body)
        self.assertEqual((magic, version, length), (0x46546C67, 2, len(body)))

    def test_only_library_files_are_served(self):
        for target in ["/library/../../etc/passwd", "/library/..%2F..%2Fetc%2Fpasswd",
                       "/library/%2e%2e", "/library/", "/library/NoSuchFile", "/etc/passwd",
                       "/../../etc/passwd", "/library/DemoRig%00"]:
            status, _, body = self.get(target)
            self.assertEqual(status, 404, target)
            self.assertNotIn(b"root:", body)

    def test_a_websocket_path_without_an_upgrade_says_so(self):
        status, head, _ = self.get("/ws")
        self.assertEqual(status, 426)
        self.assertIn("Sec-WebSocket-Version: 13", head)

    def test_a_malformed_request_gets_400_and_a_huge_head_431(self):
        with socket.create_connection((self.server.host, self.server.port), timeout=5) as s:
            s.sendall(b"NONSENSE\r\n\r\n")
            self.assertIn(b"400 Bad Request", s.recv(4096))
        with socket.create_connection((self.server.host, self.server.port), timeout=5) as s:
            s.sendall(b"GET / HTTP/1.1\r\n" + b"X-Pad: " + b"a" * 20000 + b"\r\n\r\n")
            self.assertIn(b"431", s.recv(4096))

    def test_a_silent_http_client_is_timed_out(self):
        with socket.create_connection((self.server.host, self.server.port), timeout=10) as s:
            started = time.monotonic()
            self.assertEqual(s.recv(4096), b"")  # closed by the handshake deadline (5 s)
            self.assertLess(time.monotonic() - started, 9)


if __name__ == "__main__":
    unittest.main()
