"""A blocking Python client for the Inbetween pose server.

Speaks the protocol of schema/inbetween.fbs with the code flatc generates from
it and nothing else: every message on the TCP stream is a little-endian uint32
length followed by a FlatBuffer whose root is an Envelope with the file
identifier "INBT" (see schema/README.md).
"""

from __future__ import annotations

import dataclasses
import socket
import struct
import time
from typing import Iterator, List, Optional, Sequence, Tuple

import flatbuffers

from . import _generated as g

PROTOCOL_MAJOR = 1
PROTOCOL_MINOR = 1
FILE_IDENTIFIER = b"INBT"
DEFAULT_PORT = 7450
# The largest message this client accepts; bigger prefixes are refused before reading.
MAX_MESSAGE_BYTES = 64 * 1024 * 1024

LOOP_MODES = {"clamp": g.LoopMode.LoopMode.Clamp, "loop": g.LoopMode.LoopMode.Loop,
              "pingpong": g.LoopMode.LoopMode.PingPong}
SPACES = {"local": g.Space.Space.Local, "model": g.Space.Space.Model}

_MESSAGE_NAMES = {value: name for name, value in vars(g.Message.Message).items()
                  if not name.startswith("_")}
_ERROR_NAMES = {value: name for name, value in vars(g.ErrorCode.ErrorCode).items()
                if not name.startswith("_")}


class InbetweenError(Exception):
    """Base class of every error this client raises."""


class ProtocolError(InbetweenError):
    """The peer sent something that is not a valid Inbetween message."""


class ServerError(InbetweenError):
    """The server answered a request with an Error message."""

    def __init__(self, code: int, message: str, fatal: bool):
        self.code = code
        self.code_name = _ERROR_NAMES.get(code, f"code {code}")
        self.message = message
        self.fatal = fatal
        super().__init__(f"server error {self.code_name}: {message}")


def parse_server(text: str) -> Tuple[str, int]:
    """'HOST:PORT' (or 'HOST', meaning the default port) → (host, port)."""
    host, sep, port = text.rpartition(":")
    if not sep:
        return text, DEFAULT_PORT
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    try:
        number = int(port)
    except ValueError:
        raise InbetweenError(f"bad server address '{text}': port '{port}' is not a number")
    if not 0 < number < 65536:
        raise InbetweenError(f"bad server address '{text}': port {number} is out of range")
    return host or "127.0.0.1", number


@dataclasses.dataclass
class ClipInfo:
    name: str
    duration: float
    joint_count: int
    start_time: float = 0.0
    float_count: int = 0


@dataclasses.dataclass
class Joint:
    name: str
    translation: Tuple[float, float, float]
    rotation: Tuple[float, float, float, float]  # x, y, z, w
    scale: Tuple[float, float, float]


@dataclasses.dataclass
class Subscription:
    id: int
    clip: str
    duration: float
    joint_names: List[str]
    parents: List[int]
    joints: List[int]  # skeleton index of each joint a frame carries
    send_hz: float


@dataclasses.dataclass
class Frame:
    subscription_id: int
    sequence: int
    tick: int
    time_ns: int
    clip_time: float
    joints: List[Joint]  # local space, in the subscription's joint order
    floats: List[float]


def _transform(t) -> Tuple[tuple, tuple, tuple]:
    tr = t.Translation(g.Vec3.Vec3())
    r = t.Rotation(g.Quat.Quat())
    s = t.Scale(g.Vec3.Vec3())
    return ((tr.X(), tr.Y(), tr.Z()), (r.X(), r.Y(), r.Z(), r.W()), (s.X(), s.Y(), s.Z()))


