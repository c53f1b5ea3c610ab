"""A Foxglove WebSocket client for the 3D tests: it decodes the live view's protobuf channels from the descriptor
set the server advertises.  Run as a script on another "host" (``ip netns exec``):
``python three_d_client.py ws://ADDR:PORT SECONDS`` prints one JSON line per FrameTransforms message received,
``[log time, [[parent, child, stamp ns, qx, qy, qz, qw], ...]]``."""

from __future__ import annotations

import base64
import json
import struct
import sys
import time

TF = "/heli/3d/transforms"


def decoder(channel: dict):
    """The message class of a protobuf channel, built from the FileDescriptorSet its advertisement holds."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    assert channel["schemaEncoding"] == "protobuf" and channel["encoding"] == "protobuf", channel
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"])).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def rows(msg) -> list:
    return [[t.parent_frame_id, t.child_frame_id, t.timestamp.seconds * 1_000_000_000 + t.timestamp.nanos,
             t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w] for t in msg.transforms]


def main(url: str, seconds: float) -> int:
    from websockets.sync.client import connect

    end = None
    with connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=30, max_size=None) as ws:
        cls = None
        while end is None or time.monotonic() < end:
            m = ws.recv(timeout=30)
            if isinstance(m, bytes):
                if m[0] == 0x01 and cls is not None:
                    _sub, log_time = struct.unpack_from("<IQ", m, 1)
                    print(json.dumps([log_time, rows(cls.FromString(m[13:]))]), flush=True)
                    end = end or time.monotonic() + seconds
                continue
            d = json.loads(m)
            tf = [c for c in d.get("channels", []) if c["topic"] == TF] if d.get("op") == "advertise" else []
            if tf and cls is None:
                cls = decoder(tf[0])
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": tf[0]["id"]}]}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], float(sys.argv[2])))
