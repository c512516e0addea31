#!/usr/bin/env python3
"""A real ROS 2 Jazzy peer for the suite's interop tests: rclpy 7.1 on
rmw_fastrtps_cpp (Jazzy's default middleware), with scoop_msgs colcon-built
from msgs/ (scripts/setup.sh --with-jazzy). Run it through scripts/jazzy-run,
inside scripts/netns-run.

Values travel as JSON in the layout of msgs/tests/golden/cdr_golden.json
(field name -> value; arrays and sequences as lists). Every line the peer
prints on stdout is one JSON object; the Rust test reads them.

  topics --goldens F
      publishes both golden samples of every message type on
      /interop/to_rust/<pkg>/<Name> (rclpy's default QoS), and prints each
      distinct message received on /interop/to_rclpy/<pkg>/<Name>:
      {"type": ..., "value": ...}
  qos-publish --profile P --topic T [--count N] [--period S]
  qos-subscribe --profile P --topic T
      std_msgs/String with profile default | sensor_data | latched; prints
      {"data": ...} per message and {"event": "incompatible_qos", ...} when
      rclpy reports a peer whose QoS cannot match
  service-server --service S --type pkg/srv/Name --response JSON
  service-client --service S --type pkg/srv/Name --request JSON
      prints {"request": ...} per request served / {"response": ...}
  action-server --action A --type pkg/action/Name --feedback JSON --result JSON [--feedback-count N]
      prints {"goal": ...}; sends N feedback messages, then succeeds
  action-client --action A --type pkg/action/Name --goal FILE[@S] [--goal ...]
      sends each goal in turn (with @S: cancels it S seconds after sending); prints {"run": i, "accepted": ...},
      {"run": i, "feedback": ...}, {"run": i, "cancel": ...},
      {"run": i, "status": code, "result": ...}
  camera [--topic T ...]
      subscribes to camera topics and joint states (sensor_msgs/Image,
      CameraInfo or JointState by name, rclpy's default QoS) and prints a
      summary of each message: {"topic", "stamp_ns", "width", "height",
      ...; images: "encoding", "step", "sha256" of the data; infos: "k",
      "distortion_model"; joint states: "name", "position"}
  camera-driver [--seconds S]
      a camera driver as realsense2_camera publishes: bgr8 colour, 16UC1
      aligned depth (mm) and camera_info at 10 Hz (sensor-data QoS), and
      the camera's pose in the tray frame on /tf_static; 160x120 frames of
      a tilted floor whose pixels follow camera_pattern(); prints
      {"published": n, "stamp_ns": ...} per frame
  joint-command --topic T --names a,b,.. --start q0,q1,.. --step S --count N [--period P]
      streams N one-point JointTrajectory commands from --start, joint 0
      moved by S rad each, P s apart; prints {"sent": N, "final": [...]}
  params --params-file F --node /ns/name
      prints {"parameters": {name: {"type": ..., "value": ...}}} as rclpy
      reads the file for that node
"""
import argparse
import array
import hashlib
import importlib
import json
import os
import signal
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.action import ActionClient, ActionServer, CancelResponse, GoalResponse
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

DISCOVERY_TIMEOUT = 30.0

_print_lock = threading.Lock()


def emit(obj):
    with _print_lock:
        print(json.dumps(obj), flush=True)


# --- JSON <-> rclpy messages ----------------------------------------------------

def interface_class(ros_name):
    """`pkg/msg/Name`, `pkg/srv/Name_Request` or `pkg/action/Name_Goal` (the
    names rosidl gives the messages of services and actions) -> class."""
    pkg, kind, name = ros_name.split("/")
    module = importlib.import_module(f"{pkg}.{kind}")
    if kind == "msg":
        return getattr(module, name)
    base, part = name.rsplit("_", 1)
    return getattr(getattr(module, base), part)


def interface_type(ros_name):
    """`pkg/srv/Name` or `pkg/action/Name` -> the service or action class."""
    pkg, kind, name = ros_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def element_type(field_type):
    """'sequence<double>' -> 'double'; 'double[9]' -> 'double'; else None."""
    if field_type.startswith("sequence<"):
        return field_type[len("sequence<"):-1].split(",")[0].strip()
    if field_type.endswith("]"):
        return field_type[: field_type.index("[")]
    return None


