#!/usr/bin/env python3
"""Golden CDR bytes for every message type of scoop_msgs, from an independent
implementation: the `rosbags` package parses our .msg/.srv/.action files (and
uses its own built-in ROS 2 Jazzy definitions for the standard messages) and
serializes deterministic sample values.

The Rust test msgs/tests/golden_cdr.rs builds the same values from the JSON,
encodes them with cdr-encoding and compares bytes; it also decodes the golden
bytes and compares values.

    python3 msgs/scripts/make_cdr_goldens.py [--out msgs/tests/golden/cdr_golden.json]
"""
import argparse
import json
import pathlib
import sys

import numpy as np
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from rosbags.typesys.store import Nodetype

PKG_DIR = pathlib.Path(__file__).resolve().parent.parent

# Standard messages the suite uses; their definitions come from rosbags' own
# Jazzy type store, not from us.
STANDARD_TYPES = [
    "builtin_interfaces/msg/Time",
    "builtin_interfaces/msg/Duration",
    "std_msgs/msg/Header",
    "std_msgs/msg/String",
    "std_msgs/msg/ColorRGBA",
    "std_msgs/msg/MultiArrayDimension",
    "std_msgs/msg/MultiArrayLayout",
    "std_msgs/msg/Float64MultiArray",
    "geometry_msgs/msg/Point",
    "geometry_msgs/msg/Quaternion",
    "geometry_msgs/msg/Vector3",
    "geometry_msgs/msg/Pose",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/Transform",
    "geometry_msgs/msg/TransformStamped",
    "geometry_msgs/msg/Wrench",
    "geometry_msgs/msg/WrenchStamped",
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage",
    "sensor_msgs/msg/RegionOfInterest",
    "sensor_msgs/msg/CameraInfo",
    "sensor_msgs/msg/JointState",
    "trajectory_msgs/msg/JointTrajectoryPoint",
    "trajectory_msgs/msg/JointTrajectory",
    "tf2_msgs/msg/TFMessage",
    "rosgraph_msgs/msg/Clock",
    "visualization_msgs/msg/UVCoordinate",
    "visualization_msgs/msg/MeshFile",
    "visualization_msgs/msg/Marker",
]

NUMPY_DTYPES = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8,
    "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16, "int32": np.int32,
    "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64,
    "float32": np.float32, "float64": np.float64,
}
INT_RANGES = {
    "int8": (-128, 127), "uint8": (0, 255), "byte": (0, 255), "char": (0, 255),
    "int16": (-32768, 32767), "uint16": (0, 65535),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
}


def project_types():
    """Our interface files, as rosbags type definitions.

    A .srv / .action is split at its '---' lines into the messages rosidl
    generates (X_Request/X_Response, X_Goal/X_Result/X_Feedback). They are
    registered under `scoop_msgs/msg/` (rosbags mangles other kinds) and
    reported under their ROS name `scoop_msgs/<kind>/<Name>`.
    Returns (definitions, [(ROS name, registered name)]).
    """
    types = {}
    names = []
    for path in sorted((PKG_DIR / "msg").glob("*.msg")):
        name = f"scoop_msgs/msg/{path.stem}"
        types.update(get_types_from_msg(path.read_text(), name))
        names.append((name, name))
    for kind, suffixes in (("srv", ["Request", "Response"]),
                           ("action", ["Goal", "Result", "Feedback"])):
        for path in sorted((PKG_DIR / kind).glob(f"*.{kind}")):
            parts = split_sections(path.read_text())
            if len(parts) != len(suffixes):
                sys.exit(f"{path}: expected {len(suffixes)} sections, found {len(parts)}")
            for text, suffix in zip(parts, suffixes):
                # rosbags resolves unqualified names within the type's own
                # package and kind; qualify project messages explicitly.
                text = qualify_project_refs(text)
                registered = f"scoop_msgs/msg/{path.stem}_{suffix}"
                types.update(get_types_from_msg(text, registered))
                names.append((f"scoop_msgs/{kind}/{path.stem}_{suffix}", registered))
    return types, names


def split_sections(text):
    sections, current = [], []
    for line in text.splitlines():
        if line.strip() == "---":
            sections.append("\n".join(current))
            current = []
        else:
            current.append(line)
    sections.append("\n".join(current))
    return sections


