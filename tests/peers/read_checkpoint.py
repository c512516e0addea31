#!/usr/bin/env python3
"""Loads a scoop model checkpoint with nothing but json, numpy and
safetensors, and recomputes the deep mean (CNN + mean head) in NumPy for
the patches and action features of an inputs file, independently of
libtorch. Prints {"method", "tensors": {name: shape}, "mean": [...]}.

    read_checkpoint.py <checkpoint dir> <inputs.safetensors>
"""
import json
import sys

import numpy as np
from safetensors.numpy import load_file


def conv3x3_s2(x, w, b):
    """x [N, C, H, W], w [O, C, 3, 3]; stride 2, padding 1."""
    n, c, h, wd = x.shape
    xp = np.pad(x, ((0, 0), (0, 0), (1, 1), (1, 1)))
    ho, wo = (h + 1) // 2, (wd + 1) // 2
    out = np.zeros((n, w.shape[0], ho, wo), dtype=np.float64)
    for i in range(3):
        for j in range(3):
            patch = xp[:, :, i:i + 2 * ho:2, j:j + 2 * wo:2]
            out += np.einsum("nchw,oc->nohw", patch, w[:, :, i, j])
    return out + b[None, :, None, None]


def main():
    ckpt, inputs = sys.argv[1], sys.argv[2]
    card = json.load(open(f"{ckpt}/model.json"))
    assert card["format"] == "kcmd-scoop-model" and card["version"] == 1, card["format"]
    t = {k: v.astype(np.float64) for k, v in load_file(f"{ckpt}/weights.safetensors").items()}
    x = load_file(inputs)
    h = x["patches"].astype(np.float64)
    i = 0
    while f"feature.conv{i}.weight" in t:
        h = np.maximum(conv3x3_s2(h, t[f"feature.conv{i}.weight"], t[f"feature.conv{i}.bias"]), 0.0)
        i += 1
    assert i == len(card["model"]["conv_channels"]), (i, card["model"]["conv_channels"])
    h = np.maximum(h.reshape(h.shape[0], -1) @ t["feature.fc.weight"].T + t["feature.fc.bias"], 0.0)
    h = np.concatenate([h, x["action"].astype(np.float64)], axis=1)
    layers = len(card["model"]["mean_hidden"]) + 1
    for k in range(layers):
        h = h @ t[f"mean.fc{k}.weight"].T + t[f"mean.fc{k}.bias"]
        if k < layers - 1:
            h = np.maximum(h, 0.0)
    mean_cm3 = h[:, 0] * card["model"]["volume_scale"]
    print(json.dumps({"method": card["method"], "tensors": {k: list(v.shape) for k, v in t.items()},
                      "mean": mean_cm3.tolist()}))


if __name__ == "__main__":
    main()
