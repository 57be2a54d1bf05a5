"""The bandwidth of one demo-walk character from the real server, with deltas and without.

Starts `inbetween serve` (60 Hz) and, each through a recording proxy, watches DemoRig/walk for
600 frames twice: with the C++ client, which acknowledges every frame (so the server sends
deltas), and with the Python client told not to (key frames only). Prints the PoseFrame bytes as
the server sent them, size prefixes included (schema/README.md's sizes table quotes them).

    PYTHONPATH=BUILD/python INBETWEEN_BIN=BUILD/tools/inbetween \\
        /usr/bin/python3 tests/python/measure_compact_bandwidth.py
"""

import os
import struct
import subprocess
import sys

os.environ.setdefault("INBETWEEN_COMPACT_STREAM_DIR", "")  # test_compact reads it at import
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_compact import RecordingProxy  # noqa: E402
from inbetween_client import Client  # noqa: E402
from inbetween_client import _generated as g  # noqa: E402

FRAMES = 600
TICK_HZ = 60.0


def pose_frames(data: bytes):
    """(bytes with prefix, compact_base or None, sequence) of each PoseFrame in data."""
    out, at = [], 0
    while at + 4 <= len(data):
        (size,) = struct.unpack_from("<I", data, at)
        if at + 4 + size > len(data):
            break
        envelope = g.Envelope.Envelope.GetRootAs(data[at + 4:at + 4 + size], 0)
        if envelope.MessageType() == g.Message.Message.PoseFrame:
            f = g.PoseFrame.PoseFrame()
            table = envelope.Message()
            f.Init(table.Bytes, table.Pos)
            out.append((4 + size, f.CompactBase(), f.Sequence()))
        at += 4 + size
    return out[:FRAMES]


def report(name, frames):
    total = sum(size for size, _, _ in frames)
    deltas = [(size, seq - base) for size, base, seq in frames if base is not None]
    keys = [size for size, base, _ in frames if base is None]
    line = (f"{name}: {len(frames)} frames, {total / len(frames):.1f} bytes a frame, "
            f"{total * 8 * TICK_HZ / len(frames) / 1000:.1f} kbit/s at {TICK_HZ:g} Hz; "
            f"{len(keys)} key frames ({sum(keys) / max(1, len(keys)):.1f} bytes)")
    if deltas:
        line += (f", {len(deltas)} deltas ({sum(s for s, _ in deltas) / len(deltas):.1f} bytes, "
                 f"base {sum(b for _, b in deltas) / len(deltas):.2f} frames back on average)")
    print(line)


def main():
    inbetween = os.environ["INBETWEEN_BIN"]
    server = subprocess.Popen([inbetween, "serve", "--listen", "127.0.0.1:0", "--tick-hz",
                               str(TICK_HZ), "--log-level", "warn"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        address = server.stdout.readline().split("listening on ")[1].split()[0]
        proxy = RecordingProxy(address)
        try:
            subprocess.run([inbetween, "client", "watch", "DemoRig/walk", "--server",
                            proxy.address, "--count", str(FRAMES), "--json", "--encoding",
                            "compact"], check=True, capture_output=True, timeout=60)
        finally:
            proxy.close()
        acknowledged = pose_frames(bytes(proxy.recorded))
        proxy = RecordingProxy(address)
        try:
            with Client(proxy.address, acknowledge_compact=False) as client:
                client.subscribe("DemoRig/walk", encoding="compact")
                for _ in range(FRAMES):
                    client.next_frame()
        finally:
            proxy.close()
        key_frames_only = pose_frames(bytes(proxy.recorded))
    finally:
        server.terminate()
        server.communicate(timeout=30)
    report("acknowledged (deltas)", acknowledged)
    report("not acknowledged (key frames only)", key_frames_only)


if __name__ == "__main__":
    main()
