"""inbetween_client: a pure-Python client of the Inbetween pose server.

    from inbetween_client import Client
    with Client("127.0.0.1:7450") as client:
        for clip in client.list_clips():
            print(clip.name, clip.duration, clip.joint_count)
        client.subscribe("DemoRig/walk")
        for frame in client.frames(count=10):
            print(frame.sequence, frame.clip_time, frame.joints[0].rotation)
"""

from .client import (ClipInfo, Client, Frame, InbetweenError, Joint, ProtocolError,
                     ServerError, Subscription, parse_server)

__all__ = ["Client", "ClipInfo", "Frame", "InbetweenError", "Joint", "ProtocolError",
           "ServerError", "Subscription", "parse_server"]