def nested_class(type_name):
    """'std_msgs/Header' (as rclpy names nested types) -> class."""
    if "/" not in type_name:
        return None
    parts = type_name.split("/")
    pkg, name = parts[0], parts[-1]
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def from_json(cls, value):
    msg = cls()
    fields = cls.get_fields_and_field_types()
    if set(fields) != set(value):
        raise ValueError(f"{cls.__name__}: fields {sorted(fields)} != JSON keys {sorted(value)}")
    for field, field_type in fields.items():
        setattr(msg, field, field_from_json(field_type, value[field]))
    return msg


def field_from_json(field_type, v):
    element = element_type(field_type)
    if element is None:
        return scalar_from_json(field_type, v)
    return [scalar_from_json(element, x) for x in v]


def scalar_from_json(type_name, v):
    cls = nested_class(type_name)
    if cls is not None:
        return from_json(cls, v)
    if type_name == "octet":
        return bytes([v])
    return v


def to_json(msg):
    return {field: field_to_json(field_type, getattr(msg, field))
            for field, field_type in msg.get_fields_and_field_types().items()}


def field_to_json(field_type, v):
    element = element_type(field_type)
    if element is None:
        return scalar_to_json(field_type, v)
    if isinstance(v, (array.array, np.ndarray)):
        return v.tolist()
    return [scalar_to_json(element, x) for x in v]


def scalar_to_json(type_name, v):
    if hasattr(v, "get_fields_and_field_types"):
        return to_json(v)
    if type_name == "octet":
        return v[0]
    if isinstance(v, np.generic):
        return v.item()
    return v


def load_goldens(path):
    """{ROS type name: [sample values]} from cdr_golden.json."""
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    out = {}
    for case in doc["cases"]:
        out.setdefault(case["type"], []).append(case["value"])
    return out


# --- QoS profiles as rclpy users write them --------------------------------------

def profile(name):
    if name == "default":
        return QoSProfile(depth=10)
    if name == "sensor_data":
        return qos_profile_sensor_data
    if name == "latched":
        return QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                          reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    raise SystemExit(f"unknown QoS profile {name!r}")


def spin_forever(node, executor=None):
    """Spins until the test stops the peer (SIGTERM, see main)."""
    if executor is None:
        rclpy.spin(node)
    else:
        executor.add_node(node)
        executor.spin()


# --- commands --------------------------------------------------------------------

def cmd_topics(args):
    goldens = load_goldens(args.goldens)
    node = Node("rclpy_topics_peer")
    qos = QoSProfile(depth=10)
    publishers = []
    seen = set()

    def on_message(type_name):
        def callback(msg):
            value = to_json(msg)
            key = json.dumps(value, sort_keys=True)
            if (type_name, key) not in seen:
                seen.add((type_name, key))
                emit({"type": type_name, "value": value})
        return callback

    for type_name, samples in sorted(goldens.items()):
        if type_name.split("/")[1] != "msg":
            continue  # service and action messages travel in their own tests
        cls = interface_class(type_name)
        pkg, _, name = type_name.split("/")
        pub = node.create_publisher(cls, f"/interop/to_rust/{pkg}/{name}", qos)
        publishers.append((pub, [from_json(cls, v) for v in samples]))
        node.create_subscription(cls, f"/interop/to_rclpy/{pkg}/{name}", on_message(type_name), qos)

    tick = [0]

    def publish():
        for pub, msgs in publishers:
            pub.publish(msgs[tick[0] % len(msgs)])
        tick[0] += 1

    node.create_timer(0.25, publish)
    emit({"ready": len(publishers)})
    spin_forever(node)


def emit_incompatible_qos(event):
    """rclpy saw a peer endpoint whose QoS cannot match ours."""
    emit({"event": "incompatible_qos", "total_count": event.total_count,
          "policy": str(event.last_policy_kind)})