def qualify_project_refs(text):
    own = {p.stem for p in (PKG_DIR / "msg").glob("*.msg")}
    out = []
    for line in text.splitlines():
        words = line.split()
        if words and not line.lstrip().startswith("#"):
            base = words[0].split("[")[0]
            if base in own:
                line = line.replace(base, f"scoop_msgs/msg/{base}", 1)
        out.append(line)
    return "\n".join(out)


class SampleMaker:
    """Deterministic, distinct sample values that exercise CDR alignment:
    odd-length strings, short sequences, values that are exact in binary."""

    def __init__(self, store):
        self.store = store
        self.counter = 0

    def tick(self):
        self.counter += 1
        return self.counter

    def base(self, typ):
        n = self.tick()
        if typ == "bool":
            return n % 2 == 1
        if typ == "string":
            return ["", "tray", "scoop_tip", "rgb8", "caf\u00e9 \u00fc", "camera_color_optical_frame"][n % 6] + ("x" * (n % 3))
        if typ in ("float32", "float64"):
            return (n % 97) * 0.25 - 7.5
        lo, hi = INT_RANGES[typ]
        # Alternate small values and values near the extremes of the range.
        return [n % 50 + lo if lo < 0 else n % 50, hi - n % 7, lo + n % 5][n % 3]

    def value(self, nodetype, detail, *, json_mode):
        if nodetype == Nodetype.BASE:
            return self.base(detail[0])
        if nodetype == Nodetype.NAME:
            return self.message(detail, json_mode=json_mode)
        if nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            (subtype, subdetail), length = detail
            if nodetype == Nodetype.SEQUENCE:
                length = self.tick() % 4
            items = [self.value(subtype, subdetail, json_mode=json_mode) for _ in range(length)]
            return items
        raise ValueError(f"unknown node type {nodetype}")

    def message(self, typename, *, json_mode):
        _consts, fields = self.store.fielddefs[typename]
        return {fname: self.value(nt, det, json_mode=json_mode) for fname, (nt, det) in fields}


def to_rosbags(store, typename, value):
    """Turns a plain JSON-like value into rosbags message objects."""
    _consts, fields = store.fielddefs[typename]
    cls = store.types[typename]
    kwargs = {}
    for fname, (nt, det) in fields:
        kwargs[fname] = to_rosbags_field(store, nt, det, value[fname])
    return cls(**kwargs)


def to_rosbags_field(store, nt, det, v):
    if nt == Nodetype.BASE:
        return v  # samples are exact in every width, see SampleMaker
    if nt == Nodetype.NAME:
        return to_rosbags(store, det, v)
    (subtype, subdetail), _length = det
    if subtype == Nodetype.BASE and subdetail[0] in NUMPY_DTYPES:
        return np.array(v, dtype=NUMPY_DTYPES[subdetail[0]])
    return [to_rosbags_field(store, subtype, subdetail, x) for x in v]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(PKG_DIR / "tests" / "golden" / "cdr_golden.json"))
    args = ap.parse_args()

    store = get_typestore(Stores.ROS2_JAZZY)
    types, project_names = project_types()
    store.register(types)

    maker = SampleMaker(store)
    cases = []
    for ros_name, typename in [(t, t) for t in STANDARD_TYPES] + project_names:
        # Two samples per type: different lengths shift alignment differently.
        for _ in range(2):
            value = maker.message(typename, json_mode=True)
            msg = to_rosbags(store, typename, value)
            cdr = bytes(store.serialize_cdr(msg, typename))
            back = store.deserialize_cdr(cdr, typename)
            if bytes(store.serialize_cdr(back, typename)) != cdr:
                sys.exit(f"{typename}: rosbags round trip is not stable")
            cases.append({"type": ros_name, "value": value, "cdr_hex": cdr.hex()})

    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "generator": "msgs/scripts/make_cdr_goldens.py",
        "serializer": "rosbags typestore ROS2_JAZZY serialize_cdr (little endian, XCDR1)",
        "cases": cases,
    }
    out.write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    print(f"wrote {len(cases)} cases for {len(cases) // 2} types to {out}")


if __name__ == "__main__":
    main()
