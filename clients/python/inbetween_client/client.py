"""A blocking Python client for the Inbetween pose server.

Speaks the protocol of schema/inbetween.fbs with the code flatc generates from
it and nothing else: every message on the TCP stream is a little-endian uint32
length followed by a FlatBuffer whose root is an Envelope with the file
identifier "INBT" (see schema/README.md).

It behaves as the C++ client (clients/cpp) does: the same HOST:PORT rules and
messages, frames in local or model space, in either encoding (float32, or the
1.3 Compact encoding, decoded by compact.py), change_playback, compositions
(1.4: subscribe(composition=[...]) and change_composition), and a
ReconnectingClient that rides out a lost server.
"""

from __future__ import annotations

import collections
import dataclasses
import select
import socket
import struct
import time
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import flatbuffers

from . import _generated as g
from . import compact

PROTOCOL_MAJOR = 1
PROTOCOL_MINOR = 5
FILE_IDENTIFIER = b"INBT"
# The largest message this client accepts; bigger prefixes are refused before reading.
MAX_MESSAGE_BYTES = 64 * 1024 * 1024

LOOP_MODES = {"clamp": g.LoopMode.LoopMode.Clamp, "loop": g.LoopMode.LoopMode.Loop,
              "pingpong": g.LoopMode.LoopMode.PingPong}
SPACES = {"local": g.Space.Space.Local, "model": g.Space.Space.Model}
ENCODINGS = {"float32": g.Encoding.Encoding.Float32, "compact": g.Encoding.Encoding.Compact}
_ENCODING_NAMES = {value: name for name, value in ENCODINGS.items()}
_SPACE_NAMES = {value: name for name, value in SPACES.items()}

BLEND_MODES = {"override": g.BlendMode.BlendMode.Override,
               "additive": g.BlendMode.BlendMode.Additive}
FADE_CURVES = {"linear": g.FadeCurve.FadeCurve.Linear,
               "smoothstep": g.FadeCurve.FadeCurve.Smoothstep}
_LOOP_NAMES = {value: name for name, value in LOOP_MODES.items()}
_BLEND_NAMES = {value: name for name, value in BLEND_MODES.items()}
_CURVE_NAMES = {value: name for name, value in FADE_CURVES.items()}
# The keys of a layer, as in the JSON of `inbetween sample --composition` ("clip" for
# "animation": a full clip name of the server's).
_LAYER_KEYS = {"clip", "weight", "mode", "time_offset", "rate", "loop", "mask",
               "reference_time", "fade"}
_FADE_KEYS = {"start", "duration", "from", "to", "curve"}

_MESSAGE_NAMES = {value: name for name, value in vars(g.Message.Message).items()
                  if not name.startswith("_")}
_ERROR_NAMES = {value: name for name, value in vars(g.ErrorCode.ErrorCode).items()
                if not name.startswith("_")}


class InbetweenError(Exception):
    """Base class of every error this client raises."""


class ProtocolError(InbetweenError):
    """The peer sent something that is not a valid Inbetween message."""


class ConnectionLost(InbetweenError):
    """The connection is gone (closed by the server, reset, or ended by a fatal error)."""


class Timeout(InbetweenError):
    """Nothing arrived in time. The connection stays usable: nothing received is lost."""


class ServerError(InbetweenError):
    """The server answered a request with an Error message, or sent one unasked."""

    def __init__(self, code: int, message: str, fatal: bool, subscription_id: int = 0):
        self.code = code
        self.code_name = _ERROR_NAMES.get(code, f"code {code}")
        self.message = message
        self.fatal = fatal
        self.subscription_id = subscription_id
        super().__init__(f"server error {self.code_name}: {message}")


def parse_server(text: str) -> Tuple[str, int]:
    """'HOST:PORT' → (host, port), with the rules and messages of the C++ parse_host_port:
    the port is required (1 to 65535) and an IPv6 host is written in brackets, [::1]:7450."""
    colon = text.rfind(":")
    if colon <= 0 or colon + 1 == len(text):
        raise InbetweenError(f"expected HOST:PORT (for example 127.0.0.1:7450), got '{text}'")
    host = text[:colon]
    if host.startswith("["):
        if len(host) < 3 or not host.endswith("]"):
            raise InbetweenError("expected HOST:PORT with an IPv6 host in brackets "
                                 f"([::1]:7450), got '{text}'")
        host = host[1:-1]
    elif ":" in host:
        raise InbetweenError(f"an IPv6 address needs brackets, as in [::1]:7450; got '{text}'")
    port_text = text[colon + 1:]
    # Digits only, as std::from_chars reads them: no sign, no spaces, no underscores.
    port = int(port_text) if port_text.isascii() and port_text.isdigit() else -1
    if not 1 <= port <= 65535:
        raise InbetweenError(f"port must be a number from 1 to 65535, got '{port_text}' in "
                             f"'{text}'")
    return host, port


@dataclasses.dataclass
class ClipInfo:
    name: str
    duration: float
    joint_count: int
    start_time: float = 0.0
    float_count: int = 0