def cmd_qos_publish(args):
    node = Node("rclpy_qos_publisher")
    pub = node.create_publisher(String, args.topic, profile(args.profile),
                                event_callbacks=PublisherEventCallbacks(incompatible_qos=emit_incompatible_qos))
    sent = [0]

    def publish():
        if sent[0] < args.count:
            pub.publish(String(data=f"{args.topic}#{sent[0]}"))
            sent[0] += 1
            if sent[0] == args.count:
                emit({"published": sent[0]})

    node.create_timer(args.period, publish)
    spin_forever(node)


def cmd_qos_subscribe(args):
    node = Node("rclpy_qos_subscriber")
    node.create_subscription(String, args.topic, lambda m: emit({"data": m.data}), profile(args.profile),
                             event_callbacks=SubscriptionEventCallbacks(incompatible_qos=emit_incompatible_qos))
    emit({"ready": True})
    spin_forever(node)


def cmd_service_server(args):
    srv_type = interface_type(args.type)
    response = json.loads(args.response)
    node = Node("rclpy_service_server")

    def serve(request, reply):
        emit({"request": to_json(request)})
        filled = from_json(srv_type.Response, response)
        for field in srv_type.Response.get_fields_and_field_types():
            setattr(reply, field, getattr(filled, field))
        return reply

    node.create_service(srv_type, args.service, serve)
    emit({"ready": True})
    spin_forever(node)


def cmd_service_client(args):
    srv_type = interface_type(args.type)
    node = Node("rclpy_service_client")
    client = node.create_client(srv_type, args.service)
    if not client.wait_for_service(timeout_sec=DISCOVERY_TIMEOUT):
        emit({"error": f"no server for {args.service} within {DISCOVERY_TIMEOUT} s"})
        return 1
    future = client.call_async(from_json(srv_type.Request, json.loads(args.request)))
    rclpy.spin_until_future_complete(node, future, timeout_sec=DISCOVERY_TIMEOUT)
    if not future.done():
        emit({"error": "no response"})
        return 1
    emit({"response": to_json(future.result())})
    return 0


def cmd_action_server(args):
    action_type = interface_type(args.type)
    feedback = json.loads(args.feedback)
    result = json.loads(args.result)
    node = Node("rclpy_action_server")

    def execute(goal_handle):
        emit({"goal": to_json(goal_handle.request)})
        for _ in range(args.feedback_count):
            goal_handle.publish_feedback(from_json(action_type.Feedback, feedback))
            time.sleep(0.1)
        goal_handle.succeed()
        return from_json(action_type.Result, result)

    ActionServer(node, action_type, args.action, execute_callback=execute,
                 goal_callback=lambda goal: GoalResponse.ACCEPT,
                 cancel_callback=lambda handle: CancelResponse.ACCEPT)
    emit({"ready": True})
    spin_forever(node, MultiThreadedExecutor(num_threads=2))


def cmd_action_client(args):
    action_type = interface_type(args.type)
    node = Node("rclpy_action_client")
    client = ActionClient(node, action_type, args.action)
    if not client.wait_for_server(timeout_sec=DISCOVERY_TIMEOUT):
        emit({"error": f"no action server {args.action} within {DISCOVERY_TIMEOUT} s"})
        return 1
    for run, spec in enumerate(args.goal):
        path, _, cancel_s = spec.partition("@")
        cancel_s = float(cancel_s) if cancel_s else None
        with open(path, encoding="utf-8") as f:
            goal = from_json(action_type.Goal, json.load(f))
        send = client.send_goal_async(
            goal, feedback_callback=lambda fb, run=run: emit({"run": run, "feedback": to_json(fb.feedback)}))
        rclpy.spin_until_future_complete(node, send, timeout_sec=DISCOVERY_TIMEOUT)
        handle = send.result()
        emit({"run": run, "accepted": bool(handle and handle.accepted)})
        if not handle or not handle.accepted:
            continue
        result = handle.get_result_async()
        if cancel_s is not None:
            deadline = time.monotonic() + cancel_s
            while time.monotonic() < deadline and not result.done():
                rclpy.spin_once(node, timeout_sec=0.05)
            cancel = handle.cancel_goal_async()
            rclpy.spin_until_future_complete(node, cancel, timeout_sec=DISCOVERY_TIMEOUT)
            answer = cancel.result()
            emit({"run": run, "cancel": {"return_code": answer.return_code,
                                         "goals_canceling": len(answer.goals_canceling)}})
        rclpy.spin_until_future_complete(node, result, timeout_sec=120.0)
        if not result.done():
            emit({"run": run, "error": "no result within 120 s"})
            return 1
        emit({"run": run, "status": result.result().status, "result": to_json(result.result().result)})
    return 0


