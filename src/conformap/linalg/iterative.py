"""Iterative solves: conjugate gradients, Jacobi-preconditioned or with an algebraic multigrid V-cycle
(pyamg, the amg extra) as the preconditioner, for large meshes where CHOLMOD is missing."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from conformap._exceptions import SolverError
from conformap._optional import installed
from conformap.linalg.factor import _OfMatrix

#: Multigrid hierarchies stop coarsening at this many unknowns (solved directly there).
AMG_MAX_COARSE = 500


#: The prolongation smoother of the multigrid hierarchy: pyamg's default Jacobi weight 4/3, scaled by
#: row sums (deterministic) instead of a randomly started spectral-radius estimate (see ``_multigrid``).
AMG_SMOOTH = ("jacobi", {"omega": 4.0 / 3.0, "weighting": "local"})


def _pyamg():
    """pyamg, or None when it is not installed."""
    return installed("pyamg")


def _multigrid(A: sp.spmatrix):
    """A V-cycle of smoothed-aggregation multigrid for the SPD matrix ``A``, as a linear operator.

    Symmetric Gauss-Seidel smoothing before and after (pyamg's default for symmetric
    matrices), so the V-cycle is itself symmetric positive definite: a fixed preconditioner for
    CG and a fixed start for the refinement's quasi-Newton updates. The prolongation's Jacobi
    smoother is weighted by row sums (``"local"``), not by pyamg's default estimate of a spectral
    radius, which starts from numpy's global random generator: that made two maps of one mesh
    differ (by about 1e-8) and advanced the caller's random numbers.
    """
    ml = _pyamg().smoothed_aggregation_solver(
        sp.csr_matrix(A), symmetry="symmetric", max_coarse=AMG_MAX_COARSE, smooth=AMG_SMOOTH
    )
    return ml.aspreconditioner(cycle="V")


class MultigridPreconditioner(_OfMatrix):
    """One multigrid V-cycle as an approximate inverse of an SPD matrix, in place of its factorisation.

    The interface of :class:`SPDFactor` that the refinement's preconditioner uses (``solve``,
    ``refactor_lower``, ``matrix``), for maps with the ``"amg"`` solver: a V-cycle is not the
    exact inverse, but any fixed SPD operator serves as the preconditioner and the
    quasi-Newton start.

    Parameters
    ----------
    A : (k, k) sparse matrix, symmetric positive definite, or None with ``lower``
    what : str
    lower : (k, k) scipy.sparse.csc_matrix, optional
        Only ``A``'s lower triangle, in place of ``A``.

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> A = sp.diags([[-1.0] * 99, [2.5] * 100, [-1.0] * 99], [-1, 0, 1])
    >>> b = np.ones(100)
    >>> x = MultigridPreconditioner(A).solve(b)  # (the amg extra)
    >>> bool(np.linalg.norm(A @ x - b) < 0.5 * np.linalg.norm(b))
    True
    """

    backend = "amg"

    def __init__(self, A: sp.spmatrix | None, what: str = "the matrix", *, lower: sp.csc_matrix | None = None):
        self.what = what
        self._build(A, lower)

    def _build(self, A: sp.spmatrix | None, lower: sp.csc_matrix | None) -> None:
        self._matrix, self._lower = A, lower
        self._cycle = _multigrid(self.matrix)

    @classmethod
    def from_lower(cls, L: sp.csc_matrix, what: str = "the matrix") -> MultigridPreconditioner:
        """The V-cycle of the symmetric matrix whose lower triangle is ``L``."""
        return cls(None, what, lower=L)

    def refactor(self, A: sp.spmatrix) -> MultigridPreconditioner:
        """A new hierarchy for ``A`` in place of the one so far; returns ``self``."""
        self._build(A, None)
        return self

    def refactor_lower(self, L: sp.csc_matrix) -> MultigridPreconditioner:
        """:meth:`refactor` given only the lower triangle ``L``."""
        self._build(None, L)
        return self

    def cg(
        self, b: np.ndarray, rtol: float, maxiter: int | None = None, x0: np.ndarray | None = None
    ) -> tuple[np.ndarray, int]:
        """``A^-1 b`` for one right-hand side (k,) by CG on the V-cycle, from ``x0`` (default 0);
        returns ``(x, iterations)``."""
        return _jacobi_cg(self.matrix, np.ascontiguousarray(b, dtype=float), rtol, maxiter, self._cycle, x0)

    def solve(self, b: np.ndarray) -> np.ndarray:
        """One V-cycle applied to ``b``, (k,) or (k, r) column by column."""
        b = np.asarray(b, dtype=float)
        if b.ndim == 1:
            return np.asarray(self._cycle @ b)
        return np.column_stack([self._cycle @ np.ascontiguousarray(b[:, j]) for j in range(b.shape[1])])


def _jacobi_cg(A: sp.spmatrix, f: np.ndarray, rtol: float, maxiter: int | None = None, Minv=None, x0=None):
    """Preconditioned CG for ``A x = f`` (Jacobi unless ``Minv`` is given) from ``x0`` (default 0); returns
    ``(x, iterations)``, raises SolverError if it stalls. The tolerance is relative to ``f``, whatever the start."""
    if Minv is None:
        Minv = sp.diags(1.0 / A.diagonal())
    count = [0]

    def cb(_xk: np.ndarray) -> None:
        count[0] += 1

    maxiter = 10 * A.shape[0] if maxiter is None else maxiter
    import scipy.sparse.linalg as spla  # (see SPDFactor._factorise)

    x, flag = spla.cg(A, f, x0=x0, rtol=rtol, atol=0.0, maxiter=maxiter, M=Minv, callback=cb)
    if flag > 0:
        res = np.linalg.norm(A @ x - f) / np.linalg.norm(f)
        raise SolverError(
            f"conjugate gradients did not converge in {count[0]} iterations "
            f"(relative residual {res:.2e}, asked for {rtol:.0e}); try --solver direct"
        )
    return x, count[0]