@dataclasses.dataclass
class Joint:
    """A joint's local transform (space "local")."""
    name: str
    translation: Tuple[float, float, float]
    rotation: Tuple[float, float, float, float]  # x, y, z, w
    scale: Tuple[float, float, float]


@dataclasses.dataclass
class ModelJoint:
    """A joint's matrix in the skeleton's root space (space "model")."""
    name: str
    # Row-major 4×4, last row (0, 0, 0, 1): matrix[r][c]; the translation is column 3.
    matrix: Tuple[Tuple[float, float, float, float], ...]


@dataclasses.dataclass
class Subscription:
    id: int
    clip: str
    duration: float
    joint_names: List[str]
    parents: List[int]
    joints: List[int]  # skeleton index of each joint a frame carries
    send_hz: float
    space: str = "local"
    start_time: float = 0.0
    float_names: List[str] = dataclasses.field(default_factory=list)
    rate: float = 1.0
    paused: bool = False
    tick: int = 0  # the first tick of this (re)subscription
    reloaded: bool = False  # sent because the clip's file was reloaded
    encoding: str = "float32"  # what the server chose: "compact" only when asked (1.3)
    compact: Optional[compact.CompactScheme] = None  # the quantisation of Compact frames
    # 1.4: a composition subscription's layers (dicts, as CompositionState.layers); else empty.
    composition: List[dict] = dataclasses.field(default_factory=list)
    # 1.5: a root-motion subscription's motion root (skeleton index), else -1.
    root_motion_joint: int = -1


@dataclasses.dataclass
class RootMotion:
    """1.5: a frame's ground motion. translation (y 0) and yaw: since the previous frame, in
    the facing at it (what to apply to the character's capsule); position_x, position_z and
    heading: the sum since the subscription's first frame."""
    translation: Tuple[float, float, float]
    yaw: float
    position_x: float
    position_z: float
    heading: float


@dataclasses.dataclass
class FrameEvent:
    """1.5: an event the frame's interval crossed: its name, its time on its clip's time
    line, and (a composition) the layer whose clip has it."""
    name: str
    time: float
    layer: int = 0


@dataclasses.dataclass
class Frame:
    subscription_id: int
    sequence: int
    tick: int
    time_ns: int  # the server's monotonic clock at the tick's instant
    clip_time: float
    # One entry per subscription joint, in its order: local transforms in space "local" (model
    # empty), root-space matrices in space "model" (joints empty).
    joints: List[Joint]
    floats: List[float]
    model: List[ModelJoint] = dataclasses.field(default_factory=list)
    subscription: Optional[Subscription] = None  # the skeleton this frame was sampled with
    root_motion: Optional[RootMotion] = None  # 1.5: a root-motion subscription's frames
    events: List[FrameEvent] = dataclasses.field(default_factory=list)  # 1.5: crossed, in order


@dataclasses.dataclass
class CompositionState:
    """From CompositionChanged (1.4): the layers from `tick` on, as dicts in the form
    subscribe(composition=...) takes, every default filled in."""
    subscription_id: int
    tick: int
    time: float  # the composition time at that tick
    layers: List[dict]


@dataclasses.dataclass
class PlaybackState:
    """From PlaybackChanged: the playback from `tick` on."""
    subscription_id: int
    tick: int
    time: float  # seconds, before loop mapping
    rate: float
    paused: bool


def _transform(t) -> Tuple[tuple, tuple, tuple]:
    tr = t.Translation(g.Vec3.Vec3())
    r = t.Rotation(g.Quat.Quat())
    s = t.Scale(g.Vec3.Vec3())
    return ((tr.X(), tr.Y(), tr.Z()), (r.X(), r.Y(), r.Z(), r.W()), (s.X(), s.Y(), s.Z()))


def _matrix(a) -> Tuple[tuple, ...]:
    columns = [a.C0(g.Vec3.Vec3()), a.C1(g.Vec3.Vec3()), a.C2(g.Vec3.Vec3()),
               a.C3(g.Vec3.Vec3())]
    rows = [tuple(getattr(c, axis)() for c in columns) for axis in ("X", "Y", "Z")]
    return (*rows, (0.0, 0.0, 0.0, 1.0))


