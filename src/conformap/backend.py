"""The one place where the code paths are chosen: :class:`Backend` and :func:`resolve_backend`.

Three choices, each from what is installed and the environment: the compiled kernels (numba,
the ``fast`` extra; ``CONFORMAP_NUMBA=0`` turns them off) and for which mesh sizes; the sparse
Cholesky (CHOLMOD through cvxopt, the ``fast`` extra, ``CONFORMAP_CHOLMOD=0`` turns it off; else
SuperLU); and whether multigrid (pyamg, the ``amg`` extra) is at hand. A mapper resolves its
backend once and passes it down to its solver and its refinements' loops; a function called
without one resolves the environment's (a dictionary lookup and cached imports).
"""

from __future__ import annotations

import functools
import importlib.util
import os
from dataclasses import dataclass
from types import SimpleNamespace

from conformap._compiled import kernels as _kernels
from conformap._exceptions import MissingDependencyError, OptionError
from conformap._optional import installed

#: Sparse Cholesky backends, best first: CHOLMOD (supernodal, through cvxopt, the ``fast`` extra)
#: and SuperLU (scipy, always there). See the documentation's benchmarks page for their times.
CHOLESKY_BACKENDS = ("cholmod", "superlu")


@dataclass(frozen=True)
class Backend:
    """Which code a computation runs on.

    Attributes
    ----------
    kernels : SimpleNamespace or None
        The compiled kernels (:mod:`conformap._compiled.kernels`), or None for numpy throughout.
    every_size : bool
        Whether ``kernels`` serve meshes of every size (the ones built ahead of time load in a
        millisecond) or only those of at least :data:`conformap._compiled.kernels.MIN_FACES`
        faces (numba's JIT-compiled ones cost most of a second a process to set up).
    cholesky : {"cholmod", "superlu"}
        The sparse Cholesky of the direct solves.
    multigrid : bool
        Whether pyamg is installed (the ``amg`` solver).
    """

    kernels: SimpleNamespace | None = None
    every_size: bool = False
    cholesky: str = "superlu"
    multigrid: bool = False

    def faces(self, m: int) -> SimpleNamespace | None:
        """The kernels for a pass over ``m`` faces, or None where numpy is the better choice."""
        return self.kernels if self.every_size or m >= _kernels.MIN_FACES else None

    def points(self, n: int) -> SimpleNamespace | None:
        """The kernels for a pass over ``n`` points (the vertex-wise ones), or None for numpy."""
        return self.kernels if self.every_size or n >= _kernels.MIN_POINTS else None


#: numpy and SuperLU only: what the core (numpy and scipy) gives.
NUMPY = Backend()


def resolve_backend(cholesky: str = "auto") -> Backend:
    """The backend the installed extras and the environment give (``cholesky`` as
    :func:`cholesky_backend` resolves it).

    Examples
    --------
    >>> resolve_backend("superlu").cholesky
    'superlu'
    """
    kernels = None if os.environ.get("CONFORMAP_NUMBA", "1") == "0" else _kernels.load()
    built = kernels is not None and _kernels.built() is kernels
    return Backend(kernels, built, cholesky_backend(cholesky), _pyamg_installed())


def cholesky_backend(backend: str = "auto") -> str:
    """The Cholesky backend ``backend`` names: ``"auto"`` is CHOLMOD where cvxopt is installed
    (and ``CONFORMAP_CHOLMOD`` is not ``0``), else SuperLU.

    Raises
    ------
    OptionError
        For an unknown name.
    MissingDependencyError
        For ``"cholmod"`` without cvxopt.
    """
    if backend == "auto":
        return "cholmod" if cholmod_module() is not None else "superlu"
    if backend not in CHOLESKY_BACKENDS:
        raise OptionError(f"unknown Cholesky backend {backend!r}; choose one of auto, {', '.join(CHOLESKY_BACKENDS)}")
    if backend == "cholmod" and cholmod_module() is None:
        raise MissingDependencyError("the CHOLMOD backend needs cvxopt; install with: pip install 'conformap[fast]'")
    return backend


def cholmod_module():
    """cvxopt's CHOLMOD module, or None when cvxopt is missing or ``CONFORMAP_CHOLMOD=0``."""
    return None if os.environ.get("CONFORMAP_CHOLMOD", "1") == "0" else _cholmod()


@functools.cache  # imported once per process (read-only afterwards)
def _cholmod():
    return installed("cvxopt.cholmod")


@functools.cache  # (as _cholmod)
def _pyamg_installed() -> bool:
    # (found, not imported: pyamg imports scipy.linalg, which a map with CHOLMOD never needs)
    return importlib.util.find_spec("pyamg") is not None
