#!/usr/bin/python3
# Writes the seed corpus fuzz/corpus/envelope: one envelope per client and server message kind and a
# whole client session. Needs the Python code flatc generates from schema/inbetween.fbs:
#   flatc --python -o /tmp/fb schema/inbetween.fbs && PYTHONPATH=/tmp/fb fuzz/make_envelope_seeds.py fuzz/corpus/envelope
import struct, sys, os
import flatbuffers
from inbetween.protocol import Envelope, Hello, ListClips, Subscribe, ChangePlayback, Unsubscribe, Ping, Message, PoseFrame, Error, ClipList, ClipInfo
out = sys.argv[1]
def env(rid, mtype, build_msg):
    b = flatbuffers.Builder(256)
    m = build_msg(b)
    Envelope.Start(b); Envelope.AddRequestId(b, rid); Envelope.AddMessageType(b, mtype); Envelope.AddMessage(b, m)
    e = Envelope.End(b)
    b.FinishSizePrefixed(e, file_identifier=b"INBT")
    return bytes(b.Output())
def hello(b):
    n = b.CreateString("fuzz-seed")
    Hello.Start(b); Hello.AddProtocolMajor(b, 1); Hello.AddProtocolMinor(b, 1); Hello.AddClientName(b, n); return Hello.End(b)
def listclips(b):
    ListClips.Start(b); return ListClips.End(b)
def subscribe(b):
    c = b.CreateString("DemoRig/walk")
    names = [b.CreateString(s) for s in ("hips", "spine")]
    Subscribe.StartJointsVector(b, len(names))
    for n in reversed(names): b.PrependUOffsetTRelative(n)
    j = b.EndVector()
    Subscribe.Start(b); Subscribe.AddClip(b, c); Subscribe.AddRate(b, 1.5); Subscribe.AddStartTime(b, 0.25)
    Subscribe.AddLoopMode(b, 2); Subscribe.AddSpace(b, 1); Subscribe.AddJoints(b, j); Subscribe.AddSendHz(b, 30.0)
    return Subscribe.End(b)
def change(b):
    ChangePlayback.Start(b); ChangePlayback.AddSubscriptionId(b, 1); ChangePlayback.AddPaused(b, True)
    ChangePlayback.AddSeekTime(b, 0.5); ChangePlayback.AddRate(b, -1.0); return ChangePlayback.End(b)
def unsub(b):
    Unsubscribe.Start(b); Unsubscribe.AddSubscriptionId(b, 1); return Unsubscribe.End(b)
def ping(b):
    Ping.Start(b); Ping.AddClientTimeNs(b, 123456789); return Ping.End(b)
def frame(b):
    PoseFrame.StartFloatsVector(b, 3)
    for v in (0.5, 0.25, 1.0): b.PrependFloat32(v)
    f = b.EndVector()
    PoseFrame.Start(b); PoseFrame.AddSubscriptionId(b, 1); PoseFrame.AddSequence(b, 7); PoseFrame.AddFloats(b, f)
    return PoseFrame.End(b)
def error(b):
    s = b.CreateString("clip 'x' is unknown")
    Error.Start(b); Error.AddCode(b, 9); Error.AddMessage(b, s); return Error.End(b)
def cliplist(b):
    n = b.CreateString("DemoRig/walk")
    ClipInfo.Start(b); ClipInfo.AddName(b, n); ClipInfo.AddDuration(b, 1.0); ClipInfo.AddJointCount(b, 58); i = ClipInfo.End(b)
    ClipList.StartClipsVector(b, 1); b.PrependUOffsetTRelative(i); v = b.EndVector()
    ClipList.Start(b); ClipList.AddClips(b, v); return ClipList.End(b)
M = Message.Message
msgs = {
 "hello": env(1, M.Hello, hello), "list_clips": env(2, M.ListClips, listclips),
 "subscribe": env(3, M.Subscribe, subscribe), "change_playback": env(4, M.ChangePlayback, change),
 "unsubscribe": env(5, M.Unsubscribe, unsub), "ping": env(6, M.Ping, ping),
 "pose_frame": env(0, M.PoseFrame, frame), "error": env(7, M.Error, error), "clip_list": env(2, M.ClipList, cliplist),
}
os.makedirs(out, exist_ok=True)
for k, v in msgs.items():
    open(os.path.join(out, k + ".bin"), "wb").write(v)
# A whole session: every request, one after the other, as a client sends them.
open(os.path.join(out, "session.bin"), "wb").write(b"".join(msgs[k] for k in ("hello", "list_clips", "subscribe", "change_playback", "ping", "unsubscribe")))
