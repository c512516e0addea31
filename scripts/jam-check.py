#!/usr/bin/env python3
"""What knowing the jams would be worth in the simulated deployment, and
what a jam model that reads the ground gets of it (README, "Stopped
ground"). An offline check, not part of the suite.

On the test database (`--data`) and SL's 0-shot means (`--scoops`: the
scoops.csv of `scoop eval residuals --methods sl --scoops`), replays SL's
greedy deployment (B = the terrain's 5th largest volume) with:
  - the scoops that jam never tried (an oracle bound);
  - a jam model: a logistic on depth, stiffness, the swept ground's rise,
    its maximum and roughness, the ground ahead and its colour, fitted on
    the training split, with a per-terrain logit offset (prior sd tau)
    updated by each terrain's recorded jams; scoring by the chance of no
    jam times the chance an unjammed scoop reaches B ("reach"), by the
    unjammed mean ("mean"), or passing over likely jams ("skip<p>");
each with and without the loop's stopped-ground rule (drag midpoints
within 6 cm, at least as deep less 5 mm).

    ~/.cache/scoop/venv/bin/python scripts/jam-check.py \
        --scoops reports/eval/planned_collection/ranking_top/scoops.csv
"""
import argparse
import csv
import json
from math import erf, sqrt

import numpy as np
from safetensors.numpy import load_file

DRAG_M, DEPTH_TOLERANCE_M = 0.06, 0.005


def features(d):
    """Per scoop, from its patch (rows along the drag from the start point,
    heights relative to it): the first 12 rows x the middle 20 columns are
    the ground a 6 cm drag of the 8 cm mouth sweeps."""
    a, pd = d["actions"], d["patch_depth"]
    rgb = d["patch_rgb"].astype(np.float32) / 255
    swept, ahead = pd[:, 0:12, 6:26], pd[:, 12:24, 6:26]
    rise = np.clip(1000 * swept.mean((1, 2)), -30, 30) / 10
    colour = rgb[:, 0:12, 6:26].reshape(len(a), -1, 3)
    depth, hard = (a[:, 3] - 0.055) / 0.015, a[:, 4] * 2 - 1
    return np.stack(
        [
            np.ones(len(a)), depth, hard, depth * hard, rise,
            np.clip(1000 * swept.max((1, 2)), -30, 40) / 10,
            np.clip(1000 * swept.std((1, 2)), 0, 20) / 5,
            np.clip(1000 * ahead.mean((1, 2)), -40, 40) / 10,
            depth * rise,
            *(colour.mean(1).T * 4 - 2),
            colour.std(1).mean(1) * 10,
        ],
        1,
    )


def fit_logistic(x, y, ridge=1.0):
    w = np.zeros(x.shape[1])
    for _ in range(60):
        p = 1 / (1 + np.exp(-x @ w))
        h = (x * (p * (1 - p) + 1e-9)[:, None]).T @ x + ridge * np.eye(len(w))
        w += np.linalg.solve(h, x.T @ (y - p) - ridge * w)
    return w


def auc(score, y):
    order = np.argsort(score)
    rank = np.empty(len(order))
    rank[order] = np.arange(1, len(order) + 1)
    n1 = y.sum()
    return (rank[y == 1].sum() - n1 * (n1 + 1) / 2) / (n1 * (len(y) - n1))


def drag_midpoints(a):
    return a[:, :2] + 0.5 * DRAG_M * np.stack([np.cos(a[:, 2]), np.sin(a[:, 2])], 1)


def deploy(policy, mu, v, jam, z, a, rule, tau=1.0, sigma=30.0):
    """Attempts until a recorded volume reaches B."""
    b = np.sort(v)[-5]
    mid = drag_midpoints(a)
    unjammed_mean = mu / np.maximum(1 - 1 / (1 + np.exp(-z)), 0.2)
    grid = np.linspace(-6, 6, 121)
    tried, stopped = [], []
    for k in range(len(v)):
        if policy == "oracle":
            score = np.where(jam > 0, -np.inf, mu)
        elif policy == "mean greedy":
            score = mu.copy()
        else:
            log_post = -0.5 * (grid / tau) ** 2
            for i in tried:
                log_post += jam[i] * (z[i] + grid) - np.logaddexp(0, z[i] + grid)
            post = np.exp(log_post - log_post.max())
            post /= post.sum()
            p_jam = (1 / (1 + np.exp(-(z[:, None] + grid[None, :]))) * post).sum(1)
            ok = [i for i in tried if jam[i] == 0]
            offset = np.sum(v[ok] - unjammed_mean[ok]) / (len(ok) + 1.0) if ok else 0.0
            if policy == "reach":
                x = (unjammed_mean + offset - b) / sigma
                score = (1 - p_jam) * 0.5 * (1 + np.vectorize(erf)(x / sqrt(2)))
            elif policy == "unjammed mean":
                score = (1 - p_jam) * (unjammed_mean + offset)
            else:
                score = np.where(p_jam > float(policy[4:]), mu - 1e6, mu)
        score = score.astype(float)
        score[tried] = -np.inf
        if rule:
            for j in np.where(np.isfinite(score))[0]:
                if any(
                    np.linalg.norm(mid[j] - mid[i]) < DRAG_M
                    and a[j, 3] >= a[i, 3] - DEPTH_TOLERANCE_M
                    for i in stopped
                ):
                    score[j] -= 1e7
        j = int(np.argmax(score))
        tried.append(j)
        if jam[j]:
            stopped.append(j)
        if v[j] >= b:
            return k + 1
    return len(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="data/sim")
    ap.add_argument("--scoops", required=True, help="scoops.csv of scoop eval residuals --scoops")
    args = ap.parse_args()
    train = load_file(f"{args.data}/train.safetensors")
    test = load_file(f"{args.data}/test.safetensors")
    manifest = json.load(open(f"{args.data}/manifest.json"))
    names = [t["name"] for t in manifest["splits"]["test"]["terrains"]]
    w = fit_logistic(features(train), train["status"].astype(float))
    x_test = features(test)
    print(f"jam model AUC: training split {auc(features(train) @ w, train['status']):.3f}, "
          f"test split {auc(x_test @ w, test['status']):.3f}")
    means = {}
    for r in csv.DictReader(open(args.scoops)):
        if r["method"] == "sl":
            means.setdefault((r["seed"], r["terrain"]), []).append(float(r["mean0_cm3"]))
    seeds = sorted({s for s, _ in means})
    print(f"SL seeds {', '.join(seeds)}; average and max attempts over the scoopable test terrains")
    for policy in ["mean greedy", "oracle", "reach", "unjammed mean", "skip0.5", "skip0.3", "skip0.2"]:
        for rule in (False, True):
            runs = []
            for seed in seeds:
                for t, name in enumerate(names):
                    if name == "single_cardboard_sheet":
                        continue
                    s = np.where(test["terrain"] == t)[0]
                    mu = np.array(means[(seed, name)])
                    runs.append(deploy(policy, mu, test["volume_cm3"][s], test["status"][s].astype(float),
                                       x_test[s] @ w, test["actions"][s], rule))
            label = f"{policy}{', stopped-ground rule' if rule else ''}"
            print(f"  {label:40s} {np.mean(runs):5.2f}  max {max(runs)}")


if __name__ == "__main__":
    main()
