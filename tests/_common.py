"""Shared helpers: where the meshes are, small mesh builders for bad input, and a hang's alarm."""

from __future__ import annotations

import contextlib
import signal
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
SHARED = ROOT.parent / "shared" / "meshes"

#: The valid meshes of shared/meshes and the invalid ones with the error each must raise.
SHARED_VALID = [
    "armadillo", "brain_lh_white_fsaverage5", "brain_rh_white_pycortex_S1", "bumpy_cube", "bunny_closed",
    "cheburashka", "cube", "david_choi", "decimated_knight", "decimated_max", "elephant", "fandisk", "homer",
    "screwdriver", "spot", "vaselion_choi",
]  # fmt: skip
SHARED_SMOOTH = ["spot", "bumpy_cube", "david_choi", "elephant", "fandisk", "brain_lh_white_fsaverage5", "cube"]
SHARED_INVALID = {
    "bunny_open": "NotClosedError",
    "cow_nonmanifold_vertex": "NonManifoldVertexError",
    "rocker_arm_genus1": "GenusError",
}


#: How closely two refined maps of the same surface agree when only rounding differs (a moved
#: copy, another CPU, BLAS threads): the refinement stops on a relative energy gain of 1e-5, so its
#: points are fixed to about the square root of that along the energy's flat directions (measured:
#: 2e-4 between two runs with multithreaded OpenBLAS), not to rounding. Never compare refined maps
#: more tightly; their figures (mean angle error) agree to REFINED_RTOL.
REFINED_ATOL = 3e-3
REFINED_RTOL = 1e-3


class Hung(BaseException):
    """Raised by :func:`within`'s alarm: a BaseException, so that no handler of the code under test
    (the CLI's for OSError, a reader's for Exception) turns a hang into a documented error."""


@contextlib.contextmanager
def within(seconds: int):
    """Fail with :class:`Hung` where the body runs longer than ``seconds`` (main thread, POSIX)."""

    def hung(signum, frame):
        raise Hung(f"took more than {seconds} s: hung")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def shared_mesh(name: str) -> Path:
    """Path of a mesh in ../shared/meshes: a skip where ../shared is absent (a fresh clone), a failure
    where it is there without the mesh (a shared-mesh test must never skip silently beside it)."""
    p = SHARED / f"{name}.obj"
    if not SHARED.parent.is_dir():
        pytest.skip(f"{SHARED.parent} not found: ../shared is only beside a developer's or CI's checkout")
    if not p.exists():
        pytest.fail(f"{p} is missing although {SHARED.parent} is there")
    return p


def rotation(seed: int = 0) -> np.ndarray:
    """A random proper rotation matrix."""
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def run_python_blocks(blocks: list[str], filename: str) -> list[str]:
    """Run a page's Python examples in order, each in a fresh namespace; the lines they printed."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        for block in blocks:
            exec(compile(block, filename, "exec"), {})
    return out.getvalue().splitlines()


def photograph_top_and_middle(glb) -> tuple[np.ndarray, np.ndarray]:
    """Where a textured glTF file puts its image's top row and its middle, as mean unit directions
    from the mesh's centre (read back with trimesh, as a viewer reads it)."""
    import trimesh

    g = trimesh.load(glb, force="mesh", process=False)
    P, uv = np.asarray(g.vertices), np.asarray(g.visual.uv)
    P = P - P.mean(axis=0)
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    top = uv[:, 1] > 0.9
    middle = (np.abs(uv[:, 0] - 0.5) < 0.05) & (np.abs(uv[:, 1] - 0.5) < 0.05)
    return P[top].mean(axis=0), P[middle].mean(axis=0)
