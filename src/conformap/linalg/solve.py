"""Solving ``D x = f`` for the singular cotangent matrix, on the complement of the constants.

``D`` is symmetric positive semi-definite with the constant vector as its kernel
(paper section 3.3), so ``D x = f`` is solvable exactly when ``sum(f) == 0`` and
the solution is unique up to a constant. Three methods, and ``"auto"`` (the default, see
:func:`resolve_solver`) to choose between the first and the last by the mesh and what is installed:

``"direct"``
    Ground one vertex: ``D + d_g e_g e_g^T`` is symmetric positive definite and its
    solution has ``x_g = 0`` and solves ``D x = f`` (the rows of ``D`` and ``f`` sum to
    zero). It is factorised once (CHOLMOD, else SuperLU; :class:`SPDFactor`) and the
    factorisation is reused for every right-hand side; it keeps ``D``'s pattern, so later
    factorisations of that pattern (the puncture correction's, the refinement's) reuse
    its analysis.
``"cg"``
    Conjugate gradients on the full singular system, as in the paper, with a
    Jacobi (diagonal) preconditioner; for a consistent right-hand side every
    iterate's residual stays in the range of ``D``.
``"amg"``
    Conjugate gradients on the grounded matrix, preconditioned by a V-cycle of
    smoothed-aggregation algebraic multigrid (pyamg, the ``amg`` extra), whose setup grows
    linearly with the mesh where a factorisation's fill grows faster; the refinement then
    takes one V-cycle as its preconditioner (:class:`MultigridPreconditioner`). Where CHOLMOD is
    missing it is much the faster on large meshes (655k vertices: setup 1.5 s and CG to 1e-10
    in 1.6 s a column, against SuperLU's 11.5 s factorisation; a V-cycle of three columns
    0.20 s against SuperLU's solve 0.35 s); with CHOLMOD the direct method stays faster.

Either way the solution returned has zero mean, i.e. lies in ``H^perp``."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from conformap import _tol
from conformap._exceptions import MissingDependencyError, OptionError, SolverError
from conformap.backend import Backend, resolve_backend
from conformap.linalg.factor import SPDFactor, _columns, _grounded, _with_diagonal, from_lower_triangle, lower_triangle
from conformap.linalg.iterative import MultigridPreconditioner, _jacobi_cg

SOLVERS = ("auto", "direct", "cg", "amg")


#: Vertices from which ``"auto"`` takes ``"amg"`` where CHOLMOD is missing and pyamg is installed.
#: Below it SuperLU is as fast and its maps a little better; above it multigrid takes less than
#: half the time and memory (``benchmarks/speed.py MESH --methods balanced:superlu,balanced:amg``).
AMG_MIN_VERTICES = 200_000


#: Relative residual at which multigrid-preconditioned CG stops by default: the map is a start
#: for the refinement, and each factor of 100 costs about 4 more iterations (the brain: 16, 20 and 25
#: iterations to 1e-8, 1e-10 and 1e-12).
AMG_RTOL = 1e-10


@dataclass
class SolveInfo:
    """Diagnostics of the solves made by a :class:`LaplacianSolver`.

    Attributes
    ----------
    method : str
        ``"direct"``, ``"cg"`` or ``"amg"``.
    iterations : list of int
        CG iterations per right-hand side (0 for the direct method).
    residuals : list of float
        Relative residual ``||D x - f|| / ||f||`` per right-hand side.
    factor_seconds : float
        Time spent factorising (direct) or building the preconditioner (cg).
    solve_seconds : float
        Time spent in the solves themselves.
    backend : str or None
        The direct method's Cholesky backend (``"cholmod"`` or ``"superlu"``), ``"pyamg"`` for ``"amg"``.
    """

    method: str
    iterations: list[int] = field(default_factory=list)
    residuals: list[float] = field(default_factory=list)
    factor_seconds: float = 0.0
    solve_seconds: float = 0.0
    backend: str | None = None

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "backend": self.backend,
            "iterations": [int(i) for i in self.iterations],
            "relative_residuals": [float(r) for r in self.residuals],
            "factor_seconds": self.factor_seconds,
            "solve_seconds": self.solve_seconds,
        }

    def __add__(self, other: SolveInfo) -> SolveInfo:
        """The record of this object's solves followed by ``other``'s (the same factorisation)."""
        return SolveInfo(
            self.method,
            self.iterations + other.iterations,
            self.residuals + other.residuals,
            max(self.factor_seconds, other.factor_seconds),
            self.solve_seconds + other.solve_seconds,
            self.backend,
        )


def _check_method(method: str) -> None:
    """An unknown solver name is an :class:`~conformap.OptionError` naming the choices."""
    if method not in SOLVERS:
        raise OptionError(f"unknown solver {method!r}; choose one of {', '.join(SOLVERS)}")


def resolve_solver(method: str, n: int, backend: Backend | None = None) -> str:
    """The solver ``method`` stands for on a mesh of ``n`` vertices with ``backend`` (default the
    environment's: :func:`conformap.backend.resolve_backend`), ``"auto"`` resolved.

    ``"auto"``: ``"direct"`` where the backend's Cholesky is CHOLMOD (the fastest measured at every
    size here) or the mesh has fewer than :data:`AMG_MIN_VERTICES` vertices, else ``"amg"`` where
    pyamg is installed, else ``"direct"`` (SuperLU).

    Raises
    ------
    OptionError
        For an unknown name.
    MissingDependencyError
        For ``"amg"`` without pyamg.

    Examples
    --------
    >>> resolve_solver("auto", 1000)
    'direct'
    >>> resolve_solver("cg", 10**6)
    'cg'
    """
    _check_method(method)
    backend = resolve_backend() if backend is None else backend
    if method == "amg" and not backend.multigrid:
        raise MissingDependencyError(
            "the amg solver needs 'pyamg', which is not installed; install with: pip install 'conformap[amg]'"
        )
    if method != "auto":
        return method
    if backend.cholesky == "cholmod" or n < AMG_MIN_VERTICES or not backend.multigrid:
        return "direct"
    return "amg"


def _default_rtol(method: str) -> float:
    """CG's relative residual unless the caller gives one: :data:`AMG_RTOL` for ``"amg"``, 1e-12 for ``"cg"``."""
    return AMG_RTOL if method == "amg" else _tol.CG_RTOL


