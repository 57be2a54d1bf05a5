"""python3 -m inbetween_client list|watch — the same output as `inbetween client list|watch`."""

import argparse
import json
import sys

from .client import Client, InbetweenError


def _format_float(value: float) -> str:
    # The shortest text that reads back as the same float32, like the C++ client prints.
    import struct
    for digits in range(6, 10):
        text = f"{value:.{digits}g}"
        if struct.unpack("<f", struct.pack("<f", float(text)))[0] == value:
            return text
    return repr(value)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m inbetween_client",
                                     description="Client of the Inbetween pose server")
    commands = parser.add_subparsers(dest="command", required=True)
    list_parser = commands.add_parser("list", help="print every clip: name, duration, joints")
    list_parser.add_argument("--server", default="127.0.0.1:7450", help="HOST:PORT")
    list_parser.add_argument("--timeout", type=float, default=5.0, help="seconds")
    watch_parser = commands.add_parser("watch", help="print frames of a clip")
    watch_parser.add_argument("clip")
    watch_parser.add_argument("--server", default="127.0.0.1:7450", help="HOST:PORT")
    watch_parser.add_argument("--count", type=int, default=None, help="frames to print")
    watch_parser.add_argument("--json", action="store_true", help="one JSON object per line")
    watch_parser.add_argument("--timeout", type=float, default=5.0, help="seconds")
    args = parser.parse_args(argv)

    try:
        with Client(args.server, timeout_s=args.timeout) as client:
            if args.command == "list":
                for clip in client.list_clips():
                    print(f"{clip.name}\t{_format_float(clip.duration)}\t{clip.joint_count}")
                return 0
            sub = client.subscribe(args.clip)
            for frame in client.frames(args.count):
                if args.json:
                    # float32 values printed by their shortest text, as the C++ client does.
                    def f32(values):
                        return [float(_format_float(v)) for v in values]
                    print(json.dumps({
                        "clip": sub.clip, "sequence": frame.sequence,
                        "clip_time": frame.clip_time,
                        "joints": [{"name": j.name, "translation": f32(j.translation),
                                    "rotation": f32(j.rotation), "scale": f32(j.scale)}
                                   for j in frame.joints]}, separators=(",", ":")), flush=True)
                else:
                    root = frame.joints[0] if frame.joints else None
                    where = (f" {root.name} t=({root.translation[0]:.3f}, "
                             f"{root.translation[1]:.3f}, {root.translation[2]:.3f})"
                             if root else "")
                    print(f"{sub.clip} #{frame.sequence} clip_time={frame.clip_time:.4f} "
                          f"joints={len(frame.joints)}{where}", flush=True)
    except InbetweenError as error:
        print(f"inbetween_client: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
