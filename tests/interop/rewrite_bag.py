#!/usr/bin/env python3
"""Write a bag with rosbags' own MCAP writer: the images and truth of a Sextant bag (decoded, then
re-serialized by rosbags), optionally without truth, so `sextant eval` is tested on a bag no
Sextant code wrote.

    rewrite_bag.py IN.mcap OUT.mcap [--no-truth]
"""

import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

src, dst = Path(sys.argv[1]), Path(sys.argv[2])
no_truth = "--no-truth" in sys.argv[3:]
keep = {"sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo"} | (set() if no_truth else {"sextant_msgs/msg/SkyTruth"})

store = get_typestore(Stores.ROS2_HUMBLE)
msg_dir = Path(__file__).resolve().parents[2] / "msgs" / "msg"
defs = {}
for name in ("TrueStar", "TruePlanet", "SkyTruth"):
    defs.update(get_types_from_msg((msg_dir / f"{name}.msg").read_text(), f"sextant_msgs/msg/{name}"))
store.register(defs)

with AnyReader([src]) as reader, Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
    conns = {}
    for conn, t, raw in reader.messages():
        if conn.msgtype not in keep:
            continue
        msg = reader.deserialize(raw, conn.msgtype)
        if conn.topic not in conns:
            conns[conn.topic] = writer.add_connection(conn.topic, conn.msgtype, typestore=store)
        writer.write(conns[conn.topic], t, store.serialize_cdr(msg, conn.msgtype))
print("ok")
