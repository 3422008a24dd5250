#!/usr/bin/env python3
"""Read a Sextant bag with two independent readers and print what they decoded, as JSON.

    read_bag.py BAG.mcap

* rosbags (AnyReader, message definitions from the bag itself),
* mcap + mcap-ros2-support (its own CDR decoder).
Output: {"rosbags": {topic: summary}, "mcap": {topic: summary}} where a summary has the message
count, the type, and per type the values the Rust test compares (stamps, sizes, pixel sums,
star counts, attitudes).
"""

import json
import sys
from pathlib import Path


def summarize(msgtype, msgs):
    out = {"count": len(msgs), "type": msgtype}
    stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs if hasattr(m, "header")]
    if stamps:
        out["stamps"] = stamps
    name = msgtype.split("/")[-1]
    if name == "Image":
        out["sizes"] = [[int(m.width), int(m.height), m.encoding, int(m.step), len(m.data)] for m in msgs]
        out["dn_sums"] = [sum(int(m.data[i]) | (int(m.data[i + 1]) << 8) for i in range(0, len(m.data), 2)) for m in msgs[:3]]
    elif name == "SkyTruth":
        out["frame_index"] = [int(m.frame_index) for m in msgs]
        out["stars"] = [len(m.stars) for m in msgs]
        out["first_star"] = [int(msgs[0].stars[0].catalog_id), float(msgs[0].stars[0].u_px), float(msgs[0].stars[0].magnitude)] if msgs and len(msgs[0].stars) else None
        out["q"] = [[m.inertial_from_sensor.x, m.inertial_from_sensor.y, m.inertial_from_sensor.z, m.inertial_from_sensor.w] for m in msgs]
    elif name == "StarObservations":
        out["stars"] = [len(m.stars) for m in msgs]
        out["algorithm"] = sorted({m.algorithm for m in msgs})
        out["first_cov"] = [float(c) for c in msgs[0].stars[0].covariance_px2] if msgs and len(msgs[0].stars) else None
    elif name == "AttitudeSolution":
        out["valid"] = [bool(m.valid) for m in msgs]
        out["matched"] = [len(m.matched_catalog_id) for m in msgs]
        out["q"] = [[m.inertial_from_sensor.x, m.inertial_from_sensor.y, m.inertial_from_sensor.z, m.inertial_from_sensor.w] for m in msgs]
    elif name == "CameraInfo":
        out["k"] = [float(v) for v in msgs[0].k]
        out["distortion_model"] = msgs[0].distortion_model
    elif name == "AttitudeError":
        out["total_arcsec"] = [float(m.total_arcsec) for m in msgs]
    elif name == "CentroidError":
        out["rms_error_px"] = [float(m.rms_error_px) for m in msgs]
    return out


def with_rosbags(path):
    from rosbags.highlevel import AnyReader
    topics = {}
    with AnyReader([Path(path)]) as reader:
        for conn, _t, raw in reader.messages():
            topics.setdefault(conn.topic, (conn.msgtype, []))[1].append(reader.deserialize(raw, conn.msgtype))
    return {t: summarize(ty, msgs) for t, (ty, msgs) in topics.items()}


def with_mcap(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    topics = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            topics.setdefault(channel.topic, (schema.name, []))[1].append(decoded)
    return {t: summarize(ty, msgs) for t, (ty, msgs) in topics.items()}


if __name__ == "__main__":
    print(json.dumps({"rosbags": with_rosbags(sys.argv[1]), "mcap": with_mcap(sys.argv[1])}))