def cmd_episode(args):
    """An rclpy tool running one adaptive episode: RunEpisode to the
    planner node, its feedback followed, and the loop's topics watched
    (/scoop/chosen_action, /scoop/predictions, /scoop/result)."""
    from scoop_msgs.action import RunEpisode
    from scoop_msgs.msg import ScoopAction, ScoopPredictions, ScoopResult
    node = Node("rclpy_episode")
    qos = QoSProfile(depth=10)
    node.create_subscription(ScoopAction, "/scoop/chosen_action",
                             lambda m: emit({"chosen_action": {"grid_index": m.grid_index, "x": m.x, "y": m.y}}), qos)
    node.create_subscription(ScoopPredictions, "/scoop/predictions",
                             lambda m: emit({"predictions": {"observation_id": m.observation_id, "episode_id": m.episode_id,
                                                             "support_size": m.support_size, "n": len(m.mean),
                                                             "n_std": len(m.std)}}), qos)
    node.create_subscription(ScoopResult, "/scoop/result",
                             lambda m: emit({"scoop_result": {"episode_id": m.episode_id, "attempt": m.attempt,
                                                              "volume_cm3": m.volume_cm3, "status": m.status,
                                                              "grid_index": m.action.grid_index}}), qos)
    client = ActionClient(node, RunEpisode, "/scoop/run_episode")
    if not client.wait_for_server(timeout_sec=DISCOVERY_TIMEOUT):
        emit({"error": f"no RunEpisode server within {DISCOVERY_TIMEOUT} s"})
        return 1
    goal = RunEpisode.Goal(episode_id=args.episode_id, threshold_cm3=args.threshold,
                           max_attempts=args.max_attempts, policy=args.policy, ucb_gamma=-1.0)
    send = client.send_goal_async(goal, feedback_callback=lambda fb: emit({"feedback": {
        "attempt": fb.feedback.last_result.attempt, "volume_cm3": fb.feedback.last_result.volume_cm3,
        "predicted_mean_cm3": fb.feedback.last_result.predicted_mean_cm3,
        "grid_index": fb.feedback.last_result.action.grid_index}}))
    rclpy.spin_until_future_complete(node, send, timeout_sec=DISCOVERY_TIMEOUT)
    handle = send.result()
    emit({"accepted": bool(handle and handle.accepted)})
    if not handle or not handle.accepted:
        return 1
    result = handle.get_result_async()
    rclpy.spin_until_future_complete(node, result, timeout_sec=args.timeout)
    if not result.done():
        emit({"error": f"no result within {args.timeout} s"})
        return 1
    r = result.result().result
    # Let the last result and predictions arrive too.
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    emit({"episode": {"success": r.success, "attempts": r.attempts, "message": r.message,
                      "results": [{"attempt": s.attempt, "volume_cm3": s.volume_cm3, "status": s.status,
                                   "grid_index": s.action.grid_index} for s in r.results]}})
    return 0


def camera_summary(topic, msg):
    stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    if hasattr(msg, "position"):
        return {"topic": topic, "stamp_ns": stamp_ns, "name": list(msg.name),
                "position": [float(v) for v in msg.position]}
    out = {"topic": topic, "stamp_ns": stamp_ns, "frame_id": msg.header.frame_id,
           "width": msg.width, "height": msg.height}
    if hasattr(msg, "encoding"):
        out.update(encoding=msg.encoding, step=msg.step, sha256=hashlib.sha256(bytes(msg.data)).hexdigest())
    else:
        out.update(k=[float(v) for v in msg.k], distortion_model=msg.distortion_model)
    return out


