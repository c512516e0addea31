#!/usr/bin/env python3
"""Reference values for the GP negative log marginal likelihood and its
gradients, and for the exact posterior mean and variance, written from the textbook equations (Rasmussen & Williams,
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
from scipy.linalg import cho_factor, cho_solve, solve_triangular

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


def posterior_case(rng, n, m, d, lengthscale, outputscale, noise):
    """GPML Algorithm 2.1: L = chol(K + s^2 I), alpha = L^T \\ (L \\ r),
    mean = k*^T alpha, v = L \\ k*, var = k(x*, x*) - v^T v."""
    xs = rng.normal(size=(n, d))
    xq = rng.normal(size=(m, d))
    r = np.sin(xs @ rng.normal(size=d))
    def k(a, b):
        sq = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
        return outputscale * np.exp(-0.5 * sq / lengthscale**2)
    L = np.linalg.cholesky(k(xs, xs) + noise * np.eye(n))
    alpha = solve_triangular(L.T, solve_triangular(L, r, lower=True), lower=False)
    ks = k(xs, xq)
    v = solve_triangular(L, ks, lower=True)
    return {
        "xs": xs.tolist(), "residual": r.tolist(), "xq": xq.tolist(),
        "lengthscale": lengthscale, "outputscale": outputscale, "noise": noise,
        "mean": (ks.T @ alpha).tolist(),
        "variance": (outputscale - (v * v).sum(0)).tolist(),
    }


def main():
    rng = np.random.default_rng(20261214)
    cases = [
        case(rng, 5, 2, 0.693, 0.693, 0.693),   # GPyTorch's initial values
        case(rng, 20, 8, 1.7, 2.3, 0.05),
        case(rng, 40, 16, 3.1, 0.4, 1e-3),      # near-singular regime
    ]
    posterior = [
        posterior_case(rng, 1, 7, 3, 0.693, 0.693, 0.693),   # one-shot support
        posterior_case(rng, 10, 50, 16, 2.0, 1.3, 0.05),     # 10-shot, kernel_dim 16
        posterior_case(rng, 30, 20, 4, 0.8, 2.5, 1e-4),      # at the noise floor
    ]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"generator": "nodes/model/scripts/make_gp_goldens.py", "cases": cases,
                               "posterior": posterior}) + "\n")
    print(f"wrote {len(cases)} cases to {OUT}")


if __name__ == "__main__":
    main()
