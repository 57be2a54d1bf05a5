"""inbetween_client: a pure-Python client of the Inbetween pose server.

    from inbetween_client import Client
    with Client("127.0.0.1:7450") as client:
        for clip in client.list_clips():
            print(clip.name, clip.duration, clip.joint_count)
        client.subscribe("DemoRig/walk")
        for frame in client.frames(count=10):
            print(frame.sequence, frame.clip_time, frame.joints[0].rotation)

A ReconnectingClient rides out a server restart (see `python3 -m inbetween_client watch
--reconnect`); Client.change_playback pauses, seeks and sets the rate; subscribe(composition=[…])
and Client.change_composition blend clips (protocol 1.4).
"""

from .client import (ClipInfo, Client, CompositionState, ConnectionLost, Frame, FrameDecoder, InbetweenError,
                     Joint, ModelJoint, PlaybackState, ProtocolError, ReconnectingClient,
                     ServerError, Subscription, Timeout, parse_server, read_subscription)

__all__ = ["Client", "ClipInfo", "CompositionState", "ConnectionLost", "Frame", "FrameDecoder", "InbetweenError",
           "Joint", "ModelJoint", "PlaybackState", "ProtocolError", "ReconnectingClient",
           "ServerError", "Subscription", "Timeout", "parse_server", "read_subscription"]
