"""Factor and solve seconds of each installed sparse Cholesky on a map's Dirichlet matrix.

Run: python benchmarks/cholesky_backends.py [MESH ...]   (default: the pycortex brain, icosphere:8)

MESH is a name in ../shared/meshes or ``icosphere:K`` (``speed.load``). The matrix is the cotangent matrix with
three vertices fixed (the identity's rows there), as :func:`conformap.linalg.solve.solve_dirichlet`
factorises it; two right-hand sides are solved. Backends: conformap's own (CHOLMOD through cvxopt
where installed, SuperLU) and, where installed, QDLDL (``pip install qdldl``, Apache-2.0) and MKL
PARDISO (``pip install pypardiso``), the permissive candidates docs/install.md weighs against
CHOLMOD's GPL. Prints one line per backend: seconds and the largest residual. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sp

from conformap import cotangent_laplacian
from conformap._optional import installed
from conformap.linalg.factor import SPDFactor, from_lower_triangle
from conformap.linalg.solve import _identity_rows, lower_triangle
from speed import load  # (this folder is on sys.path when run as a script)


def _timed(factor, solve):
    t0 = time.perf_counter()
    f = factor()
    t1 = time.perf_counter()
    x = solve(f)
    return t1 - t0, time.perf_counter() - t1, x


def compare(name: str) -> None:
    """Print each backend's seconds on ``name``'s matrix."""
    V, F = load(name)
    D = sp.csr_matrix(cotangent_laplacian(V, F))
    A, _ = _identity_rows(lower_triangle(D), np.array([0, 1, 2]))
    M = from_lower_triangle(A).tocsc()
    b = np.random.default_rng(0).standard_normal((M.shape[0], 2))
    upper = sp.triu(M).tocsc()
    print(f"{name}: {M.shape[0]} vertices")
    runs = {"superlu": (lambda: SPDFactor.from_lower(A, "the matrix", "superlu"), lambda f: f.solve(b))}
    if installed("cvxopt") is not None:
        runs["cholmod"] = (lambda: SPDFactor.from_lower(A, "the matrix", "cholmod"), lambda f: f.solve(b))
    qdldl = installed("qdldl")
    if qdldl is not None:
        runs["qdldl"] = (lambda: qdldl.Solver(upper), lambda s: np.stack([s.solve(c) for c in b.T], axis=1))
    pypardiso = installed("pypardiso")
    if pypardiso is not None:

        def pardiso():
            s = pypardiso.PyPardisoSolver()
            s.set_matrix_type(2)  # (real symmetric positive definite)
            s.factorize(upper.tocsr())
            return s

        runs["pardiso"] = (pardiso, lambda s: s.solve(upper.tocsr(), b))
    for backend, (factor, solve) in runs.items():
        tf, ts, x = _timed(factor, solve)
        print(f"  {backend:8s} factor {tf:6.2f} s  solve {ts:6.3f} s  residual {np.abs(M @ x - b).max():.1e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("meshes", nargs="*", default=["brain_rh_white_pycortex_S1", "icosphere:8"])
    for name in ap.parse_args().meshes:
        compare(name)


if __name__ == "__main__":
    main()
