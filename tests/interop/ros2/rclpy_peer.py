#!/usr/bin/env python3
"""A stock ROS 2 Jazzy client (rclpy on its default RMW, rmw_fastrtps_cpp, from PyPI's wheels)
against Sextant's real node binaries. Run by nodes/tests/rclpy.rs inside the isolated namespace
with the environment of tests/interop/ros2/setup; prints one JSON object on stdout.

    rclpy_peer.py images --frames N [--best-effort] [--topic T] [--timeout S]
        A default-configured subscriber (rclpy's `create_subscription(Image, topic, cb, 10)`:
        reliable, volatile, keep last 10; or `qos_profile_sensor_data`: best effort, keep last 5)
        counts the frames it receives, with no DDS profile of its own.

    rclpy_peer.py compressed --frames N [--timeout S]
        Default subscribers to /star_tracker/image and /star_tracker/image/compressed
        (sensor_msgs/CompressedImage, image_transport's `compressed`); every compressed frame is
        decoded with Pillow (16-bit PNG) and compared with the raw frame of the same stamp.

    rclpy_peer.py graph [--timeout S] [--expect-nodes a,b] [--params-node /centroider]
        Graph introspection (node names, topic types), the parameter services (list, describe,
        get, set a writable one, a refused set of a read-only one), the pose with covariance, a
        TF lookup composed by hand from /tf and /tf_static (no tf2_ros wheel on PyPI), and
        /diagnostics.

    rclpy_peer.py odometry --position X,Y,Z --velocity VX,VY,VZ [--solutions N] [--timeout S]
        A GNC simulator's orbit: nav_msgs/Odometry on /orbit/odometry at 20 Hz, stamped 0, in
        frame `gcrf`, the twist in the body frame `base_link` (turned 90° about z from GCRF, as a
        REP 105 odometry gives it); collects the attitude solutions that follow.

Everything here is standard rclpy API; nothing Sextant-specific is imported but sextant_msgs
(built by colcon from msgs/) for the attitude solution.
"""

import argparse
import json
import math
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, QoSDurabilityPolicy, QoSReliabilityPolicy, qos_profile_sensor_data


