"""python3 -m inbetween_client list|watch — the same options and output as `inbetween client
list|watch` (tools/client_command.cpp); tests/python/test_client.py diffs the two."""

import argparse
import json
import math
import struct
import sys

from .client import Client, InbetweenError, ReconnectingClient, parse_server


def _format_float(value: float) -> str:
    # The shortest text that reads back as the same float32, as the C++ client prints (to_chars).
    for digits in range(6, 10):
        text = f"{value:.{digits}g}"
        if struct.unpack("<f", struct.pack("<f", float(text)))[0] == value:
            return text
    return repr(value)


def _f32(values):
    # float32 values as the double their shortest text reads as, so json prints "0.1".
    return [float(_format_float(v)) for v in values]


def frame_json(clip: str, frame) -> str:
    """tools/frame_json.h's frame_json_line: joints in the subscription's order, a local
    transform or (model space) the Affine's four columns of three each."""
    if frame.model:
        joints = [{"name": m.name,
                   "matrix": [_f32([m.matrix[r][c] for r in range(3)]) for c in range(4)]}
                  for m in frame.model]
    else:
        joints = [{"name": j.name, "translation": _f32(j.translation),
                   "rotation": _f32(j.rotation), "scale": _f32(j.scale)} for j in frame.joints]
    names = frame.subscription.float_names if frame.subscription else []
    return json.dumps({
        "clip": clip, "sequence": frame.sequence, "clip_time": frame.clip_time,
        "joints": joints, "tick": frame.tick, "time_ns": frame.time_ns,
        "floats": dict(zip(names, _f32(frame.floats)))},
        separators=(",", ":"), ensure_ascii=False)


def _local_change(a, b) -> float:
    # frame_json.h's rough figure: the rotation's angle plus the translation's and the scale's
    # change.
    dot = min(1.0, abs(sum(x * y for x, y in zip(a.rotation, b.rotation))))
    return (2.0 * math.acos(dot) + math.dist(a.translation, b.translation) +
            math.dist(a.scale, b.scale))


def _model_change(a, b) -> float:
    return sum(math.dist([a.matrix[r][c] for r in range(3)], [b.matrix[r][c] for r in range(3)])
               for c in range(4))


def _most_changed(now, before, change) -> int:
    # The first joint that changed most; 0 when there is nothing to compare with.
    if len(before) != len(now):
        return 0
    best, most = 0, -1.0
    for k, (a, b) in enumerate(zip(now, before)):
        c = change(a, b)
        if c > most:
            best, most = k, c
    return best


class FramePrinter:
    """frame_json.h's FramePrinter: JSON, or a text line showing the joint that moved most since
    the previous frame (every joint of a --joints subset), so one printer serves one stream."""

    def __init__(self, as_json: bool):
        self.as_json = as_json
        self._previous = []

    def line(self, clip: str, frame) -> str:
        if self.as_json:
            return frame_json(clip, frame)
        joints = frame.model or frame.joints
        text = (f"{clip}  seq {frame.sequence}  tick {frame.tick}  clip {frame.clip_time:.3f} s  "
                f"{len(joints)} joints")
        skeleton = len(frame.subscription.joint_names) if frame.subscription else len(joints)
        if len(joints) < skeleton:
            shown = range(len(joints))
        elif joints:
            change = _model_change if frame.model else _local_change
            first = _most_changed(joints, self._previous, change)
            shown = range(first, first + 1)
        else:
            shown = range(0)
        for k in shown:
            if frame.model:
                m = joints[k].matrix
                text += f"  {joints[k].name} p({m[0][3]:.3f}, {m[1][3]:.3f}, {m[2][3]:.3f})"
            else:
                t, r = joints[k].translation, joints[k].rotation
                text += (f"  {joints[k].name} t({t[0]:.3f}, {t[1]:.3f}, {t[2]:.3f}) "
                         f"r({r[0]:.3f}, {r[1]:.3f}, {r[2]:.3f}, {r[3]:.3f})")
        if frame.floats:
            names = frame.subscription.float_names if frame.subscription else []
            text += "  floats" + "".join(f" {name}={value:.3f}"
                                         for name, value in zip(names, frame.floats))
        self._previous = joints
        return text


