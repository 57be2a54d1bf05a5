"""Imports the FlatBuffers code that flatc generates from schema/inbetween.fbs.

Nothing generated is committed: the build (scripts/run, scripts/test) runs
`flatc --python` into BUILD_DIR/python, next to a copy of this package, so
`PYTHONPATH=BUILD_DIR/python python3 -m inbetween_client …` finds both. The
runtime library is Debian's python3-flatbuffers, which only the system
interpreter (/usr/bin/python3) sees.
"""

try:
    import flatbuffers  # noqa: F401
except ImportError as error:  # pragma: no cover - depends on the machine
    raise ImportError(
        "inbetween_client needs the FlatBuffers Python runtime: install Debian's "
        "python3-flatbuffers and run /usr/bin/python3") from error

try:
    from inbetween.protocol import (  # noqa: F401
        ChangePlayback, ClipInfo, ClipList, Envelope, Error, ErrorCode, Hello,
        ListClips, LoopMode, Message, Ping, Pong, PoseFrame, Space, Subscribe,
        Subscribed, Unsubscribe, Unsubscribed, Welcome, PlaybackChanged,
        ServerStats, SubscribedReason, Vec3, Quat, Ack, CompactLayout, Encoding,
        # 1.4: compositions
        Composition, CompositionLayer, JointMask, MaskJoint, LayerFade, BlendMode, FadeCurve,
        ChangeComposition, CompositionChange, SetLayerWeight, AddLayer, RemoveLayer,
        CrossfadeTo, CompositionChanged,
        # 1.5: root motion and events
        RootMotionRequest, RootMotion, FrameEvent)
except ImportError as error:  # pragma: no cover - depends on the build
    raise ImportError(
        "the generated protocol code (package inbetween.protocol) was not found: "
        "build the project (scripts/test or scripts/run) and put BUILD_DIR/python "
        "on PYTHONPATH") from error