def cmd_camera(args):
    from sensor_msgs.msg import CameraInfo, Image, JointState
    node = Node("rclpy_camera_listener")
    for topic in args.topic:
        cls = CameraInfo if topic.endswith("camera_info") else JointState if topic.endswith("joint_states") else Image
        node.create_subscription(cls, topic, lambda m, t=topic: emit(camera_summary(t, m)), QoSProfile(depth=10))
    emit({"ready": True})
    spin_forever(node)


CAMERA_W, CAMERA_H, CAMERA_F = 160, 120, 150.0


def camera_pattern(seq):
    """Colour (bgr8) and depth (mm) of frame `seq`: a floor tilted along
    the image's u axis under a camera 1 m above the tray looking down,
    colour varying with u, v and the frame (as exposure would)."""
    u = np.arange(CAMERA_W, dtype=np.int64)[None, :]
    v = np.arange(CAMERA_H, dtype=np.int64)[:, None]
    depth = (950 - (u // 4) + 0 * v).astype(np.uint16)
    c = np.arange(3, dtype=np.int64)[None, None, :]
    bgr = ((2 * u[..., None] + 3 * v[..., None] + 40 * c + seq) % 200 + 20).astype(np.uint8)
    return bgr, depth


def cmd_camera_driver(args):
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import TransformStamped
    from sensor_msgs.msg import CameraInfo, Image
    from std_msgs.msg import Header
    from tf2_msgs.msg import TFMessage
    node = Node("rclpy_camera_driver", namespace="/camera")
    color = node.create_publisher(Image, "/camera/color/image_raw", qos_profile_sensor_data)
    depth = node.create_publisher(Image, "/camera/aligned_depth_to_color/image_raw", qos_profile_sensor_data)
    info = node.create_publisher(CameraInfo, "/camera/color/camera_info", qos_profile_sensor_data)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    tf_static = node.create_publisher(TFMessage, "/tf_static", latched)
    frame_id = "camera_color_optical_frame"
    # Looking straight down from 1 m over the tray's centre: optical z
    # down, x along the tray's x (a half turn about x).
    pose = TransformStamped()
    pose.header = Header(stamp=node.get_clock().now().to_msg(), frame_id="tray")
    pose.child_frame_id = frame_id
    pose.transform.translation.x, pose.transform.translation.y, pose.transform.translation.z = 0.45, 0.3, 1.0
    pose.transform.rotation.x, pose.transform.rotation.w = 1.0, 0.0
    tf_static.publish(TFMessage(transforms=[pose]))
    k = [CAMERA_F, 0.0, (CAMERA_W - 1) / 2, 0.0, CAMERA_F, (CAMERA_H - 1) / 2, 0.0, 0.0, 1.0]
    end = time.monotonic() + args.seconds
    seq = 0
    while time.monotonic() < end:
        header = Header(stamp=node.get_clock().now().to_msg(), frame_id=frame_id)
        bgr, mm = camera_pattern(seq)
        color.publish(Image(header=header, height=CAMERA_H, width=CAMERA_W, encoding="bgr8",
                            is_bigendian=0, step=CAMERA_W * 3, data=bgr.tobytes()))
        depth.publish(Image(header=header, height=CAMERA_H, width=CAMERA_W, encoding="16UC1",
                            is_bigendian=0, step=CAMERA_W * 2, data=mm.astype("<u2").tobytes()))
        info.publish(CameraInfo(header=header, height=CAMERA_H, width=CAMERA_W, distortion_model="plumb_bob",
                                d=[0.0] * 5, k=k, r=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                                p=[k[0], 0.0, k[2], 0.0, 0.0, k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0]))
        emit({"published": seq + 1, "stamp_ns": header.stamp.sec * 1_000_000_000 + header.stamp.nanosec})
        seq += 1
        rclpy.spin_once(node, timeout_sec=0)
        time.sleep(0.1)
    spin_forever(node)


def cmd_joint_command(args):
    """Streams one-point JointTrajectory commands, as a teleop or servo node
    drives a joint_trajectory_controller: from --start, joint 0 moves by
    --step rad per --period s, --count times."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    node = Node("rclpy_joint_commander")
    pub = node.create_publisher(JointTrajectory, args.topic, QoSProfile(depth=10))
    names = args.names.split(",")
    q = [float(v) for v in args.start.split(",")]
    time.sleep(1.0)  # discovery
    for _ in range(args.count):
        q[0] += args.step
        point = JointTrajectoryPoint(positions=list(q), time_from_start=Duration(nanosec=int(args.period * 1e9)))
        pub.publish(JointTrajectory(joint_names=names, points=[point]))
        rclpy.spin_once(node, timeout_sec=0)
        time.sleep(args.period)
    emit({"sent": args.count, "final": q})
    spin_forever(node)


def cmd_params(args):
    namespace, _, name = args.node.rpartition("/")
    rclpy.init(args=["--ros-args", "--params-file", args.params_file], signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Node(name, namespace=namespace or "/", automatically_declare_parameters_from_overrides=True)
        names = node.list_parameters([], 0).names
        out = {}
        for p in node.get_parameters(names):
            value = p.value
            if isinstance(value, (array.array, np.ndarray)):
                value = value.tolist()
            elif isinstance(value, tuple):
                value = list(value)
            out[p.name] = {"type": p.type_.name, "value": value}
        emit({"node": node.get_fully_qualified_name(), "parameters": out})
        node.destroy_node()
    finally:
        rclpy.shutdown()
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("topics")
    p.add_argument("--goldens", required=True)
    for name in ("qos-publish", "qos-subscribe"):
        p = sub.add_parser(name)
        p.add_argument("--profile", required=True, choices=["default", "sensor_data", "latched"])
        p.add_argument("--topic", required=True)
        if name == "qos-publish":
            p.add_argument("--count", type=int, default=1_000_000)
            p.add_argument("--period", type=float, default=0.1)
    for name in ("service-server", "service-client"):
        p = sub.add_parser(name)
        p.add_argument("--service", required=True)
        p.add_argument("--type", required=True)
        p.add_argument("--response" if name == "service-server" else "--request", required=True)
    p = sub.add_parser("action-server")
    p.add_argument("--action", required=True)
    p.add_argument("--type", required=True)
    p.add_argument("--feedback", required=True)
    p.add_argument("--result", required=True)
    p.add_argument("--feedback-count", type=int, default=3)
    p = sub.add_parser("action-client")
    p.add_argument("--action", required=True)
    p.add_argument("--type", required=True)
    p.add_argument("--goal", action="append", required=True, help="FILE, or FILE@S to cancel after S seconds")
    p = sub.add_parser("episode")
    p.add_argument("--episode-id", required=True)
    p.add_argument("--threshold", type=float, required=True)
    p.add_argument("--max-attempts", type=int, default=10)
    p.add_argument("--policy", default="")
    p.add_argument("--timeout", type=float, default=400.0)
    p = sub.add_parser("camera")
    p.add_argument("--topic", action="append", required=True)
    p = sub.add_parser("camera-driver")
    p.add_argument("--seconds", type=float, default=120.0)
    p = sub.add_parser("joint-command")
    p.add_argument("--topic", required=True)
    p.add_argument("--names", required=True)
    p.add_argument("--start", required=True)
    p.add_argument("--step", type=float, required=True)
    p.add_argument("--period", type=float, default=0.01)
    p.add_argument("--count", type=int, required=True)
    p = sub.add_parser("params")
    p.add_argument("--params-file", required=True)
    p.add_argument("--node", required=True)
    args = ap.parse_args()

    # The test stops a peer with SIGTERM once it has read what it needs;
    # every line is flushed as written, so leave at once, without rclpy's
    # own handler shutting the context down under a spinning executor.
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: os._exit(0))
    if args.command == "params":
        return cmd_params(args)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        handler = {
            "topics": cmd_topics,
            "qos-publish": cmd_qos_publish,
            "qos-subscribe": cmd_qos_subscribe,
            "service-server": cmd_service_server,
            "service-client": cmd_service_client,
            "action-server": cmd_action_server,
            "action-client": cmd_action_client,
            "camera": cmd_camera,
            "camera-driver": cmd_camera_driver,
            "episode": cmd_episode,
            "joint-command": cmd_joint_command,
        }[args.command]
        return handler(args) or 0
    finally:
        rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
