#!/usr/bin/env python3
"""Reference debiased Sinkhorn divergences from POT (Python Optimal
Transport), independent of our Rust solver.

For uniform weights a, b and cost C = |x - y|^2 / 2 (geomloss' p = 2), POT's
log-domain solver gives the entropic plan P at eps = blur^2; the entropic
OT value is <P, C> + eps KL(P | a b^T) (geomloss' OT_eps), and the
divergence S = OT(x, y) - OT(x, x) / 2 - OT(y, y) / 2.

    python3 nodes/model/scripts/make_sinkhorn_goldens.py   (~90 s: POT's plain
    log-domain iterations are slow at eps = 0.0025; two of the nine solves stop
    at the iteration cap with marginal errors that leave the value ~1e-6 off.)

The goldens depend on no file of the repo, so the suite does not rerun this.
"""
import json
import os
import pathlib

import numpy as np
import ot

OUT = pathlib.Path(os.environ.get("SCOOP_GOLDEN_OUT") or
                   pathlib.Path(__file__).resolve().parent.parent / "tests" / "golden" / "sinkhorn.json")
BLUR = 0.05


def entropic_ot(x, y):
    a = np.full(len(x), 1.0 / len(x))
    b = np.full(len(y), 1.0 / len(y))
    C = 0.5 * ot.dist(x, y, metric="sqeuclidean")
    eps = BLUR ** 2
    P = ot.sinkhorn(a, b, C, reg=eps, method="sinkhorn_log", numItermax=100000, stopThr=1e-9)
    kl = np.sum(P * (np.log(np.maximum(P, 1e-300)) - np.log(np.outer(a, b))))
    return float(np.sum(P * C) + eps * kl)


def divergence(x, y):
    return entropic_ot(x, y) - 0.5 * entropic_ot(x, x) - 0.5 * entropic_ot(y, y)


def main():
    rng = np.random.default_rng(20261214)
    cases = []
    # Small clouds, a shifted pair, and one shaped like kCMD's points:
    # 134-d (normalised histograms / C1, action / C2, volume / C3).
    for n, m, d, shift, scale in [(12, 15, 2, 0.3, 0.4), (30, 40, 6, 0.1, 0.25), (50, 50, 134, 0.02, 0.06)]:
        x = rng.normal(size=(n, d)) * scale
        y = rng.normal(size=(m, d)) * scale + shift
        cases.append({"x": x.tolist(), "y": y.tolist(), "blur": BLUR,
                      "ot_xy": entropic_ot(x, y), "divergence": divergence(x, y)})
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"generator": "nodes/model/scripts/make_sinkhorn_goldens.py",
                               "pot": ot.__version__, "cases": cases}) + "\n")
    print(f"wrote {len(cases)} cases to {OUT}")


if __name__ == "__main__":
    main()