def _layer_to_wire(b: flatbuffers.Builder, layer: dict) -> int:
    """A layer dict (the JSON format, "clip" naming the server's clip) as a CompositionLayer."""
    unknown = set(layer) - _LAYER_KEYS
    if unknown:
        raise InbetweenError(f"unknown layer key(s) {sorted(unknown)} "
                             f"(known: {sorted(_LAYER_KEYS)})")
    if "clip" not in layer:
        raise InbetweenError("a composition layer needs a 'clip'")
    mode = layer.get("mode", "override")
    loop = layer.get("loop", "loop")
    if mode not in BLEND_MODES:
        raise InbetweenError(f"unknown blend mode '{mode}' (override or additive)")
    if loop not in LOOP_MODES:
        raise InbetweenError(f"unknown loop mode '{loop}' (clamp, loop or pingpong)")
    clip = b.CreateString(layer["clip"])
    mask = None
    if "mask" in layer:
        m = layer["mask"]
        if "root" in m:
            root = b.CreateString(m["root"])
            g.JointMask.Start(b)
            g.JointMask.AddRoot(b, root)
            mask = g.JointMask.End(b)
        else:
            joints = []
            for name, weight in m.get("joints", {}).items():
                n = b.CreateString(name)
                g.MaskJoint.Start(b)
                g.MaskJoint.AddName(b, n)
                g.MaskJoint.AddWeight(b, weight)
                joints.append(g.MaskJoint.End(b))
            g.JointMask.StartJointsVector(b, len(joints))
            for j in reversed(joints):
                b.PrependUOffsetTRelative(j)
            vector = b.EndVector()
            g.JointMask.Start(b)
            g.JointMask.AddJoints(b, vector)
            mask = g.JointMask.End(b)
    fade = None
    if "fade" in layer:
        f = layer["fade"]
        unknown = set(f) - _FADE_KEYS
        if unknown:
            raise InbetweenError(f"unknown fade key(s) {sorted(unknown)}")
        curve = f.get("curve", "linear")
        if curve not in FADE_CURVES:
            raise InbetweenError(f"unknown fade curve '{curve}' (linear or smoothstep)")
        g.LayerFade.Start(b)
        g.LayerFade.AddStart(b, f.get("start", 0.0))
        g.LayerFade.AddDuration(b, f.get("duration", 0.0))
        g.LayerFade.AddFromWeight(b, f.get("from", 0.0))
        g.LayerFade.AddToWeight(b, f.get("to", 1.0))
        g.LayerFade.AddCurve(b, FADE_CURVES[curve])
        fade = g.LayerFade.End(b)
    g.CompositionLayer.Start(b)
    g.CompositionLayer.AddClip(b, clip)
    g.CompositionLayer.AddWeight(b, layer.get("weight", 1.0))
    g.CompositionLayer.AddMode(b, BLEND_MODES[mode])
    g.CompositionLayer.AddTimeOffset(b, layer.get("time_offset", 0.0))
    g.CompositionLayer.AddRate(b, layer.get("rate", 1.0))
    g.CompositionLayer.AddLoopMode(b, LOOP_MODES[loop])
    if mask is not None:
        g.CompositionLayer.AddMask(b, mask)
    if "reference_time" in layer:
        g.CompositionLayer.AddReferenceTime(b, layer["reference_time"])
    if fade is not None:
        g.CompositionLayer.AddFade(b, fade)
    return g.CompositionLayer.End(b)


def _layer_from_wire(w) -> dict:
    layer = {"clip": (w.Clip() or b"").decode(), "weight": w.Weight(),
             "mode": _BLEND_NAMES.get(w.Mode(), "override"), "time_offset": w.TimeOffset(),
             "rate": w.Rate(), "loop": _LOOP_NAMES.get(w.LoopMode(), "loop")}
    m = w.Mask()
    if m is not None:
        if m.Root() is not None:
            layer["mask"] = {"root": m.Root().decode()}
        else:
            layer["mask"] = {"joints": {m.Joints(i).Name().decode(): m.Joints(i).Weight()
                                        for i in range(m.JointsLength())}}
    if w.ReferenceTime() is not None:
        layer["reference_time"] = w.ReferenceTime()
    f = w.Fade()
    if f is not None:
        layer["fade"] = {"start": f.Start(), "duration": f.Duration(), "from": f.FromWeight(),
                         "to": f.ToWeight(), "curve": _CURVE_NAMES.get(f.Curve(), "linear")}
    return layer


def _subscription(s) -> Subscription:
    sub = Subscription(
        id=s.SubscriptionId(), clip=(s.Clip() or b"").decode(), duration=s.Duration(),
        joint_names=[s.JointNames(i).decode() for i in range(s.JointNamesLength())],
        parents=[s.Parents(i) for i in range(s.ParentsLength())],
        joints=[s.Joints(i) for i in range(s.JointsLength())], send_hz=s.SendHz(),
        space=_SPACE_NAMES.get(s.Space(), "local"), start_time=s.StartTime(),
        float_names=[s.FloatNames(i).decode() for i in range(s.FloatNamesLength())],
        rate=s.Rate(), paused=s.Paused(), tick=s.Tick(),
        reloaded=s.Reason() != g.SubscribedReason.SubscribedReason.Subscribed)
    encoding = s.Encoding()
    if encoding not in _ENCODING_NAMES:
        raise ProtocolError(f"subscription {sub.id} uses encoding {encoding}, which this client "
                            f"does not know")
    sub.encoding = _ENCODING_NAMES[encoding]
    c = s.Composition()
    if c is not None:
        sub.composition = [_layer_from_wire(c.Layers(i)) for i in range(c.LayersLength())]
    sub.root_motion_joint = s.RootMotionJoint()
    if sub.root_motion_joint >= len(sub.joint_names):
        raise ProtocolError(f"subscription {sub.id}: root motion joint {sub.root_motion_joint} "
                            f"is not in its skeleton of {len(sub.joint_names)} joints")
    if sub.encoding == "compact":
        if sub.space != "local":
            raise ProtocolError(f"subscription {sub.id} is Compact in model space, which the "
                                f"protocol does not define")
        try:
            sub.compact = compact.read_scheme(s.Compact(), len(sub.joints))
        except compact.CompactError as error:
            raise ProtocolError(f"subscription {sub.id}: {error}") from error
    return sub


