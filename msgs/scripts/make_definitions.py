#!/usr/bin/env python3
"""Message definitions of every topic type the suite uses, as a rosbag2
bag's schemas carry them (`ros2msg`: the type's fields, then each type it
uses after a line of 80 '=' and `MSG: package/Name`), with each type's
RIHS01 hash, from an independent implementation: the `rosbags` package's
own ROS 2 Jazzy definitions for the standard messages and our .msg files
for scoop_msgs (registered as make_cdr_goldens.py registers them).

scoop_bag embeds the output; its tests check it against msgs/msg/*.msg and
regenerate it with this script.

    python3 msgs/scripts/make_definitions.py [--out msgs/definitions/ros2msg.json]
"""
import argparse
import json
import pathlib

from rosbags.typesys import Stores, get_typestore

from make_cdr_goldens import PKG_DIR, STANDARD_TYPES, project_types


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path,
                        default=PKG_DIR / "definitions" / "ros2msg.json")
    args = parser.parse_args()
    store = get_typestore(Stores.ROS2_JAZZY)
    types, names = project_types()
    store.register(types)
    topic_types = STANDARD_TYPES + [ros for ros, registered in names
                                    if ros.startswith("scoop_msgs/msg/")]
    out = {}
    for name in topic_types:
        msgdef, _ = store.generate_msgdef(name, ros_version=2)
        out[name] = {"msgdef": msgdef, "rihs01": store.hash_rihs01(name)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"generator": "rosbags (ROS2_JAZZY store)",
                                    "types": out}, indent=1, sort_keys=True) + "\n")
    print(f"{len(out)} definitions -> {args.out}")


if __name__ == "__main__":
    main()