def images(args):
    from sensor_msgs.msg import Image

    rclpy.init()
    node = Node("rclpy_image_counter")
    stamps = set()
    sizes = set()
    first = [None]
    last = [None]

    def on_image(msg):
        stamps.add(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        sizes.add((msg.width, msg.height, msg.encoding, len(msg.data)))
        now = time.monotonic()
        if first[0] is None:
            first[0] = now
        last[0] = now

    qos = qos_profile_sensor_data if args.best_effort else 10
    node.create_subscription(Image, args.topic, on_image, qos)
    print(json.dumps({"ready": True}), flush=True)
    t0 = time.monotonic()
    idle_since = None
    while time.monotonic() - t0 < args.timeout and len(stamps) < args.frames:
        rclpy.spin_once(node, timeout_sec=0.1)
        # After the stream stops (no frame for 3 s once one came), stop waiting.
        if last[0] is not None and time.monotonic() - last[0] > 3.0:
            break
    out = {
        "received": len(stamps),
        "sizes": sorted(list(s) for s in sizes),
        "qos": "best_effort" if args.best_effort else "reliable",
        "span_s": (last[0] - first[0]) if first[0] is not None else 0.0,
        "stamps_ns": sorted(stamps),
    }
    node.destroy_node()
    rclpy.shutdown()
    print(json.dumps(out), flush=True)


def compressed(args):
    import io

    from PIL import Image as PilImage
    from sensor_msgs.msg import CompressedImage, Image

    rclpy.init()
    node = Node("rclpy_compressed_checker")
    raw = {}
    packed = {}

    def stamp(msg):
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def on_image(msg):
        raw[stamp(msg)] = (msg.width, msg.height, msg.encoding, msg.is_bigendian, bytes(msg.data))

    def on_compressed(msg):
        packed[stamp(msg)] = (msg.format, bytes(msg.data))

    node.create_subscription(Image, "/star_tracker/image", on_image, 10)
    node.create_subscription(CompressedImage, "/star_tracker/image/compressed", on_compressed, 10)
    print(json.dumps({"ready": True}), flush=True)
    t0 = time.monotonic()
    while time.monotonic() - t0 < args.timeout and min(len(raw), len(packed)) < args.frames:
        rclpy.spin_once(node, timeout_sec=0.1)
    same = 0
    checked = []
    formats = set()
    for t, (fmt, data) in sorted(packed.items()):
        formats.add(fmt)
        if t not in raw:
            continue
        w, h, enc, big, pixels = raw[t]
        with PilImage.open(io.BytesIO(data)) as im:
            decoded = {"format": im.format, "mode": im.mode, "size": list(im.size)}
            # Pillow's "I;16" is 16-bit little endian, as a mono16 frame with is_bigendian 0.
            equal = im.mode == "I;16" and list(im.size) == [w, h] and enc == "mono16" and not big \
                and im.tobytes() == pixels
        same += int(equal)
        checked.append(decoded)
    sizes = [len(d) for _, d in packed.values()]
    out = {
        "raw": len(raw),
        "compressed": len(packed),
        "both": len(checked),
        "equal": same,
        "formats": sorted(formats),
        "decoded": checked[:1],
        "mean_compressed_bytes": (sum(sizes) / len(sizes)) if sizes else 0,
        "raw_bytes": len(next(iter(raw.values()))[4]) if raw else 0,
    }
    node.destroy_node()
    rclpy.shutdown()
    print(json.dumps(out), flush=True)


def _wait(node, cond, timeout):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if cond():
            return True
        rclpy.spin_once(node, timeout_sec=0.05)
    return cond()


def _call(node, client, request, timeout):
    if not client.wait_for_service(timeout_sec=timeout):
        raise RuntimeError(f"service {client.srv_name} not available")
    future = client.call_async(request)
    t0 = time.monotonic()
    while not future.done() and time.monotonic() - t0 < timeout:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not future.done():
        raise RuntimeError(f"no answer from {client.srv_name} in {timeout} s")
    return future.result()


def _value(v):
    from rcl_interfaces.msg import ParameterType as T

    return {
        T.PARAMETER_NOT_SET: lambda: None,
        T.PARAMETER_BOOL: lambda: v.bool_value,
        T.PARAMETER_INTEGER: lambda: v.integer_value,
        T.PARAMETER_DOUBLE: lambda: v.double_value,
        T.PARAMETER_STRING: lambda: v.string_value,
        T.PARAMETER_BOOL_ARRAY: lambda: list(v.bool_array_value),
        T.PARAMETER_INTEGER_ARRAY: lambda: list(v.integer_array_value),
        T.PARAMETER_DOUBLE_ARRAY: lambda: list(v.double_array_value),
        T.PARAMETER_STRING_ARRAY: lambda: list(v.string_array_value),
    }[v.type]()


def _quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _angle_arcsec(a, b):
    """The rotation angle between unit quaternions a and b (either sign), in arcseconds.

    4·atan2(|a − b|, |a + b|) with b's sign taken to make a·b ≥ 0: exact down to rounding, where
    2·acos(a·b) cannot resolve less than ~0.006″ (a·b one ulp below 1 is already 1.5e-8 rad)."""
    sign = 1.0 if sum(x * y for x, y in zip(a, b)) >= 0.0 else -1.0
    diff = math.sqrt(sum((x - sign * y) ** 2 for x, y in zip(a, b)))
    total = math.sqrt(sum((x + sign * y) ** 2 for x, y in zip(a, b)))
    return 4.0 * math.degrees(math.atan2(diff, total)) * 3600.0


def graph(args):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
    from sextant_msgs.msg import AttitudeSolution
    from tf2_msgs.msg import TFMessage

    rclpy.init()
    node = Node("rclpy_suite")
    out = {}

    # --- graph introspection
    expected = [n for n in args.expect_nodes.split(",") if n]

    def names():
        return sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces())

    _wait(node, lambda: all(e in names() for e in expected), args.timeout)
    out["nodes"] = names()
    _wait(node, lambda: len(node.get_topic_names_and_types()) >= 8, 5.0)
    out["topics"] = {t: types for t, types in node.get_topic_names_and_types()}

    # --- subscriptions with the QoS a tf2 listener / a default subscriber uses
    poses, solutions, tfs, statics, diags = [], [], [], [], []
    node.create_subscription(PoseWithCovarianceStamped, "/star_tracker/pose_with_covariance", poses.append, 10)
    node.create_subscription(AttitudeSolution, "/star_tracker/attitude", solutions.append, 10)
    node.create_subscription(TFMessage, "/tf", tfs.append, 100)
    static_qos = QoSProfile(depth=1, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
                            reliability=QoSReliabilityPolicy.RELIABLE)
    node.create_subscription(TFMessage, "/tf_static", statics.append, static_qos)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)

    # --- a gyro: a stock sensor_msgs/Imu on /imu at every simulated clock tick, in the sensor
    # frame, the default slew's rate (0.1 deg/s about x, 0.05 about z); the first one in a frame
    # Sextant does not know, which it must refuse and say so.
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu
    imu_pub = node.create_publisher(Imu, "/imu", 10)
    imus_sent = []

    def on_clock(msg):
        imu = Imu()
        imu.header.stamp = msg.clock
        imu.header.frame_id = "imu_link" if not imus_sent else "star_tracker"
        imu.angular_velocity.x = math.radians(0.1)
        imu.angular_velocity.z = math.radians(0.05)
        imu.orientation_covariance[0] = -1.0
        imu.linear_acceleration_covariance[0] = -1.0
        imu_pub.publish(imu)
        imus_sent.append(imu.header.frame_id)

    node.create_subscription(Clock, "/clock", on_clock, 10)

    # --- parameters through the standard services
    target = args.params_node
    lister = node.create_client(ListParameters, f"{target}/list_parameters")
    describer = node.create_client(DescribeParameters, f"{target}/describe_parameters")
    getter = node.create_client(GetParameters, f"{target}/get_parameters")
    setter = node.create_client(SetParameters, f"{target}/set_parameters")
    listed = _call(node, lister, ListParameters.Request(), 10.0).result.names
    out["param_names"] = sorted(listed)
    described = _call(node, describer, DescribeParameters.Request(names=list(listed)), 10.0).descriptors
    out["descriptors"] = {
        d.name: {
            "type": d.type,
            "description": d.description,
            "constraints": d.additional_constraints,
            "read_only": d.read_only,
            "integer_range": [[r.from_value, r.to_value] for r in d.integer_range],
            "floating_point_range": [[r.from_value, r.to_value] for r in d.floating_point_range],
        }
        for d in described
    }
    values = _call(node, getter, GetParameters.Request(names=list(listed)), 10.0).values
    out["params"] = {n: _value(v) for n, v in zip(listed, values)}

    def set_param(name, ptype, **kw):
        v = ParameterValue(type=ptype, **kw)
        r = _call(node, setter, SetParameters.Request(parameters=[Parameter(name=name, value=v)]), 10.0)
        return {"successful": r.results[0].successful, "reason": r.results[0].reason}

    if args.set_writable:
        name, value = args.set_writable.split("=", 1)
        out["set_writable"] = set_param(name, ParameterType.PARAMETER_STRING, string_value=value)
        after = _call(node, getter, GetParameters.Request(names=[name]), 10.0).values
        out["after_set"] = _value(after[0])
    if args.set_read_only:
        name, value = args.set_read_only.split("=", 1)
        out["set_read_only"] = set_param(name, ParameterType.PARAMETER_DOUBLE, double_value=float(value))

    # --- the estimate: pose with covariance, TF, diagnostics (three 1 s windows per node: the
    # first one of each starts with the node, before its first frame)
    _wait(node, lambda: len(poses) >= 3 and len(statics) >= 1 and len(tfs) >= 3 and len(diags) >= 9
          and len(solutions) >= 3, args.timeout)
    out["imus_sent"] = len(imus_sent)
    out["poses"] = len(poses)
    out["solutions"] = len(solutions)
    if poses:
        p = poses[-1]
        out["pose"] = {
            "frame_id": p.header.frame_id,
            "stamp_ns": p.header.stamp.sec * 1_000_000_000 + p.header.stamp.nanosec,
            "q": [p.pose.pose.orientation.x, p.pose.pose.orientation.y, p.pose.pose.orientation.z,
                  p.pose.pose.orientation.w],
            "covariance": list(p.pose.covariance),
        }
        sol = {s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec: s for s in solutions}
        match = sol.get(out["pose"]["stamp_ns"])
        if match is not None:
            q = match.inertial_from_sensor
            out["pose"]["solution_q"] = [q.x, q.y, q.z, q.w]
            out["pose"]["solution_covariance"] = list(match.covariance_rad2)
    out["tf_static"] = [
        {"parent": t.header.frame_id, "child": t.child_frame_id,
         "q": [t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w],
         "t": [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]}
        for m in statics for t in m.transforms
    ]
    out["tf"] = len(tfs)
    if tfs and statics and solutions:
        # A lookup icrf -> sensor by hand: icrf->base (dynamic) composed with base->sensor (static).
        dyn = tfs[-1].transforms[0]
        st = statics[-1].transforms[0]
        q_ib = (dyn.transform.rotation.x, dyn.transform.rotation.y, dyn.transform.rotation.z, dyn.transform.rotation.w)
        q_bs = (st.transform.rotation.x, st.transform.rotation.y, st.transform.rotation.z, st.transform.rotation.w)
        q_is = _quat_mul(q_ib, q_bs)
        stamp = dyn.header.stamp.sec * 1_000_000_000 + dyn.header.stamp.nanosec
        by_stamp = {s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec: s for s in solutions}
        s = by_stamp.get(stamp)
        out["tf_lookup"] = {
            "parent": dyn.header.frame_id, "via": dyn.child_frame_id, "child": st.child_frame_id,
            "stamp_matches_a_solution": s is not None,
            "angle_to_solution_arcsec": _angle_arcsec(q_is, (s.inertial_from_sensor.x, s.inertial_from_sensor.y,
                                                             s.inertial_from_sensor.z, s.inertial_from_sensor.w))
            if s is not None else None,
        }
    out["diagnostics"] = [
        {"name": st.name, "level": int.from_bytes(st.level, "little") if isinstance(st.level, bytes) else int(st.level),
         "message": st.message, "hardware_id": st.hardware_id,
         "values": {kv.key: kv.value for kv in st.values}}
        for m in diags for st in m.status
    ]
    node.destroy_node()
    rclpy.shutdown()
    print(json.dumps(out), flush=True)