class LaplacianSolver:
    """Solve ``D x = f`` repeatedly for one cotangent matrix ``D``.

    The factorisation (or preconditioner) is computed once in the constructor
    and reused by every :meth:`solve`, which returns its own :class:`SolveInfo`: the
    solver keeps no record of past solves, so several users of one solver never mix
    their figures.

    Parameters
    ----------
    D : (n, n) scipy.sparse matrix
        Symmetric positive semi-definite, rows summing to zero, kernel = constants.
    method : {"auto", "direct", "cg", "amg"}
        ``"auto"`` is resolved by :func:`resolve_solver` (the attribute ``method`` holds the result).
    rtol : float, optional
        Relative residual at which CG stops (``"cg"``: default ``1e-12``; ``"amg"``: :data:`AMG_RTOL`).
    maxiter : int, optional
        CG iteration limit (default ``10 * n``).
    lower : (n, n) scipy.sparse.csc_matrix, optional
        ``D``'s lower triangle, sorted, where the caller has it (e.g. from
        :class:`conformap.linalg.laplacian.LowerPattern`, whose pattern the refinement's
        preconditioner has too, so that the two share one analysis).
    order : (n,) int array, optional
        An elimination order for the direct method's analysis (see :class:`SPDFactor`).
    backend : Backend, optional
        The Cholesky backend and what ``"auto"`` resolves to (default the environment's).

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery, cotangent_laplacian
    >>> V, F = gallery.icosphere(2)
    >>> D = cotangent_laplacian(V, F)
    >>> f = np.zeros(len(V)); f[0], f[1] = 1.0, -1.0
    >>> s = LaplacianSolver(D)
    >>> x, info = s.solve(f)
    >>> print(f"{np.linalg.norm(D @ x - f) / np.linalg.norm(f):.0e}")  # doctest: +SKIP
    2e-16
    >>> bool(info.residuals[0] < 1e-12)
    True
    """

    def __init__(
        self,
        D: sp.spmatrix,
        method: str = "direct",
        *,
        rtol: float | None = None,
        maxiter: int | None = None,
        lower: sp.csc_matrix | None = None,
        order: np.ndarray | None = None,
        backend: Backend | None = None,
    ):
        self.D = sp.csr_matrix(D)
        n = self.D.shape[0]
        #: What the solver runs on (default the environment's: :func:`conformap.backend.resolve_backend`).
        self.backend = resolve_backend() if backend is None else backend
        self.method = method = resolve_solver(method, n, self.backend)
        self.rtol = _default_rtol(method) if rtol is None else rtol
        self.maxiter = maxiter if maxiter is not None else 10 * n
        #: The direct method's factorisation (None for CG): of ``D + d_g e_g e_g^T``, which other
        #: factorisations of the mesh's edge pattern can share (``SPDFactor(..., share=)``).
        self.factor: SPDFactor | None = None
        #: ``D``'s lower triangle (CSC, sorted) that the direct and multigrid methods work on (None for CG).
        self.lower: sp.csc_matrix | None = None
        t0 = time.perf_counter()
        if method == "direct":
            self.lower = lower_triangle(self.D) if lower is None else lower
            self.factor = SPDFactor.from_lower(
                _grounded(self.lower), "the cotangent matrix", self.backend.cholesky, order=order
            )
        elif method == "amg":  # (CG on the grounded matrix, SPD, whose solution solves D x = f)
            self.lower = lower_triangle(self.D) if lower is None else lower
            self._multigrid = MultigridPreconditioner.from_lower(_grounded(self.lower), "the cotangent matrix")
        else:
            d = self.D.diagonal()
            if np.any(d <= 0):
                raise SolverError(f"cotangent matrix has {int(np.sum(d <= 0))} non-positive diagonal entries")
            self._Minv = sp.diags(1.0 / d)
        #: Seconds spent factorising (direct) or building the preconditioner (cg).
        self.factor_seconds = time.perf_counter() - t0

    def solve(self, f: np.ndarray) -> tuple[np.ndarray, SolveInfo]:
        """Solve ``D x = f`` for one right-hand side.

        Parameters
        ----------
        f : (n,) float array
            Must sum to zero (up to rounding); it is projected onto ``H^perp`` first.

        Returns
        -------
        x : (n,) float array with zero mean
        info : SolveInfo
            Of this solve alone: one iteration count and one relative residual.

        Raises
        ------
        SolverError
            On NaN, non-convergence, or a relative residual above ``1e-6``.
        """
        f = np.asarray(f, dtype=float)
        f = f - f.mean()
        fn = np.linalg.norm(f)
        t0 = time.perf_counter()
        its = 0
        if fn == 0:
            x = np.zeros_like(f)
        elif self.method == "direct":
            x = self.factor.solve(f)
        elif self.method == "amg":
            x, its = self._multigrid.cg(f, self.rtol, self.maxiter)
        else:
            x, its = _jacobi_cg(self.D, f, self.rtol, self.maxiter, self._Minv)
        x = x - x.mean()
        return x, self._checked(x, f, fn, its, time.perf_counter() - t0)

    def _checked(self, x: np.ndarray, f: np.ndarray, fn: float, its: int, seconds: float) -> SolveInfo:
        """The record of one solve ``D x = f`` (``fn = ||f||``), raising SolverError if it failed."""
        if not np.all(np.isfinite(x)):
            raise SolverError(f"{self.method} solve produced {int(np.sum(~np.isfinite(x)))} non-finite values")
        res = float(np.linalg.norm(self.D @ x - f) / fn) if fn else 0.0
        if res > _tol.SOLVE_FAIL_RTOL:
            raise SolverError(f"{self.method} solve is inaccurate: relative residual {res:.2e}")
        backend = self.factor.backend if self.factor is not None else "pyamg" if self.method == "amg" else None
        return SolveInfo(self.method, [its], [res], self.factor_seconds, seconds, backend)

    def solve_many(self, columns: list[np.ndarray]) -> tuple[list[np.ndarray], SolveInfo]:
        """Solve for several right-hand sides; one :class:`SolveInfo` covering them all, in order.

        Parameters
        ----------
        columns : list of (n,) float arrays, each summing to zero

        Returns
        -------
        xs : list of (n,) float arrays
        info : SolveInfo
        """
        if self.method == "direct" and len(columns) > 1:
            # one block solve reads the factor once for all the columns
            t0 = time.perf_counter()
            Fs = np.stack([np.asarray(f, dtype=float) for f in columns], axis=1)
            Fs -= Fs.mean(axis=0)
            X = self.factor.solve(Fs)
            X -= X.mean(axis=0)
            seconds = (time.perf_counter() - t0) / len(columns)
            xs = [np.ascontiguousarray(X[:, k]) for k in range(len(columns))]
            infos = [self._checked(x, Fs[:, k], float(np.linalg.norm(Fs[:, k])), 0, seconds) for k, x in enumerate(xs)]
        else:
            xs, infos = zip(*(self.solve(f) for f in columns), strict=True)
        info = infos[0]
        for other in infos[1:]:
            info = info + other
        return list(xs), info


