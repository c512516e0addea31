#!/usr/bin/env python3
"""Reads a scoop dataset the way a Python / PyTorch user would, with only
json, numpy and safetensors, and prints a JSON summary the Rust test
checks. Usage: read_dataset.py <dataset dir>"""
import json
import pathlib
import sys

import numpy as np
from safetensors.numpy import load_file


def main():
    root = pathlib.Path(sys.argv[1])
    manifest = json.loads((root / "manifest.json").read_text())
    out = {"format": manifest["format"], "version": manifest["version"], "splits": {}}
    for name, entry in manifest["splits"].items():
        t = load_file(str(root / entry["file"]))
        n = t["volume_cm3"].shape[0]
        assert t["actions"].shape == (n, 5), t["actions"].shape
        assert t["patch_rgb"].dtype == np.uint8
        out["splits"][name] = {
            "n": int(n),
            "terrains": int(t["frame_rgb"].shape[0]),
            "patch_shape": list(t["patch_depth"].shape[1:]),
            "frame_shape": list(t["frame_rgb"].shape[1:]),
            "volume_sum": float(t["volume_cm3"].astype(np.float64).sum()),
            "first_action": [float(v) for v in t["actions"][0]],
        }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
