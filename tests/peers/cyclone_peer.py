#!/usr/bin/env python3
"""An independent ROS 2 peer on Eclipse Cyclone DDS (the DDS under
rmw_cyclonedds), for interop tests of the Rust suite. It speaks the ROS 2
wire conventions itself: `rt/` topic prefix, `pkg::msg::dds_::Name_` types,
XCDR1, rclpy's default QoS (RELIABLE, VOLATILE, KEEP_LAST 10).

  cyclone_peer.py publish-image --domain D [--topic T] [--seconds S] [--best-effort]
      publishes rgb8 640x480 frames whose pixels follow image_pattern(seq)
  cyclone_peer.py receive-action --domain D [--topic T] [--seconds S]
      prints the first scoop_msgs/ScoopAction received as one JSON line
  cyclone_peer.py receive-camera --domain D [--seconds S]
      subscribes to the colour, depth and colour camera_info topics and
      /joint_states, and prints a JSON summary of each message (stamp, size,
      encoding, sha256 of the data; K of camera_info; joint names and
      positions), as tests/peers/rclpy_peer.py does

Only run it inside scripts/netns-run.
"""
import argparse
import hashlib
import json
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
import cyclonedds.idl.types as t
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_
    frame_id: str


@dataclass
class Image_(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header_
    height: t.uint32
    width: t.uint32
    encoding: str
    is_bigendian: t.uint8
    step: t.uint32
    data: t.sequence[t.uint8]


@dataclass
class RegionOfInterest_(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    x_offset: t.uint32
    y_offset: t.uint32
    height: t.uint32
    width: t.uint32
    do_rectify: bool


@dataclass
class CameraInfo_(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    header: Header_
    height: t.uint32
    width: t.uint32
    distortion_model: str
    d: t.sequence[t.float64]
    k: t.array[t.float64, 9]
    r: t.array[t.float64, 9]
    p: t.array[t.float64, 12]
    binning_x: t.uint32
    binning_y: t.uint32
    roi: RegionOfInterest_


@dataclass
class ScoopAction_(IdlStruct, typename="scoop_msgs::msg::dds_::ScoopAction_"):
    x: t.float64
    y: t.float64
    yaw: t.float64
    depth: t.float64
    stiffness: t.uint8
    linear_stiffness: t.float64
    torsional_stiffness: t.float64
    grid_index: t.int32


WIDTH, HEIGHT = 640, 480


def image_pattern(seq):
    """Pixel (u, v) channel c = (3u + 7v + 11c + seq) mod 256; the Rust test
    recomputes it to check every byte."""
    u = np.arange(WIDTH, dtype=np.int64)[None, :, None]
    v = np.arange(HEIGHT, dtype=np.int64)[:, None, None]
    c = np.arange(3, dtype=np.int64)[None, None, :]
    return ((3 * u + 7 * v + 11 * c + seq) % 256).astype(np.uint8)


def qos(best_effort):
    reliability = Policy.Reliability.BestEffort if best_effort else Policy.Reliability.Reliable(duration(seconds=1))
    return Qos(reliability, Policy.Durability.Volatile, Policy.History.KeepLast(10))


def publish_image(args):
    dp = DomainParticipant(args.domain)
    topic = Topic(dp, "rt" + args.topic, Image_)
    writer = DataWriter(dp, topic, qos=qos(args.best_effort))
    end = time.monotonic() + args.seconds
    seq = 0
    while time.monotonic() < end:
        stamp = Time_(sec=1000 + seq, nanosec=500_000_000)
        msg = Image_(
            header=Header_(stamp=stamp, frame_id="camera_color_optical_frame"),
            height=HEIGHT, width=WIDTH, encoding="rgb8", is_bigendian=0, step=WIDTH * 3,
            data=image_pattern(seq).tobytes(),
        )
        writer.write(msg)
        seq += 1
        time.sleep(0.1)
    print(json.dumps({"published": seq}), flush=True)


def receive_action(args):
    dp = DomainParticipant(args.domain)
    topic = Topic(dp, "rt" + args.topic, ScoopAction_)
    reader = DataReader(dp, topic, qos=qos(False))
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        for sample in reader.take(N=1):
            print(json.dumps(asdict(sample)), flush=True)
            return 0
        time.sleep(0.02)
    print("no ScoopAction received", file=sys.stderr)
    return 1


@dataclass
class JointState_(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header_
    name: t.sequence[str]
    position: t.sequence[t.float64]
    velocity: t.sequence[t.float64]
    effort: t.sequence[t.float64]


CAMERA_TOPICS = [
    ("/camera/color/image_raw", Image_),
    ("/camera/aligned_depth_to_color/image_raw", Image_),
    ("/camera/color/camera_info", CameraInfo_),
    ("/joint_states", JointState_),
]


def summary(topic, msg):
    stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    if isinstance(msg, JointState_):
        return {"topic": topic, "stamp_ns": stamp_ns, "name": list(msg.name),
                "position": [float(v) for v in msg.position]}
    out = {"topic": topic, "stamp_ns": stamp_ns, "frame_id": msg.header.frame_id,
           "width": msg.width, "height": msg.height}
    if isinstance(msg, Image_):
        out.update(encoding=msg.encoding, step=msg.step, sha256=hashlib.sha256(bytes(msg.data)).hexdigest())
    else:
        out.update(k=[float(v) for v in msg.k], distortion_model=msg.distortion_model)
    return out


def receive_camera(args):
    dp = DomainParticipant(args.domain)
    readers = [(name, DataReader(dp, Topic(dp, "rt" + name, cls), qos=qos(False))) for name, cls in CAMERA_TOPICS]
    print(json.dumps({"ready": True}), flush=True)
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        for name, reader in readers:
            for sample in reader.take(N=16):
                print(json.dumps(summary(name, sample)), flush=True)
        time.sleep(0.01)
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("publish-image")
    p.add_argument("--domain", type=int, required=True)
    p.add_argument("--topic", default="/camera/color/image_raw")
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--best-effort", action="store_true")
    r = sub.add_parser("receive-action")
    r.add_argument("--domain", type=int, required=True)
    r.add_argument("--topic", default="/scoop/chosen_action")
    r.add_argument("--seconds", type=float, default=30.0)
    c = sub.add_parser("receive-camera")
    c.add_argument("--domain", type=int, required=True)
    c.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args()
    if args.command == "receive-camera":
        return receive_camera(args)
    if args.command == "publish-image":
        publish_image(args)
        return 0
    return receive_action(args)


if __name__ == "__main__":
    sys.exit(main())