def solve_laplacian(D: sp.spmatrix, f: np.ndarray, method: str = "direct", **kwargs) -> tuple[np.ndarray, SolveInfo]:
    """One-call form of :class:`LaplacianSolver`: solve ``D x = f`` on ``H^perp``.

    Parameters
    ----------
    D : (n, n) scipy.sparse matrix
    f : (n,) or (n, k) float array, columns summing to zero
    method : {"direct", "cg"}
    **kwargs
        Passed to :class:`LaplacianSolver`.

    Returns
    -------
    x : array of the same shape as ``f``, columns with zero mean
    info : SolveInfo
    """
    s = LaplacianSolver(D, method, **kwargs)
    f = np.asarray(f, dtype=float)
    if f.ndim == 1:
        return s.solve(f)
    xs, info = s.solve_many([f[:, k] for k in range(f.shape[1])])
    return np.stack(xs, axis=1), info


def solve_dirichlet(
    D: sp.spmatrix,
    fixed: np.ndarray,
    values: np.ndarray,
    method: str = "direct",
    *,
    rtol: float | None = None,
    lower: sp.csc_matrix | None = None,
    share: SPDFactor | None = None,
    guess: np.ndarray | None = None,
    backend: Backend | None = None,
) -> tuple[np.ndarray, SolveInfo]:
    """The harmonic extension of ``values`` on the vertices ``fixed``: ``D u = 0`` off them, ``u = values`` on them.

    ``D_II u_I = -D_IB u_B`` on the free vertices ``I``, whose block is positive definite
    once one vertex is fixed. Every method works on ``D`` with the fixed rows and columns
    replaced by the identity's (times ``D``'s mean diagonal): the same solution for ``I``, with
    ``D``'s own pattern, so no block is cut out and the analysis of a factorisation of ``D`` can
    serve (``share``). Complex values are solved as two real right-hand sides on one
    factorisation (``"direct"``), by Jacobi-preconditioned CG each (``"cg"``) or by CG with a
    multigrid V-cycle (``"amg"``).

    Parameters
    ----------
    D : (n, n) sparse matrix, the cotangent matrix
    fixed : (k,) int array, 1 <= k < n
    values : (k,) float or complex array
    method : {"direct", "cg", "amg", "auto"}
    rtol : float, optional
        CG stopping tolerance (``"cg"``: default ``1e-12``; ``"amg"``: :data:`AMG_RTOL`).
    lower : (n, n) scipy.sparse.csc_matrix, optional
        ``D``'s lower triangle, sorted (:func:`lower_triangle`), where the caller has it.
    share : SPDFactor, optional
        A factorisation of a matrix of ``D``'s pattern (e.g. :attr:`LaplacianSolver.factor`) whose
        CHOLMOD analysis to reuse (``"direct"`` only).
    guess : (n,) array of the dtype of ``values``, optional
        Where CG starts (``"cg"``, ``"amg"``; the direct method has no use for it): a solution
        near the answer saves iterations (the puncture correction starts from the map it corrects).
        Non-finite entries start at 0.
    backend : Backend, optional
        The Cholesky backend (``"direct"``) and what ``"auto"`` resolves to; default the
        environment's (:func:`conformap.backend.resolve_backend`).

    Returns
    -------
    u : (n,) array of the dtype of ``values``, equal to ``values`` on ``fixed``
    info : SolveInfo
        One iteration count and one relative residual per real right-hand side.

    Raises
    ------
    SolverError
        If the block is singular, CG does not converge or a residual is large.

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery, cotangent_laplacian
    >>> V, F = gallery.icosphere(2)
    >>> u, info = solve_dirichlet(cotangent_laplacian(V, F), np.array([0, 1]), np.array([1.0, 1.0]))
    >>> bool(np.allclose(u, 1.0)), bool(info.residuals[0] < 1e-10)
    (True, True)
    """
    D = sp.csr_matrix(D)
    n = D.shape[0]
    backend = resolve_backend() if backend is None else backend
    method = resolve_solver(method, n, backend)
    rtol = _default_rtol(method) if rtol is None else rtol
    free = np.ones(n, dtype=bool)
    free[fixed] = False
    values, fixed = np.asarray(values), np.asarray(fixed)
    t0 = time.perf_counter()
    A, scale = _identity_rows(lower_triangle(D) if lower is None else lower, fixed)
    what = "the Dirichlet block of the cotangent matrix"
    if method == "direct":
        factor = SPDFactor.from_lower(A, what, backend.cholesky, share=share)
    elif method == "amg":
        factor = MultigridPreconditioner.from_lower(A, what)
    else:
        factor = _JacobiCG(A)
    t1 = time.perf_counter()
    u0 = np.zeros(n, dtype=values.dtype)
    u0[fixed] = values
    rhs = -(D @ u0)
    rhs[fixed] = scale * values
    cols = [rhs.real, rhs.imag] if np.iscomplexobj(rhs) else [rhs]
    its = [0] * len(cols)
    if method == "direct":
        X = factor.solve(np.stack(cols, axis=1))
    else:
        X = np.zeros((n, len(cols)))
        for k, (r, x0) in enumerate(zip(cols, _starts(guess, len(cols)), strict=True)):
            if x0 is not None:
                x0[fixed] = r[fixed] / scale  # (the fixed rows' own solution: no residual there)
            if np.any(r):
                X[:, k], its[k] = factor.cg(r, rtol, 10 * n, x0)
    X[fixed] = np.stack([values.real, values.imag] if len(cols) == 2 else [values.real], axis=1)  # (exactly)
    R = D @ X  # (D u on the free vertices is D_II u_I - rhs: the residual)
    # (relative to the larger of the right-hand side and the terms D u sums: a right-hand side
    # that cancels to rounding, as on a symmetric solid, is no measure of a residual)
    terms = abs(D) @ np.abs(X)
    res = []
    for k, r in enumerate(cols):
        rn = max(float(np.linalg.norm(r[free])), float(np.linalg.norm(terms[free, k])))
        rel = float(np.linalg.norm(R[free, k]) / rn) if rn else 0.0
        if not np.all(np.isfinite(X[:, k])) or rel > _tol.SOLVE_FAIL_RTOL:
            raise SolverError(f"{method} Dirichlet solve is inaccurate: relative residual {rel:.2e}")
        res.append(rel)
    u = X[:, 0] + 1j * X[:, 1] if len(cols) == 2 else X[:, 0].astype(values.dtype)
    u[fixed] = values
    name = {"direct": getattr(factor, "backend", None), "amg": "pyamg"}.get(method)
    return u, SolveInfo(method, its, res, t1 - t0, time.perf_counter() - t1, name)