def read_subscription(subscribed) -> Subscription:
    """A generated Subscribed table as a Subscription (validated as the client does), for a
    program that receives it by other means: a recording, or a NATS reply (schema/README.md,
    "A cluster on NATS"). Raises ProtocolError when it does not hold together."""
    return _subscription(subscribed)


class FrameDecoder:
    """Decodes the PoseFrames of one subscription, whatever their encoding, and keeps what
    Compact deltas refer to: the latest compact.BASE_WINDOW decoded frames. Usable without a
    connection (a recording, a test)."""

    def __init__(self, subscription: Subscription):
        self.subscription = subscription
        self._kept: collections.deque = collections.deque(maxlen=compact.BASE_WINDOW)

    def decode(self, f) -> Frame:
        """f: a generated PoseFrame. Raises ProtocolError when it does not fit the
        subscription (the wrong number of transforms, a Compact stream that does not decode, a
        delta against a frame this decoder does not keep)."""
        sub = self.subscription
        n = len(sub.joints)

        def name(i: int) -> str:
            j = sub.joints[i]
            return sub.joint_names[j] if j < len(sub.joint_names) else ""

        joints, model = [], []
        if sub.encoding == "compact":
            for i, (t, r, s) in enumerate(self._decode_compact(f)):
                joints.append(Joint(name(i), t, r, s))
        elif sub.space == "local":
            if f.LocalLength() != n:
                raise ProtocolError(f"frame of subscription {sub.id} carries {f.LocalLength()} "
                                    f"local transforms, expected {n}")
            for i in range(n):
                t, r, s = _transform(f.Local(i))
                joints.append(Joint(name(i), t, r, s))
        else:
            if f.ModelLength() != n:
                raise ProtocolError(f"frame of subscription {sub.id} carries {f.ModelLength()} "
                                    f"model matrices, expected {n}")
            model = [ModelJoint(name(i), _matrix(f.Model(i))) for i in range(n)]
        floats = [f.Floats(i) for i in range(f.FloatsLength())]
        frame = Frame(f.SubscriptionId(), f.Sequence(), f.Tick(), f.TimeNs(), f.ClipTime(),
                      joints, floats, model, sub)
        m = f.RootMotion()
        if m is not None:
            d = m.DeltaTranslation(g.Vec3.Vec3())
            frame.root_motion = RootMotion((d.X(), d.Y(), d.Z()), m.DeltaYaw(), m.PositionX(),
                                           m.PositionZ(), m.Yaw())
        for i in range(f.EventsLength()):
            e = f.Events(i)
            frame.events.append(FrameEvent((e.Name() or b"").decode(errors="replace"), e.Time(),
                                           e.Layer()))
        return frame

    def _decode_compact(self, f):
        sub = self.subscription
        length = f.CompactLength()
        data = bytes(f.Compact(j) for j in range(length))
        base_sequence = f.CompactBase()
        base = None
        if base_sequence is not None:
            base = next((joints for seq, joints in self._kept if seq == base_sequence), None)
            if base is None:
                raise ProtocolError(
                    f"frame {f.Sequence()} of subscription {sub.id} is a delta against frame "
                    f"{base_sequence}, which this client does not keep (it keeps the latest "
                    f"{compact.BASE_WINDOW})")
        try:
            decoded = compact.decode_joints(sub.compact, data, base)
        except compact.CompactError as error:
            raise ProtocolError(f"frame {f.Sequence()} of subscription {sub.id}: {error}") \
                from error
        self._kept.append((f.Sequence(), decoded))
        return compact.dequantize(sub.compact, decoded)