class Client:
    """One connection to a server: handshake on connect, then requests and frames.

    Requests block until their answer arrives; frames that arrive meanwhile are
    kept (in order) for frames(). Use as a context manager to close the socket.
    """

    def __init__(self, server: str = f"127.0.0.1:{DEFAULT_PORT}", timeout_s: float = 5.0,
                 client_name: str = "inbetween-python/0.1"):
        host, port = parse_server(server)
        self.timeout_s = timeout_s
        try:
            self._sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as error:
            raise InbetweenError(f"cannot connect to {host}:{port}: {error}") from error
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._next_request = 1
        self._pending_frames: List[Frame] = []
        self.subscriptions = {}
        self.welcome = self._hello(client_name)

    # -- context manager -------------------------------------------------------------------
    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        try:
            self._sock.close()
        except OSError:
            pass

    # -- framing ---------------------------------------------------------------------------
    def _recv_exact(self, count: int) -> bytes:
        chunks = []
        while count:
            try:
                chunk = self._sock.recv(min(count, 1 << 20))
            except socket.timeout as error:
                raise InbetweenError(f"timed out after {self.timeout_s} s waiting for the "
                                     "server") from error
            if not chunk:
                raise InbetweenError("the server closed the connection")
            chunks.append(chunk)
            count -= len(chunk)
        return b"".join(chunks)

    def _send(self, builder: flatbuffers.Builder, message_type: int, message: int,
              request_id: int = 0) -> None:
        g.Envelope.Start(builder)
        g.Envelope.AddRequestId(builder, request_id)
        g.Envelope.AddMessageType(builder, message_type)
        g.Envelope.AddMessage(builder, message)
        envelope = g.Envelope.End(builder)
        builder.FinishSizePrefixed(envelope, file_identifier=FILE_IDENTIFIER)
        self._sock.sendall(builder.Output())

    def _receive(self):
        """Reads one message; returns (request_id, message_type, table)."""
        (size,) = struct.unpack("<I", self._recv_exact(4))
        if size > MAX_MESSAGE_BYTES:
            raise ProtocolError(f"message of {size} bytes exceeds the client's maximum of "
                                f"{MAX_MESSAGE_BYTES}")
        if size < 8:
            raise ProtocolError(f"message of {size} bytes is too short for an envelope")
        body = self._recv_exact(size)
        # Python's FlatBuffers runtime has no Verifier: check the identifier, then let any
        # out-of-bounds read surface as a ProtocolError instead of a crash.
        if body[4:8] != FILE_IDENTIFIER:
            raise ProtocolError(f"message lacks the INBT identifier (got {body[4:8]!r})")
        try:
            envelope = g.Envelope.Envelope.GetRootAs(body, 0)
            table = envelope.Message()
            return envelope.RequestId(), envelope.MessageType(), table
        except (struct.error, IndexError, ValueError) as error:
            raise ProtocolError(f"malformed message: {error}") from error

    def _request(self, builder, message_type, message, expected: int):
        request_id = self._next_request
        self._next_request += 1
        self._send(builder, message_type, message, request_id)
        deadline = time.monotonic() + self.timeout_s
        while True:
            if time.monotonic() > deadline:
                raise InbetweenError(f"no answer to request {request_id} within "
                                     f"{self.timeout_s} s")
            rid, mtype, table = self._receive()
            if mtype == g.Message.Message.PoseFrame:
                self._pending_frames.append(self._decode_frame(table))
                continue
            if mtype == g.Message.Message.Error and rid in (request_id, 0):
                self._raise_error(table)
            if rid == request_id:
                if mtype != expected:
                    raise ProtocolError(
                        f"expected {_MESSAGE_NAMES.get(expected)} in answer to request "
                        f"{request_id}, got {_MESSAGE_NAMES.get(mtype, mtype)}")
                return table
            # Anything else (e.g. a Reloaded Subscribed) is not ours to answer here.

    @staticmethod
    def _raise_error(table) -> None:
        error = g.Error.Error()
        error.Init(table.Bytes, table.Pos)
        message = error.Message()
        raise ServerError(error.Code(), message.decode() if message else "", error.Fatal())

    # -- requests --------------------------------------------------------------------------
    def _hello(self, client_name: str):
        b = flatbuffers.Builder(256)
        name = b.CreateString(client_name)
        g.Hello.Start(b)
        g.Hello.AddProtocolMajor(b, PROTOCOL_MAJOR)
        g.Hello.AddProtocolMinor(b, PROTOCOL_MINOR)
        g.Hello.AddClientName(b, name)
        table = self._request(b, g.Message.Message.Hello, g.Hello.End(b),
                              g.Message.Message.Welcome)
        welcome = g.Welcome.Welcome()
        welcome.Init(table.Bytes, table.Pos)
        return {"protocol_major": welcome.ProtocolMajor(),
                "protocol_minor": welcome.ProtocolMinor(),
                "server_version": (welcome.ServerVersion() or b"").decode(),
                "tick_hz": welcome.TickHz(), "clock_ns": welcome.ClockNs()}

    def list_clips(self) -> List[ClipInfo]:
        b = flatbuffers.Builder(64)
        g.ListClips.Start(b)
        table = self._request(b, g.Message.Message.ListClips, g.ListClips.End(b),
                              g.Message.Message.ClipList)
        clip_list = g.ClipList.ClipList()
        clip_list.Init(table.Bytes, table.Pos)
        clips = []
        for i in range(clip_list.ClipsLength()):
            c = clip_list.Clips(i)
            clips.append(ClipInfo((c.Name() or b"").decode(), c.Duration(), c.JointCount(),
                                  c.StartTime(), c.FloatCount()))
        return clips

    def subscribe(self, clip: str, rate: float = 1.0, start_time: float = 0.0,
                  loop: str = "loop", space: str = "local",
                  joints: Optional[Sequence[str]] = None, send_hz: float = 0.0,
                  paused: bool = False) -> Subscription:
        if loop not in LOOP_MODES:
            raise InbetweenError(f"unknown loop mode '{loop}' (clamp, loop or pingpong)")
        if space not in SPACES:
            raise InbetweenError(f"unknown space '{space}' (local or model)")
        b = flatbuffers.Builder(256)
        clip_offset = b.CreateString(clip)
        joints_offset = None
        if joints:
            names = [b.CreateString(j) for j in joints]
            g.Subscribe.StartJointsVector(b, len(names))
            for name in reversed(names):
                b.PrependUOffsetTRelative(name)
            joints_offset = b.EndVector()
        g.Subscribe.Start(b)
        g.Subscribe.AddClip(b, clip_offset)
        g.Subscribe.AddRate(b, rate)
        g.Subscribe.AddStartTime(b, start_time)
        g.Subscribe.AddLoopMode(b, LOOP_MODES[loop])
        g.Subscribe.AddSpace(b, SPACES[space])
        if joints_offset is not None:
            g.Subscribe.AddJoints(b, joints_offset)
        g.Subscribe.AddSendHz(b, send_hz)
        g.Subscribe.AddPaused(b, paused)
        table = self._request(b, g.Message.Message.Subscribe, g.Subscribe.End(b),
                              g.Message.Message.Subscribed)
        s = g.Subscribed.Subscribed()
        s.Init(table.Bytes, table.Pos)
        sub = Subscription(
            id=s.SubscriptionId(), clip=(s.Clip() or b"").decode(), duration=s.Duration(),
            joint_names=[s.JointNames(i).decode() for i in range(s.JointNamesLength())],
            parents=[s.Parents(i) for i in range(s.ParentsLength())],
            joints=[s.Joints(i) for i in range(s.JointsLength())], send_hz=s.SendHz())
        self.subscriptions[sub.id] = sub
        return sub

    def unsubscribe(self, subscription_id: int) -> None:
        b = flatbuffers.Builder(64)
        g.Unsubscribe.Start(b)
        g.Unsubscribe.AddSubscriptionId(b, subscription_id)
        self._request(b, g.Message.Message.Unsubscribe, g.Unsubscribe.End(b),
                      g.Message.Message.Unsubscribed)
        self.subscriptions.pop(subscription_id, None)
        self._pending_frames = [f for f in self._pending_frames
                                if f.subscription_id != subscription_id]

    def ping(self) -> int:
        """Returns the round trip in nanoseconds."""
        b = flatbuffers.Builder(64)
        sent = time.monotonic_ns()
        g.Ping.Start(b)
        g.Ping.AddClientTimeNs(b, sent)
        table = self._request(b, g.Message.Message.Ping, g.Ping.End(b), g.Message.Message.Pong)
        pong = g.Pong.Pong()
        pong.Init(table.Bytes, table.Pos)
        if pong.ClientTimeNs() != sent:
            raise ProtocolError("Pong does not echo the Ping's time")
        return time.monotonic_ns() - sent

    # -- frames ----------------------------------------------------------------------------
    def _decode_frame(self, table) -> Frame:
        f = g.PoseFrame.PoseFrame()
        f.Init(table.Bytes, table.Pos)
        sub = self.subscriptions.get(f.SubscriptionId())
        joints = []
        for i in range(f.LocalLength()):
            t, r, s = _transform(f.Local(i))
            name = ""
            if sub and i < len(sub.joints) and sub.joints[i] < len(sub.joint_names):
                name = sub.joint_names[sub.joints[i]]
            joints.append(Joint(name, t, r, s))
        floats = [f.Floats(i) for i in range(f.FloatsLength())]
        return Frame(f.SubscriptionId(), f.Sequence(), f.Tick(), f.TimeNs(), f.ClipTime(),
                     joints, floats)

    def frames(self, count: Optional[int] = None) -> Iterator[Frame]:
        """Yields pose frames as they arrive (count of them, or forever)."""
        produced = 0
        while count is None or produced < count:
            if self._pending_frames:
                frame = self._pending_frames.pop(0)
            else:
                rid, mtype, table = self._receive()
                if mtype == g.Message.Message.Error:
                    self._raise_error(table)
                if mtype != g.Message.Message.PoseFrame:
                    continue
                frame = self._decode_frame(table)
            produced += 1
            yield frame