def _count(text: str) -> int:
    try:
        count = int(text)
    except ValueError:
        count = -1
    if count < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number of frames (0: until "
                                         f"interrupted), got '{text}'")
    return count


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got '{text}'")
    return value


def _print_frames(args, next_frame) -> None:
    """Prints frames until --count of them (forever at 0), as print_frames in C++ does."""
    printer = FramePrinter(args.json)
    printed = 0
    while args.count == 0 or printed < args.count:
        clip, frame = next_frame()
        print(printer.line(clip, frame), flush=True)
        printed += 1


def _watch(args) -> None:
    options = {"loop": args.loop, "rate": args.rate, "space": args.space,
               "joints": [name for name in (args.joints or "").split(",") if name],
               "encoding": args.encoding}
    if not args.reconnect:
        with Client(args.server, timeout_s=args.timeout,
                    client_name="inbetween-client-python") as client:
            sub = client.subscribe(args.clip, **options)
            _print_frames(args, lambda: (sub.clip, client.next_frame(args.timeout)))
            # Polite, not required: the server ends the subscription when the connection closes.
            client.unsubscribe(sub.id)
        return
    with ReconnectingClient(args.server, timeout_s=args.timeout,
                            client_name="inbetween-client-python") as client:
        handle = client.subscribe(args.clip, **options)
        reconnects = 0

        def next_frame():
            nonlocal reconnects
            _, frame = client.next_frame(args.timeout)
            if client.reconnects != reconnects:
                reconnects = client.reconnects
                print(f"inbetween_client: the connection was lost; reconnected to "
                      f"{args.server} ({reconnects})", file=sys.stderr, flush=True)
            return frame.subscription.clip, frame

        _print_frames(args, next_frame)
        client.unsubscribe(handle)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m inbetween_client",
                                     description="Client of the Inbetween pose server")
    commands = parser.add_subparsers(dest="command", required=True)
    list_parser = commands.add_parser("list", help="print every clip: name, duration, joints")
    list_parser.add_argument("--server", default="127.0.0.1:7450", help="HOST:PORT")
    list_parser.add_argument("--timeout", type=_positive, default=5.0,
                             help="seconds to wait for the server")
    watch_parser = commands.add_parser("watch", help="subscribe to a clip and print its frames")
    watch_parser.add_argument("clip", help="clip name, as `list` prints it")
    watch_parser.add_argument("--server", default="127.0.0.1:7450", help="HOST:PORT")
    watch_parser.add_argument("--count", type=_count, default=0,
                              help="frames to print (0: until interrupted)")
    watch_parser.add_argument("--json", action="store_true", help="one JSON object per line")
    watch_parser.add_argument("--loop", default="loop", help="clamp, loop or pingpong")
    watch_parser.add_argument("--rate", type=float, default=1.0, help="playback rate")
    watch_parser.add_argument("--timeout", type=_positive, default=5.0,
                              help="seconds to wait for the server and for each frame")
    watch_parser.add_argument("--reconnect", action="store_true",
                              help="reconnect to a lost server and resume the clip where it was")
    watch_parser.add_argument("--space", choices=["local", "model"], default="local",
                              help="local (each joint relative to its parent) or model "
                                   "(relative to the root)")
    watch_parser.add_argument("--joints", default="",
                              help="comma-separated joint names to stream (default: every "
                                   "joint); the text line then shows each of them")
    watch_parser.add_argument("--encoding", choices=["float32", "compact"], default="float32",
                              help="float32, or compact (quantised, protocol 1.3, local space "
                                   "only): how the server sends the joints; what is printed "
                                   "is decoded either way")
    args = parser.parse_args(argv)

    try:
        parse_server(args.server)  # a malformed address is refused before connecting
        if args.command == "list":
            with Client(args.server, timeout_s=args.timeout,
                        client_name="inbetween-client-python") as client:
                clips = client.list_clips()
                if not clips:
                    # Not on stdout, which stays one clip per line for scripts.
                    print(f"inbetween_client: the server at {args.server} serves no clips",
                          file=sys.stderr)
                for clip in clips:
                    print(f"{clip.name}\t{_format_float(clip.duration)}\t{clip.joint_count}\t"
                          f"{clip.float_count}")
            return 0
        _watch(args)
    except InbetweenError as error:
        print(f"inbetween_client: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `… | head`: the reader has gone, which is no error
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