class Client:
    """One connection to a server: handshake on connect, then requests and frames.

    Requests block until their answer arrives; frames that arrive meanwhile are
    kept (in order) for next_frame() and frames(). Use as a context manager to
    close the socket.
    """

    def __init__(self, server: str = "127.0.0.1:7450", timeout_s: float = 5.0,
                 client_name: str = "inbetween-python/0.2", acknowledge_compact: bool = True):
        """acknowledge_compact: send an Ack for every decoded Compact frame, so the server may
        send deltas against it (False: key frames only)."""
        host, port = parse_server(server)
        self.timeout_s = timeout_s
        try:
            self._sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as error:
            raise InbetweenError(f"cannot connect to {server}: {error}") from error
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._open = True
        self._buffer = bytearray()  # received bytes not yet parsed into messages
        self._next_request = 1
        self._pending_frames: List[Frame] = []
        self.subscriptions: Dict[int, Subscription] = {}
        self._decoders: Dict[int, FrameDecoder] = {}
        self.acknowledge_compact = acknowledge_compact
        try:
            self.welcome = self._hello(client_name)
        except BaseException:
            self.close()
            raise

    # -- context manager -------------------------------------------------------------------
    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._open = False
        try:
            self._sock.close()
        except OSError:
            pass

    @property
    def is_open(self) -> bool:
        return self._open

    # -- framing ---------------------------------------------------------------------------
    def _lost(self, why: str) -> ConnectionLost:
        self.close()
        return ConnectionLost(why)

    def _fill(self, deadline: float) -> None:
        """Appends whatever the socket holds to the buffer, waiting until deadline for it."""
        if not self._open:
            raise ConnectionLost("the connection is closed")
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([self._sock], [], [], left)[0]:
            raise Timeout(f"nothing from the server within {self.timeout_s} s")
        try:
            chunk = self._sock.recv(1 << 20)
        except socket.timeout:
            raise Timeout(f"nothing from the server within {self.timeout_s} s")
        except OSError as error:
            raise self._lost(f"the connection was lost: {error}") from error
        if not chunk:
            raise self._lost("the server closed the connection")
        self._buffer += chunk

    def _send(self, builder: flatbuffers.Builder, message_type: int, message: int,
              request_id: int = 0) -> None:
        g.Envelope.Start(builder)
        g.Envelope.AddRequestId(builder, request_id)
        g.Envelope.AddMessageType(builder, message_type)
        g.Envelope.AddMessage(builder, message)
        envelope = g.Envelope.End(builder)
        builder.FinishSizePrefixed(envelope, file_identifier=FILE_IDENTIFIER)
        if not self._open:
            raise ConnectionLost("the connection is closed")
        try:
            self._sock.sendall(builder.Output())
        except OSError as error:
            raise self._lost(f"the connection was lost: {error}") from error

    def _receive(self, deadline: float):
        """Reads one message by deadline; returns (request_id, message_type, table). A Timeout
        leaves a partly received message in the buffer for the next call."""
        while len(self._buffer) < 4:
            self._fill(deadline)
        (size,) = struct.unpack_from("<I", self._buffer)
        if size > MAX_MESSAGE_BYTES:
            raise self._lost(f"message of {size} bytes exceeds the client's maximum of "
                             f"{MAX_MESSAGE_BYTES}")
        if size < 8:
            raise self._lost(f"message of {size} bytes is too short for an envelope")
        while len(self._buffer) < 4 + size:
            self._fill(deadline)
        body = bytes(self._buffer[4:4 + size])
        del self._buffer[:4 + size]
        # Python's FlatBuffers runtime has no Verifier: check the identifier, then let any
        # out-of-bounds read surface as a ProtocolError instead of a crash.
        if body[4:8] != FILE_IDENTIFIER:
            raise self._lost(f"message lacks the INBT identifier (got {body[4:8]!r})")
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
            try:
                rid, mtype, table = self._receive(deadline)
            except Timeout:
                raise Timeout(f"no answer to request {request_id} within {self.timeout_s} s")
            if rid == 0 and self._unsolicited(mtype, table):
                continue
            if mtype == g.Message.Message.Error and rid == request_id:
                # A refused request (a ChangePlayback or ChangeComposition names its
                # subscription) leaves the subscription as it was.
                self._raise_error(table, ends_subscription=False)
            if rid == request_id:
                if mtype != expected:
                    raise ProtocolError(
                        f"expected {_MESSAGE_NAMES.get(expected)} in answer to request "
                        f"{request_id}, got {_MESSAGE_NAMES.get(mtype, mtype)}")
                return table

    def _unsolicited(self, mtype, table) -> bool:
        """Handles a message the server sent unasked: frames are queued, a reload's Subscribed
        replaces its subscription, an Error is raised. False for anything else."""
        if mtype == g.Message.Message.PoseFrame:
            frame = self._decode_frame(table)
            if frame is not None:
                self._pending_frames.append(frame)
            return True
        if mtype == g.Message.Message.Subscribed:
            s = g.Subscribed.Subscribed()
            s.Init(table.Bytes, table.Pos)
            self._add_subscription(_subscription(s))
            return True
        if mtype == g.Message.Message.Error:
            self._raise_error(table)
        return False

    def _raise_error(self, table, ends_subscription: bool = True) -> None:
        error = g.Error.Error()
        error.Init(table.Bytes, table.Pos)
        message = error.Message()
        if error.SubscriptionId() and ends_subscription:
            self.subscriptions.pop(error.SubscriptionId(), None)
        if error.Fatal():
            self.close()
        raise ServerError(error.Code(), message.decode() if message else "", error.Fatal(),
                          error.SubscriptionId())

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

    def subscribe(self, clip: Optional[str] = None, rate: float = 1.0, start_time: float = 0.0,
                  loop: str = "loop", space: str = "local",
                  joints: Optional[Sequence[str]] = None, send_hz: float = 0.0,
                  paused: bool = False, encoding: str = "float32",
                  composition: Optional[Sequence[dict]] = None,
                  root_motion: Optional[str] = None) -> Subscription:
        """encoding: "float32" or "compact" (protocol 1.3, space "local" only); a server
        older than 1.3 sends float32 whatever was asked, as Subscription.encoding says.

        composition (protocol 1.4): a list of layers instead of a clip, each a dict as in the
        JSON of `inbetween sample --composition` with "clip" (a full clip name, every layer's
        of one file) for "animation": {"clip": "DemoRig/wave", "weight": 0.3, "mode":
        "additive", "time_offset": 0.1, "rate": 1.0, "loop": "loop", "mask": {"root": JOINT}
        or {"joints": {JOINT: WEIGHT}}, "reference_time": T, "fade": {"start", "duration",
        "from", "to", "curve"}}. rate, start_time and paused then drive the composition's
        time, which Frame.clip_time reports.

        root_motion (protocol 1.5): stream the motion root in place and its ground motion in
        Frame.root_motion; the joint's name, or "" for the one the server chooses (the
        highest joint the clip translates)."""
        if clip is None and not composition:
            raise InbetweenError("subscribe needs a clip or a composition")
        if loop not in LOOP_MODES:
            raise InbetweenError(f"unknown loop mode '{loop}' (clamp, loop or pingpong)")
        if space not in SPACES:
            raise InbetweenError(f"unknown space '{space}' (local or model)")
        if encoding not in ENCODINGS:
            raise InbetweenError(f"unknown encoding '{encoding}' (float32 or compact)")
        b = flatbuffers.Builder(256)
        clip_offset = b.CreateString(clip) if not composition else None
        composition_offset = None
        if composition:
            layers = [_layer_to_wire(b, layer) for layer in composition]
            g.Composition.StartLayersVector(b, len(layers))
            for layer in reversed(layers):
                b.PrependUOffsetTRelative(layer)
            vector = b.EndVector()
            g.Composition.Start(b)
            g.Composition.AddLayers(b, vector)
            composition_offset = g.Composition.End(b)
        root_motion_offset = None
        if root_motion is not None:
            joint_offset = b.CreateString(root_motion) if root_motion else None
            g.RootMotionRequest.Start(b)
            if joint_offset is not None:
                g.RootMotionRequest.AddJoint(b, joint_offset)
            root_motion_offset = g.RootMotionRequest.End(b)
        joints_offset = None
        if joints:
            names = [b.CreateString(j) for j in joints]
            g.Subscribe.StartJointsVector(b, len(names))
            for name in reversed(names):
                b.PrependUOffsetTRelative(name)
            joints_offset = b.EndVector()
        g.Subscribe.Start(b)
        if clip_offset is not None:
            g.Subscribe.AddClip(b, clip_offset)
        if composition_offset is not None:
            g.Subscribe.AddComposition(b, composition_offset)
        if root_motion_offset is not None:
            g.Subscribe.AddRootMotion(b, root_motion_offset)
        g.Subscribe.AddRate(b, rate)
        g.Subscribe.AddStartTime(b, start_time)
        g.Subscribe.AddLoopMode(b, LOOP_MODES[loop])
        g.Subscribe.AddSpace(b, SPACES[space])
        if joints_offset is not None:
            g.Subscribe.AddJoints(b, joints_offset)
        g.Subscribe.AddSendHz(b, send_hz)
        g.Subscribe.AddPaused(b, paused)
        if encoding != "float32":
            g.Subscribe.AddEncoding(b, ENCODINGS[encoding])
        table = self._request(b, g.Message.Message.Subscribe, g.Subscribe.End(b),
                              g.Message.Message.Subscribed)
        s = g.Subscribed.Subscribed()
        s.Init(table.Bytes, table.Pos)
        sub = _subscription(s)
        self._add_subscription(sub)
        return sub

    def _add_subscription(self, sub: Subscription) -> None:
        # A reload starts a new decoder: the new skeleton's frames never refer to the old ones.
        self.subscriptions[sub.id] = sub
        self._decoders[sub.id] = FrameDecoder(sub)

    def change_playback(self, subscription_id: int, paused: Optional[bool] = None,
                        seek_time: Optional[float] = None,
                        rate: Optional[float] = None) -> PlaybackState:
        """Pauses or resumes, seeks (clip seconds, before loop mapping) and sets the rate from
        the next tick on; a field left None keeps its value. The server applies seek, rate,
        paused in that order and refuses a request that changes nothing."""
        b = flatbuffers.Builder(64)
        g.ChangePlayback.Start(b)
        g.ChangePlayback.AddSubscriptionId(b, subscription_id)
        # Optional scalars: present only when given (the generated Add* always writes).
        if paused is not None:
            g.ChangePlayback.AddPaused(b, paused)
        if seek_time is not None:
            g.ChangePlayback.AddSeekTime(b, seek_time)
        if rate is not None:
            g.ChangePlayback.AddRate(b, rate)
        table = self._request(b, g.Message.Message.ChangePlayback, g.ChangePlayback.End(b),
                              g.Message.Message.PlaybackChanged)
        p = g.PlaybackChanged.PlaybackChanged()
        p.Init(table.Bytes, table.Pos)
        return PlaybackState(p.SubscriptionId(), p.Tick(), p.Time(), p.Rate(), p.Paused())

    def change_composition(self, subscription_id: int,
                           set_weight: Optional[Tuple[int, float]] = None,
                           add_layer: Optional[dict] = None,
                           remove_layer: Optional[int] = None,
                           crossfade_to: Optional[dict] = None, duration: float = 0.0,
                           curve: str = "linear", restart: bool = False) -> CompositionState:
        """Changes a composition subscription from the next tick on (protocol 1.4), exactly
        one of: set_weight=(LAYER, WEIGHT), add_layer=LAYER, remove_layer=LAYER_INDEX, or
        crossfade_to=LAYER over duration seconds (curve "linear" or "smoothstep"; restart: the
        clip starts at the layer's time_offset when the fade starts). Layers are dicts as
        subscribe(composition=...) takes; indices are 0-based in the order the last
        CompositionState (or Subscription.composition) lists."""
        given = [x is not None for x in (set_weight, add_layer, remove_layer, crossfade_to)]
        if sum(given) != 1:
            raise InbetweenError("change_composition takes exactly one of set_weight, "
                                 "add_layer, remove_layer and crossfade_to")
        if curve not in FADE_CURVES:
            raise InbetweenError(f"unknown fade curve '{curve}' (linear or smoothstep)")
        b = flatbuffers.Builder(256)
        kinds = g.CompositionChange.CompositionChange
        if set_weight is not None:
            g.SetLayerWeight.Start(b)
            g.SetLayerWeight.AddLayer(b, set_weight[0])
            g.SetLayerWeight.AddWeight(b, set_weight[1])
            kind, change = kinds.SetLayerWeight, g.SetLayerWeight.End(b)
        elif add_layer is not None:
            layer = _layer_to_wire(b, add_layer)
            g.AddLayer.Start(b)
            g.AddLayer.AddLayer(b, layer)
            kind, change = kinds.AddLayer, g.AddLayer.End(b)
        elif remove_layer is not None:
            g.RemoveLayer.Start(b)
            g.RemoveLayer.AddLayer(b, remove_layer)
            kind, change = kinds.RemoveLayer, g.RemoveLayer.End(b)
        else:
            layer = _layer_to_wire(b, crossfade_to)
            g.CrossfadeTo.Start(b)
            g.CrossfadeTo.AddLayer(b, layer)
            g.CrossfadeTo.AddDuration(b, duration)
            g.CrossfadeTo.AddCurve(b, FADE_CURVES[curve])
            g.CrossfadeTo.AddRestart(b, restart)
            kind, change = kinds.CrossfadeTo, g.CrossfadeTo.End(b)
        g.ChangeComposition.Start(b)
        g.ChangeComposition.AddSubscriptionId(b, subscription_id)
        g.ChangeComposition.AddChangeType(b, kind)
        g.ChangeComposition.AddChange(b, change)
        table = self._request(b, g.Message.Message.ChangeComposition,
                              g.ChangeComposition.End(b), g.Message.Message.CompositionChanged)
        c = g.CompositionChanged.CompositionChanged()
        c.Init(table.Bytes, table.Pos)
        return CompositionState(c.SubscriptionId(), c.Tick(), c.Time(),
                                [_layer_from_wire(c.Layers(i)) for i in range(c.LayersLength())])

    def unsubscribe(self, subscription_id: int) -> None:
        b = flatbuffers.Builder(64)
        g.Unsubscribe.Start(b)
        g.Unsubscribe.AddSubscriptionId(b, subscription_id)
        self._request(b, g.Message.Message.Unsubscribe, g.Unsubscribe.End(b),
                      g.Message.Message.Unsubscribed)
        self.subscriptions.pop(subscription_id, None)
        self._decoders.pop(subscription_id, None)
        # Frames that arrived before the answer are dropped too: none is handed out after this.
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
    def _decode_frame(self, table) -> Optional[Frame]:
        f = g.PoseFrame.PoseFrame()
        f.Init(table.Bytes, table.Pos)
        decoder = self._decoders.get(f.SubscriptionId())
        # Frames of a subscription this client ended are none of its business any more.
        if decoder is None:
            return None
        try:
            frame = decoder.decode(f)
        except ProtocolError as error:
            raise self._lost(str(error)) from error
        if decoder.subscription.encoding == "compact" and self.acknowledge_compact:
            self._acknowledge(frame.subscription_id, frame.sequence)
        return frame

    def _acknowledge(self, subscription_id: int, sequence: int) -> None:
        """Ack (1.3, request id 0, not answered): the server may base deltas on this frame."""
        b = flatbuffers.Builder(64)
        g.Ack.Start(b)
        g.Ack.AddSubscriptionId(b, subscription_id)
        g.Ack.AddSequence(b, sequence)
        self._send(b, g.Message.Message.Ack, g.Ack.End(b))

    def next_frame(self, timeout_s: Optional[float] = None) -> Frame:
        """The next frame of any subscription, waiting at most timeout_s (default: the
        client's timeout). Raises Timeout, ServerError (an error the server sent, fatal or not;
        one naming a subscription ends it) or ConnectionLost."""
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while not self._pending_frames:
            rid, mtype, table = self._receive(deadline)
            if rid == 0:
                self._unsolicited(mtype, table)
        return self._pending_frames.pop(0)

    def frames(self, count: Optional[int] = None) -> Iterator[Frame]:
        """Yields pose frames as they arrive: count of them, or forever when count is None.
        Each one is awaited for at most the client's timeout."""
        if count is not None and count < 0:
            raise InbetweenError(f"count must be 0 or more, got {count}")
        produced = 0
        while count is None or produced < count:
            yield self.next_frame()
            produced += 1


