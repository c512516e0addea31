#!/usr/bin/env python3
"""rosbag2 bags through an independent implementation (`rosbags`), for the
suite's bag tests. Prints JSON lines.

  write-camera --out DIR --storage mcap|sqlite3 --colour rgb8|bgr8
               --depth 16UC1|32FC1 [--frames N]
      a bag as a RealSense recording holds it: colour, aligned depth and
      camera_info per frame (the camera_pattern frames of rclpy_peer.py,
      10 Hz), and the camera's pose on /tf_static (latched QoS). One line
      per message: topic, timestamp, sha256 of its CDR bytes.
  read-mcap --file FILE.mcap
      every message of an MCAP file through Foxglove's readers (mcap and
      mcap_ros2's ros2msg decoder): one line per message with its schema
      and a few decoded fields.
  read --bag PATH
      every message of a bag (folder or file) with rosbags' AnyReader,
      which takes the types from the bag's own schemas and checks their
      hashes: one line per message with its type, timestamp, the sha256 of
      the stored bytes and of rosbags' own serialization of what it
      decoded, and a few decoded fields.
"""
import argparse
import hashlib
import json
import pathlib
import sys

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

CAMERA_W, CAMERA_H, CAMERA_F = 160, 120, 150.0
FRAME_ID = "camera_color_optical_frame"
T0_NS = 1_700_000_000_000_000_000


def emit(obj):
    print(json.dumps(obj), flush=True)


