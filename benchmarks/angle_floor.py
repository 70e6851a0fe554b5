"""How low can the mean corner-angle error of a map to the sphere go? (issue 3's 0.7x target)

Run: python benchmarks/angle_floor.py [MESH ...] [--iterations N]

For each mesh this minimises the measured quantity itself, the mean absolute
corner-angle error of the chord triangles (vertices on the unit sphere), by L-BFGS
over free vertex positions ``X`` with ``P = X / |X|``. The loss is a smoothed
``|e|``, ``sqrt(e^2 + eps^2) - eps``, with ``eps`` lowered from 1e-2 to 1e-4 rad. Flipped
triangles are NOT prevented (a relaxation: any bijective map is also allowed), and
two starts are tried: conformap's default map and LaPy's relaxed Choi-Lam-Lui map.

It prints, per mesh: LaPy relaxed (the peer), conformap's default, and the lowest mean
reached from each start, each with the ratio to the peer, next to the 0.7x target.
This is evidence, not a proof: L-BFGS finds local minima. Nothing is asserted; LaPy is
a benchmark-only extra (``pip install lapy``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

import conformap
from accuracy import _lapy  # (this folder is on sys.path when run as a script)
from conformap.mesh.distortion import angle_distortion, corner_angles, flipped_faces
from conformap.refine.energies import angle_energy, mean_error_loss

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"
DEFAULT = ["spot", "bumpy_cube", "david_choi", "brain_lh_white_fsaverage5", "elephant", "fandisk"]


def minimise_mean_error(V, F, S, iterations: int = 600):
    """L-BFGS on the smoothed mean |corner error| from ``S``; returns the points on the sphere."""
    theta0 = corner_angles(V, F)
    X = np.array(S, dtype=float)
    for eps in (1e-2, 1e-3, 1e-4):
        loss = mean_error_loss(1.0, tau=np.inf, eps=eps)  # the smoothed |e| alone, no quartic guard

        def fun(x, loss=loss):
            X = x.reshape(-1, 3)
            r = np.linalg.norm(X, axis=1, keepdims=True)
            P = X / r
            E, G, _, _ = angle_energy(P, F, theta0, gradient=True, loss=loss)
            G = (G - np.einsum("ij,ij->i", G, P)[:, None] * P) / r  # chain rule through X / |X|
            return E, G.ravel()

        res = minimize(fun, X.ravel(), jac=True, method="L-BFGS-B", options={"maxiter": iterations, "maxcor": 20})
        X = res.x.reshape(-1, 3)
    return X / np.linalg.norm(X, axis=1, keepdims=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", help=f"names in ../shared/meshes or OBJ paths (default: {' '.join(DEFAULT)})")
    ap.add_argument("--iterations", type=int, default=600, help="L-BFGS iterations per smoothing level")
    args = ap.parse_args(argv)
    print(f"{'mesh':28s} {'map':22s} {'mean':>7s} {'ratio':>6s} {'flips':>6s} {'seconds':>8s}")
    for name in args.meshes or DEFAULT:
        path = Path(name) if name.endswith(".obj") else SHARED / f"{name}.obj"
        mf = conformap.io.read_mesh(path)
        V, F = mf.V, mf.F
        rows = []
        t = time.perf_counter()
        peer = _lapy(V, F, relaxed=True, area=False)  # benchmarks/accuracy.py's
        rows.append(("lapy-relaxed (peer)", peer, time.perf_counter() - t))
        t = time.perf_counter()
        ours = conformap.sphere_map(V, F).S
        rows.append(("conformap default", ours, time.perf_counter() - t))
        for label, start in (("floor from conformap", ours), ("floor from lapy", peer)):
            t = time.perf_counter()
            rows.append((label, minimise_mean_error(V, F, start, args.iterations), time.perf_counter() - t))
        base = angle_distortion(V, peer, F).mean()
        for label, S, sec in rows:
            mean, flips = angle_distortion(V, S, F).mean(), flipped_faces(S, F).size
            print(f"{path.stem:28s} {label:22s} {mean:7.3f} {mean / base:6.3f} {flips:6d} {sec:8.1f}")
        print(f"{path.stem:28s} {'target (0.7x peer)':22s} {0.7 * base:7.3f}", flush=True)


if __name__ == "__main__":
    main()