class ReconnectingClient:
    """A client that survives a lost connection, as the C++ ReconnectingClient does: when the
    server goes away (restart, network cut, fatal error) it reconnects with exponential
    back-off and subscribes again to everything it was subscribed to, each subscription resuming
    at the clip time its last frame showed. Callers keep stable handles; the server's
    subscription ids change underneath.

    The first connection must succeed: a wrong address fails at once instead of retrying."""

    @dataclasses.dataclass
    class _Entry:
        options: dict
        server_id: int
        last_clip_time: Optional[float] = None

    def __init__(self, server: str, timeout_s: float = 5.0, initial_backoff_s: float = 0.05,
                 max_backoff_s: float = 2.0, max_attempts: int = 0,
                 client_name: str = "inbetween-python/0.2"):
        parse_server(server)  # a malformed address fails here, before any attempt
        self.server = server
        self.timeout_s = timeout_s
        self.initial_backoff_s = initial_backoff_s
        self.max_backoff_s = max_backoff_s
        self.max_attempts = max_attempts  # failed attempts in a row before giving up; 0: never
        self._client_name = client_name
        self.client = Client(server, timeout_s, client_name)
        self._subscriptions: Dict[int, ReconnectingClient._Entry] = {}
        self._next_handle = 1
        self.reconnects = 0

    def __enter__(self) -> "ReconnectingClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.client.close()

    def subscribe(self, clip: str, **options) -> int:
        """Client.subscribe's arguments; remembers them to repeat after a reconnect. Returns
        a handle."""
        sub = self.client.subscribe(clip, **options)
        handle = self._next_handle
        self._next_handle += 1
        self._subscriptions[handle] = self._Entry(dict(options, clip=clip), sub.id)
        return handle

    def unsubscribe(self, handle: int) -> None:
        entry = self._subscriptions.pop(handle, None)
        if entry is None:
            raise InbetweenError(f"no subscription with handle {handle}")
        if self.client.is_open:  # nothing to undo on a dead connection
            self.client.unsubscribe(entry.server_id)

    def _repair(self, deadline: float) -> None:
        backoff = self.initial_backoff_s
        last_error = "the connection was lost"
        attempt = 0
        while True:
            attempt += 1
            if self.max_attempts > 0 and attempt > self.max_attempts:
                raise InbetweenError(f"gave up reconnecting to {self.server} after "
                                     f"{self.max_attempts} attempts: {last_error}")
            if time.monotonic() >= deadline:
                raise InbetweenError(f"could not reconnect to {self.server} in time: "
                                     f"{last_error}")
            try:
                client = Client(self.server, max(0.05, min(self.timeout_s,
                                                           deadline - time.monotonic())),
                                self._client_name)
                client.timeout_s = self.timeout_s
                self.client = client
                for entry in self._subscriptions.values():
                    options = dict(entry.options)
                    # Resume where the stream stopped rather than at the original start.
                    if entry.last_clip_time is not None:
                        options["start_time"] = entry.last_clip_time
                    clip = options.pop("clip")
                    entry.server_id = client.subscribe(clip, **options).id
                self.reconnects += 1
                return
            except ServerError as error:
                if self.client.is_open:
                    raise  # refused: retrying will not help
                last_error = str(error)
            except (ConnectionLost, Timeout) as error:
                last_error = str(error)
            except InbetweenError as error:  # cannot connect (yet)
                last_error = str(error)
            time.sleep(max(0.0, min(backoff, deadline - time.monotonic())))
            backoff = min(backoff * 2, self.max_backoff_s)

    def next_frame(self, timeout_s: Optional[float] = None) -> Tuple[int, Frame]:
        """(handle, frame) of the next frame of any subscription. A lost connection is repaired
        on the way, within timeout_s (default: the client's timeout). Raises on timeout, on a
        subscription ended by the server, or when reconnecting gave up."""
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while True:
            if not self.client.is_open:
                self._repair(deadline)
            try:
                frame = self.client.next_frame(max(0.0, deadline - time.monotonic()))
            except ConnectionLost:
                continue  # repair and go on
            except ServerError:
                if not self.client.is_open:
                    continue  # a fatal error (the server shutting down): repair and go on
                raise
            for handle, entry in self._subscriptions.items():
                if entry.server_id == frame.subscription_id:
                    entry.last_clip_time = frame.clip_time
                    return handle, frame
            # A frame of a subscription no longer tracked (unsubscribed meanwhile): skip it.