def camera_pattern(seq):
    """As rclpy_peer.py: bgr colour and depth (mm) of frame `seq`."""
    u = np.arange(CAMERA_W, dtype=np.int64)[None, :]
    v = np.arange(CAMERA_H, dtype=np.int64)[:, None]
    depth = (950 - (u // 4) + 0 * v).astype(np.uint16)
    c = np.arange(3, dtype=np.int64)[None, None, :]
    bgr = ((2 * u[..., None] + 3 * v[..., None] + 40 * c + seq) % 200 + 20).astype(np.uint8)
    return bgr, depth


def qos(reliable, transient_local, depth):
    never = QosTime(sec=9223372036, nsec=854775807)
    return Qos(
        history=QosHistory.KEEP_LAST, depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=never, lifespan=never, liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=never, avoid_ros_namespace_conventions=False)


def cmd_write_camera(args):
    store = get_typestore(Stores.ROS2_JAZZY)
    Image = store.types["sensor_msgs/msg/Image"]
    CameraInfo = store.types["sensor_msgs/msg/CameraInfo"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    TFMessage = store.types["tf2_msgs/msg/TFMessage"]
    TransformStamped = store.types["geometry_msgs/msg/TransformStamped"]
    Transform = store.types["geometry_msgs/msg/Transform"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    Quaternion = store.types["geometry_msgs/msg/Quaternion"]
    RegionOfInterest = store.types["sensor_msgs/msg/RegionOfInterest"]
    plugin = StoragePlugin.MCAP if args.storage == "mcap" else StoragePlugin.SQLITE3
    sensor = qos(False, False, 5)
    with Writer(pathlib.Path(args.out), version=9, storage_plugin=plugin) as writer:
        conns = {
            "/camera/color/image_raw": writer.add_connection(
                "/camera/color/image_raw", Image.__msgtype__, typestore=store, offered_qos_profiles=[sensor]),
            "/camera/aligned_depth_to_color/image_raw": writer.add_connection(
                "/camera/aligned_depth_to_color/image_raw", Image.__msgtype__, typestore=store,
                offered_qos_profiles=[sensor]),
            "/camera/color/camera_info": writer.add_connection(
                "/camera/color/camera_info", CameraInfo.__msgtype__, typestore=store,
                offered_qos_profiles=[sensor]),
            "/tf_static": writer.add_connection(
                "/tf_static", TFMessage.__msgtype__, typestore=store,
                offered_qos_profiles=[qos(True, True, 1)]),
        }

        def put(topic, t_ns, msg):
            data = store.serialize_cdr(msg, msg.__msgtype__)
            writer.write(conns[topic], t_ns, data)
            emit({"topic": topic, "timestamp": t_ns, "sha256": hashlib.sha256(bytes(data)).hexdigest()})

        stamp = lambda t_ns: Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
        pose = TransformStamped(
            header=Header(stamp=stamp(T0_NS), frame_id="tray"), child_frame_id=FRAME_ID,
            transform=Transform(translation=Vector3(x=0.45, y=0.3, z=1.0),
                                rotation=Quaternion(x=1.0, y=0.0, z=0.0, w=0.0)))
        put("/tf_static", T0_NS, TFMessage(transforms=[pose]))
        k = np.array([CAMERA_F, 0.0, (CAMERA_W - 1) / 2, 0.0, CAMERA_F, (CAMERA_H - 1) / 2, 0.0, 0.0, 1.0])
        for seq in range(args.frames):
            t = T0_NS + (seq + 1) * 100_000_000
            header = Header(stamp=stamp(t), frame_id=FRAME_ID)
            bgr, mm = camera_pattern(seq)
            colour = bgr if args.colour == "bgr8" else bgr[..., ::-1]
            put("/camera/color/image_raw", t, Image(
                header=header, height=CAMERA_H, width=CAMERA_W, encoding=args.colour, is_bigendian=0,
                step=CAMERA_W * 3, data=np.ascontiguousarray(colour).reshape(-1)))
            if args.depth == "16UC1":
                depth, step = mm.astype("<u2"), CAMERA_W * 2
            else:
                depth, step = (mm.astype(np.float32) / 1000.0).astype("<f4"), CAMERA_W * 4
            put("/camera/aligned_depth_to_color/image_raw", t, Image(
                header=header, height=CAMERA_H, width=CAMERA_W, encoding=args.depth, is_bigendian=0,
                step=step, data=np.frombuffer(depth.tobytes(), dtype=np.uint8)))
            put("/camera/color/camera_info", t, CameraInfo(
                header=header, height=CAMERA_H, width=CAMERA_W, distortion_model="plumb_bob",
                d=np.zeros(5), k=k, r=np.eye(3).reshape(-1),
                p=np.array([k[0], 0.0, k[2], 0.0, 0.0, k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0]),
                binning_x=0, binning_y=0,
                roi=RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)))
    return 0


def fields(msg):
    out = {}
    header = getattr(msg, "header", None)
    if header is not None:
        out["stamp_ns"] = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
        out["frame_id"] = header.frame_id
    for name in ("width", "height", "encoding", "episode_id", "attempt", "observation_id", "volume_cm3"):
        if hasattr(msg, name):
            value = getattr(msg, name)
            out[name] = value.item() if hasattr(value, "item") else value
    return out


def cmd_read(args):
    path = pathlib.Path(args.bag)
    with AnyReader([path]) as reader:
        for c in reader.connections:
            emit({"connection": c.topic, "type": c.msgtype, "count": c.msgcount,
                  "qos": [{"reliability": q.reliability.name.lower(), "durability": q.durability.name.lower(),
                           "depth": q.depth} for q in c.ext.offered_qos_profiles]})
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            again = reader.typestore.serialize_cdr(msg, connection.msgtype)
            emit({"topic": connection.topic, "type": connection.msgtype, "timestamp": timestamp,
                  "sha256": hashlib.sha256(bytes(raw)).hexdigest(),
                  "reserialized_sha256": hashlib.sha256(bytes(again)).hexdigest(),
                  "fields": fields(msg)})
    emit({"done": True})
    return 0


def cmd_read_mcap(args):
    """Every message of an MCAP file through Foxglove's own Python readers
    (`mcap`, and `mcap_ros2`'s decoder, which parses the ros2msg schemas
    as Foxglove does)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(args.file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        emit({"profile": reader.get_header().profile,
              "channels": len(summary.channels) if summary else None,
              "messages": summary.statistics.message_count if summary and summary.statistics else None})
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            emit({"topic": channel.topic, "schema": schema.name, "encoding": schema.encoding,
                  "log_time": message.log_time, "fields": fields(decoded)})
    emit({"done": True})
    return 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("write-camera")
    w.add_argument("--out", required=True)
    w.add_argument("--storage", choices=["mcap", "sqlite3"], required=True)
    w.add_argument("--colour", choices=["rgb8", "bgr8"], required=True)
    w.add_argument("--depth", choices=["16UC1", "32FC1"], required=True)
    w.add_argument("--frames", type=int, default=3)
    r = sub.add_parser("read")
    r.add_argument("--bag", required=True)
    m = sub.add_parser("read-mcap")
    m.add_argument("--file", required=True)
    args = parser.parse_args()
    return {"write-camera": cmd_write_camera, "read": cmd_read, "read-mcap": cmd_read_mcap}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())
