#!/usr/bin/env python3
"""A Foxglove viewer stand-in for the tests: a WebSocket client speaking the
Foxglove protocol (foxglove.sdk.v1, the wire of foxglove.websocket.v1), and
a reader of the MCAP files the view writes. Messages are decoded with the
protobuf schemas the channels advertise (a FileDescriptorSet each), as
Foxglove itself decodes them. One JSON object per line on stdout.

  listen --url ws://127.0.0.1:PORT [--seconds S]
      connects, prints {"advertised": [...]} once every channel is
      subscribed, then receives until the server closes the connection (or
      S seconds pass) and prints {"received": {...}, "first": {...}}.
  mcap FILE
      prints {"channels": [...], "received": {...}, "first": {...},
      "frame_pairs": [[parent, child], ...]} from the file (mcap package,
      Foxglove's reader).
"""

import argparse
import base64
import json
import struct
import sys
import time

from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory


def emit(obj):
    print(json.dumps(obj), flush=True)


def message_class(schema_name, schema_bytes):
    """The protobuf class of `schema_name` from a FileDescriptorSet."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema_bytes)
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    while pending:
        left = []
        for f in pending:
            try:
                pool.Add(f)
            except Exception:
                left.append(f)
        if len(left) == len(pending):
            raise ValueError(f"{schema_name}: unresolvable files {[f.name for f in left]}")
        pending = left
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def summary(schema_name, msg):
    """What a test checks of a decoded message."""
    if schema_name == "foxglove.RawImage":
        data = bytes(msg.data)
        return {"width": msg.width, "height": msg.height, "encoding": msg.encoding,
                "step": msg.step, "frame_id": msg.frame_id, "bytes": len(data),
                "first_bytes": list(data[:12])}
    if schema_name == "foxglove.SceneUpdate":
        return {"entities": [
            {"id": e.id, "frame_id": e.frame_id, "arrows": len(e.arrows),
             "lines": [len(l.points) for l in e.lines], "texts": [t.text for t in e.texts]}
            for e in msg.entities]}
    if schema_name == "foxglove.Grid":
        return {"column_count": msg.column_count, "cell_stride": msg.cell_stride,
                "row_stride": msg.row_stride, "bytes": len(msg.data), "frame_id": msg.frame_id,
                "fields": [f.name for f in msg.fields]}
    if schema_name == "foxglove.FrameTransforms":
        return {"transforms": [[t.parent_frame_id, t.child_frame_id] for t in msg.transforms]}
    return json_format.MessageToDict(msg, preserving_proto_field_name=True,
                                     always_print_fields_with_no_presence=True)


class Decoder:
    def __init__(self):
        self.classes = {}
        self.received = {}
        self.first = {}
        self.kinds = {}
        # Every (parent, child) pair the transforms carried, in the order
        # first seen: which frames a file or stream holds at all.
        self.frame_pairs = []

    def add(self, topic, schema_name, schema_bytes):
        self.classes[topic] = message_class(schema_name, schema_bytes)
        self.kinds[topic] = schema_name
        self.received.setdefault(topic, 0)

    def message(self, topic, payload):
        msg = self.classes[topic].FromString(payload)
        self.received[topic] += 1
        kind = self.kinds[topic]
        if kind == "foxglove.FrameTransforms":
            for t in msg.transforms:
                pair = [t.parent_frame_id, t.child_frame_id]
                if pair not in self.frame_pairs:
                    self.frame_pairs.append(pair)
        # Keep the first of each topic, and for the scene the first that
        # shows the chosen scoop.
        if topic not in self.first or (
                kind == "foxglove.SceneUpdate"
                and "chosen_scoop" not in json.dumps(self.first[topic])):
            self.first[topic] = summary(kind, msg)


def cmd_listen(args):
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    deadline = time.monotonic() + args.seconds
    decoder = Decoder()
    channels = {}
    subscriptions = {}
    try:
        ws = connect(args.url, subprotocols=["foxglove.sdk.v1"], max_size=None,
                     open_timeout=30, close_timeout=5)
    except Exception as e:
        emit({"error": f"connect {args.url}: {e}"})
        return 1
    with ws:
        announced = False
        while time.monotonic() < deadline:
            try:
                frame = ws.recv(timeout=max(0.1, deadline - time.monotonic()))
            except TimeoutError:
                break
            except ConnectionClosed:
                break
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get("op") == "serverInfo":
                    emit({"server": op.get("name"), "capabilities": op.get("capabilities", [])})
                elif op.get("op") == "advertise":
                    subs = []
                    for ch in op["channels"]:
                        schema = ch.get("schema", "")
                        raw = base64.b64decode(schema) if ch.get("schemaEncoding") == "protobuf" else schema.encode()
                        channels[ch["id"]] = ch
                        if ch.get("encoding") == "protobuf":
                            decoder.add(ch["topic"], ch["schemaName"], raw)
                        sid = len(subscriptions) + 1
                        subscriptions[sid] = ch["id"]
                        subs.append({"id": sid, "channelId": ch["id"]})
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    if not announced:
                        emit({"advertised": [
                            {"topic": c["topic"], "encoding": c["encoding"],
                             "schemaName": c["schemaName"], "schemaEncoding": c.get("schemaEncoding")}
                            for c in channels.values()]})
                        announced = True
            else:
                if frame[0] != 0x01:
                    continue
                sid, _log_time = struct.unpack_from("<IQ", frame, 1)
                ch = channels[subscriptions[sid]]
                decoder.message(ch["topic"], frame[13:])
    emit({"received": decoder.received, "first": decoder.first})
    return 0


def cmd_mcap(args):
    from mcap.reader import make_reader

    decoder = Decoder()
    with open(args.file, "rb") as f:
        reader = make_reader(f)
        summary_ = reader.get_summary()
        channels = []
        for ch in summary_.channels.values():
            schema = summary_.schemas[ch.schema_id]
            channels.append({"topic": ch.topic, "encoding": ch.message_encoding,
                             "schemaName": schema.name, "schemaEncoding": schema.encoding})
            decoder.add(ch.topic, schema.name, schema.data)
        for _schema, channel, message in reader.iter_messages():
            decoder.message(channel.topic, message.data)
    emit({"channels": channels, "received": decoder.received, "first": decoder.first,
          "frame_pairs": decoder.frame_pairs})
    return 0


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("listen")
    p.add_argument("--url", required=True)
    p.add_argument("--seconds", type=float, default=120.0)
    p = sub.add_parser("mcap")
    p.add_argument("file")
    args = parser.parse_args()
    try:
        return {"listen": cmd_listen, "mcap": cmd_mcap}[args.cmd](args)
    except Exception as e:  # the test prints it
        emit({"error": f"{type(e).__name__}: {e}"})
        return 1


if __name__ == "__main__":
    sys.exit(main())