def _identity_rows(L: sp.csc_matrix, fixed: np.ndarray) -> tuple[sp.csc_matrix, float]:
    """``D``'s lower triangle with the ``fixed`` rows and columns the identity's times ``D``'s mean
    diagonal (returned too): positive definite, and ``D``'s own pattern."""
    isfixed = np.zeros(L.shape[0], dtype=bool)
    isfixed[fixed] = True
    A, slots = _with_diagonal(L.copy())
    A.data[isfixed[A.indices] | isfixed[_columns(A.indptr)]] = 0.0
    scale = float(np.abs(L.diagonal()).mean()) or 1.0
    A.data[slots[fixed]] = scale
    return A, scale


class _JacobiCG:
    """Jacobi-preconditioned CG on the symmetric matrix whose lower triangle is ``L`` (the
    ``"cg"`` method's counterpart of a factorisation)."""

    def __init__(self, L: sp.csc_matrix):
        self.matrix = from_lower_triangle(L)

    def cg(self, b: np.ndarray, rtol: float, maxiter: int, x0: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        return _jacobi_cg(self.matrix, np.ascontiguousarray(b, dtype=float), rtol, maxiter, x0=x0)


def _starts(guess: np.ndarray | None, columns: int) -> list[np.ndarray | None]:
    """CG's start for each real column (the real and the imaginary part of a complex ``guess``),
    non-finite entries 0; Nones without a guess."""
    if guess is None:
        return [None] * columns
    g = np.asarray(guess)
    g = np.where(np.isfinite(g), g, 0.0)
    return [np.ascontiguousarray(c, dtype=float) for c in ([g.real, g.imag] if columns == 2 else [g.real])]
