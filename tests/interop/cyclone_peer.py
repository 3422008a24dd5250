#!/usr/bin/env python3
"""An independent DDS peer for Sextant's interop test: Eclipse Cyclone DDS (PyPI `cyclonedds`).

Subscribes to the image, star list and attitude under their ROS 2 names, decodes them, publishes
`/attitude/command` until the attitude Sextant estimates agrees with the command, and prints one
JSON line with what it saw. The Rust test (nodes/tests/interop.rs) starts the nodes, runs this and
checks the JSON.

    cyclone_peer.py --domain D --command QX QY QZ QW [--timeout S]
"""

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass

parser = argparse.ArgumentParser()
parser.add_argument("--domain", type=int, required=True)
parser.add_argument("--command", type=float, nargs=4, required=True, metavar=("QX", "QY", "QZ", "QW"))
parser.add_argument("--timeout", type=float, default=40.0)
args = parser.parse_args()

# 2 MiB samples need a socket receive buffer of a few MB; without it images arrive late or not at
# all. The configuration Sextant ships for Cyclone subscribers (launch-scripts/dds/) is the one used.
if "CYCLONEDDS_URI" not in os.environ:
    shipped = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "launch-scripts", "dds",
                           "cyclonedds-large-data.xml")
    os.environ["CYCLONEDDS_URI"] = "file://" + os.path.abspath(shipped)

from cyclonedds.core import Qos, Policy  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import float64, int32, sequence, uint8, uint32, uint64, array  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header
    height: uint32
    width: uint32
    encoding: str
    is_bigendian: uint8
    step: uint32
    data: sequence[uint8]


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class QuaternionStamped(IdlStruct, typename="geometry_msgs::msg::dds_::QuaternionStamped_"):
    header: Header
    quaternion: Quaternion


@dataclass
class StarObservation(IdlStruct, typename="sextant_msgs::msg::dds_::StarObservation_"):
    u_px: float64
    v_px: float64
    covariance_px2: array[float64, 4]
    direction_sensor: Vector3
    flux_dn: float64
    magnitude: float64
    snr: float64
    pixel_count: uint32
    flags: uint32


@dataclass
class StarObservations(IdlStruct, typename="sextant_msgs::msg::dds_::StarObservations_"):
    header: Header
    algorithm: str
    background_dn: float64
    noise_dn: float64
    frames_dropped: uint64
    processing_time_ms: float64
    stars: sequence[StarObservation]


@dataclass
class AttitudeSolution(IdlStruct, typename="sextant_msgs::msg::dds_::AttitudeSolution_"):
    header: Header
    valid: bool
    mode: uint8
    algorithm: str
    inertial_from_sensor: Quaternion
    covariance_rad2: array[float64, 9]
    stars_observed: uint32
    matched_observation_index: sequence[uint32]
    matched_catalog_id: sequence[uint32]
    residuals_arcsec: sequence[float64]
    false_probability: float64
    solve_time_ms: float64


def angle_arcsec(a, b):
    """Angle between two attitudes (x, y, z, w), from the relative quaternion (exact near zero)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    # conj(a) * b
    w = aw * bw + ax * bx + ay * by + az * bz
    x = aw * bx - ax * bw - ay * bz + az * by
    y = aw * by + ax * bz - ay * bw - az * bx
    z = aw * bz - ax * by + ay * bx - az * bw
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w)) * 180.0 / math.pi * 3600.0


qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(10))
dp = DomainParticipant(args.domain)
image_reader = DataReader(dp, Topic(dp, "rt/star_tracker/image", Image), qos=qos)
stars_reader = DataReader(dp, Topic(dp, "rt/star_tracker/stars", StarObservations), qos=qos)
att_reader = DataReader(dp, Topic(dp, "rt/star_tracker/attitude", AttitudeSolution), qos=qos)
cmd_writer = DataWriter(dp, Topic(dp, "rt/attitude/command", QuaternionStamped), qos=qos)

norm = math.sqrt(sum(c * c for c in args.command))
command = [c / norm for c in args.command]
seen = {"images": 0, "stars": 0, "attitudes": 0}
first_image = first_stars = None
obeyed = None
t0 = time.time()
last_cmd = 0.0
while time.time() - t0 < args.timeout and obeyed is None:
    now = time.time()
    if now - last_cmd > 0.2:
        cmd_writer.write(
            QuaternionStamped(Header(Time(0, 0), "icrf"), Quaternion(*command))
        )
        last_cmd = now
    for img in image_reader.take(N=10):
        seen["images"] += 1
        if first_image is None:
            data = bytes(img.data)
            px = [data[i] | (data[i + 1] << 8) for i in range(0, min(len(data), 200_000), 2)]
            first_image = {
                "stamp_ns": img.header.stamp.sec * 1_000_000_000 + img.header.stamp.nanosec,
                "dn_sum": sum(data[i] | (data[i + 1] << 8) for i in range(0, len(data), 2)),
                "width": int(img.width), "height": int(img.height), "encoding": img.encoding,
                "step": int(img.step), "bytes": len(data), "max_dn": max(px), "frame_id": img.header.frame_id,
            }
    for s in stars_reader.take(N=10):
        seen["stars"] += 1
        if first_stars is None:
            clean = [x for x in s.stars if x.flags == 0]
            norms = [math.sqrt(x.direction_sensor.x ** 2 + x.direction_sensor.y ** 2 + x.direction_sensor.z ** 2) for x in clean]
            first_stars = {
                "stamp_ns": s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec,
                "algorithm": s.algorithm, "count": len(s.stars), "clean": len(clean),
                "unit_vectors": all(abs(n - 1.0) < 1e-9 for n in norms),
                "u_in_image": all(-0.5 <= x.u_px < 1023.5 for x in clean),
            }
    for a in att_reader.take(N=10):
        seen["attitudes"] += 1
        q = a.inertial_from_sensor
        if a.valid and angle_arcsec((q.x, q.y, q.z, q.w), command) < 30.0:
            obeyed = {"stamp_s": a.header.stamp.sec + a.header.stamp.nanosec * 1e-9,
                      "angle_arcsec": angle_arcsec((q.x, q.y, q.z, q.w), command),
                      "matched": len(a.matched_catalog_id), "frame_id": a.header.frame_id}
    time.sleep(0.01)

print(json.dumps({"seen": seen, "image": first_image, "stars": first_stars, "obeyed": obeyed}))
sys.exit(0 if obeyed else 1)
