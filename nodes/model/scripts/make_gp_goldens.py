#!/usr/bin/env python3
"""Reference values for the GP negative log marginal likelihood and its
gradients, written from the textbook equations (Rasmussen & Williams,
GPML eqs. 2.30 and 5.9) in NumPy/SciPy, independent of libtorch.

    NLML = 1/2 r^T K^-1 r + 1/2 log|K| + n/2 log(2 pi),  r = y - m
    K    = s^2 exp(-|x - x'|^2 / (2 l^2)) + sigma^2 I
    dNLML/dtheta = -1/2 tr((alpha alpha^T - K^-1) dK/dtheta),  alpha = K^-1 r

    python3 nodes/model/scripts/make_gp_goldens.py
"""
import json
import os
import pathlib

import numpy as np
from scipy.linalg import cho_factor, cho_solve

OUT = pathlib.Path(os.environ.get("SCOOP_GOLDEN_OUT") or
                   pathlib.Path(__file__).resolve().parent.parent / "tests" / "golden" / "gp_nlml.json")


def case(rng, n, d, lengthscale, outputscale, noise):
    x = rng.normal(size=(n, d))
    y = np.sin(x @ rng.normal(size=d)) + 0.1 * rng.normal(size=n)
    m = 0.2 * rng.normal(size=n)
    sq = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    k_rbf = outputscale * np.exp(-0.5 * sq / lengthscale**2)
    K = k_rbf + noise * np.eye(n)
    c = cho_factor(K, lower=True)
    r = y - m
    alpha = cho_solve(c, r)
    logdet = 2.0 * np.log(np.diag(c[0])).sum()
    nlml = 0.5 * r @ alpha + 0.5 * logdet + 0.5 * n * np.log(2 * np.pi)
    K_inv = cho_solve(c, np.eye(n))
    W = np.outer(alpha, alpha) - K_inv
    grad = lambda dK: -0.5 * np.trace(W @ dK)
    dK_dl = k_rbf * sq / lengthscale**3
    dK_ds = k_rbf / outputscale
    dK_dn = np.eye(n)
    # d/dm of 1/2 r^T K^-1 r is -alpha.
    return {
        "x": x.tolist(), "y": y.tolist(), "mean": m.tolist(),
        "lengthscale": lengthscale, "outputscale": outputscale, "noise": noise,
        "nlml": float(nlml),
        "grad_lengthscale": float(grad(dK_dl)),
        "grad_outputscale": float(grad(dK_ds)),
        "grad_noise": float(grad(dK_dn)),
        "grad_mean": (-alpha).tolist(),
    }


def main():
    rng = np.random.default_rng(20261214)
    cases = [
        case(rng, 5, 2, 0.693, 0.693, 0.693),   # GPyTorch's initial values
        case(rng, 20, 8, 1.7, 2.3, 0.05),
        case(rng, 40, 16, 3.1, 0.4, 1e-3),      # near-singular regime
    ]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"generator": "nodes/model/scripts/make_gp_goldens.py", "cases": cases}) + "\n")
    print(f"wrote {len(cases)} cases to {OUT}")


if __name__ == "__main__":
    main()