def odometry(args):
    from nav_msgs.msg import Odometry
    from sextant_msgs.msg import AttitudeSolution

    rclpy.init()
    node = Node("rclpy_gnc_orbit")
    pub = node.create_publisher(Odometry, "/orbit/odometry", 10)
    solutions = []

    def on_attitude(msg):
        v = msg.aberration_velocity_icrf_m_s
        solutions.append({"stamp": msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, "valid": msg.valid,
                          "correction": int(msg.aberration_correction), "velocity": [v.x, v.y, v.z],
                          "reason": msg.invalid_reason})

    node.create_subscription(AttitudeSolution, "/star_tracker/attitude", on_attitude, 10)
    position = [float(c) for c in args.position.split(",")]
    velocity = [float(c) for c in args.velocity.split(",")]
    # The body (base_link) turned +90° about z: its x axis is GCRF's y. A GCRF vector (vx, vy, vz)
    # has body components (vy, -vx, vz).
    half = math.sqrt(0.5)
    msg = Odometry()
    msg.header.frame_id = "gcrf"
    msg.child_frame_id = "base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = position
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = half, half
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = velocity[1], -velocity[0], velocity[2]
    print(json.dumps({"ready": True}), flush=True)
    t0 = time.monotonic()
    sent = 0
    while time.monotonic() - t0 < args.timeout and len(solutions) < args.solutions:
        pub.publish(msg)
        sent += 1
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    print(json.dumps({"sent": sent, "solutions": solutions}), flush=True)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    i = sub.add_parser("images")
    i.add_argument("--frames", type=int, required=True)
    i.add_argument("--best-effort", action="store_true")
    i.add_argument("--topic", default="/star_tracker/image")
    i.add_argument("--timeout", type=float, default=60.0)
    c = sub.add_parser("compressed")
    c.add_argument("--frames", type=int, required=True)
    c.add_argument("--timeout", type=float, default=60.0)
    g = sub.add_parser("graph")
    g.add_argument("--timeout", type=float, default=30.0)
    g.add_argument("--expect-nodes", default="")
    g.add_argument("--params-node", default="/centroider")
    g.add_argument("--set-writable", default="", help="NAME=STRING to set on the params node")
    g.add_argument("--set-read-only", default="", help="NAME=FLOAT that must be refused")
    o = sub.add_parser("odometry")
    o.add_argument("--position", required=True)
    o.add_argument("--velocity", required=True)
    o.add_argument("--solutions", type=int, default=10)
    o.add_argument("--timeout", type=float, default=60.0)
    a = p.parse_args()
    {"images": images, "compressed": compressed, "graph": graph, "odometry": odometry}[a.cmd](a)


if __name__ == "__main__":
    sys.exit(main())
