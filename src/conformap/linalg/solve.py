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

Either way the solution returned has zero mean, i.e. lies in ``H^perp``.
"""

from __future__ import annotations

import functools
import os
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from conformap import _tol
from conformap._compiled import kernels as _kernels
from conformap._exceptions import MissingDependencyError, OptionError, SolverError
from conformap._optional import installed

__all__ = [
    "SolveInfo",
    "SPDFactor",
    "cholesky_backend",
    "CHOLESKY_BACKENDS",
    "LaplacianSolver",
    "solve_laplacian",
    "solve_dirichlet",
    "lower_triangle",
    "from_lower_triangle",
    "scaled_plus_diagonal",
    "SOLVERS",
    "resolve_solver",
    "MultigridPreconditioner",
]

SOLVERS = ("auto", "direct", "cg", "amg")
#: Vertices from which ``"auto"`` takes ``"amg"`` where CHOLMOD is missing and pyamg is installed.
#: Below it SuperLU is as fast and its maps a little better; above it multigrid takes less than
#: half the time and memory (``benchmarks/speed.py MESH --methods balanced:superlu,balanced:amg``).
AMG_MIN_VERTICES = 200_000
#: Multigrid hierarchies stop coarsening at this many unknowns (solved directly there).
AMG_MAX_COARSE = 500
#: The prolongation smoother of the multigrid hierarchy: pyamg's default Jacobi weight 4/3, scaled by
#: row sums (deterministic) instead of a randomly started spectral-radius estimate (see ``_multigrid``).
AMG_SMOOTH = ("jacobi", {"omega": 4.0 / 3.0, "weighting": "local"})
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


def _pyamg():
    """pyamg, or None when it is not installed."""
    return installed("pyamg")


def resolve_solver(method: str, n: int) -> str:
    """The solver ``method`` stands for on a mesh of ``n`` vertices (``"auto"`` resolved).

    ``"auto"``: ``"direct"`` where CHOLMOD is installed (the fastest measured at every size here)
    or the mesh has fewer than :data:`AMG_MIN_VERTICES` vertices, else ``"amg"`` where pyamg is
    installed, else ``"direct"`` (SuperLU).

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
    if method == "amg" and _pyamg() is None:
        raise MissingDependencyError(
            "the amg solver needs 'pyamg', which is not installed; install with: pip install 'conformap[amg]'"
        )
    if method != "auto":
        return method
    if cholesky_backend("auto") == "cholmod" or n < AMG_MIN_VERTICES or _pyamg() is None:
        return "direct"
    return "amg"


def _default_rtol(method: str) -> float:
    """CG's relative residual unless the caller gives one: :data:`AMG_RTOL` for ``"amg"``, 1e-12 for ``"cg"``."""
    return AMG_RTOL if method == "amg" else _tol.CG_RTOL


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


class _OfMatrix:
    """What :class:`SPDFactor` and :class:`MultigridPreconditioner` say of the matrix they invert
    (given whole as ``_matrix`` or as its lower triangle ``_lower``)."""

    _matrix: sp.spmatrix | None
    _lower: sp.csc_matrix | None

    @property
    def matrix(self) -> sp.spmatrix:
        """The matrix last factorised, or the multigrid hierarchy's (the refinement's step scaling
        multiplies by it)."""
        if self._matrix is None:
            self._matrix = from_lower_triangle(self._lower)
        return self._matrix

    @property
    def lower(self) -> sp.csc_matrix | None:
        """The matrix's lower triangle (CSC), where it was given as one; else None."""
        return self._lower

    def quadratic(self, X: np.ndarray) -> float:
        """``sum_j X[:, j] . A X[:, j]`` of the matrix ``A`` for an (n, 3) ``X``: in one pass over its lower
        triangle where it was given as one and the compiled kernels are at hand, else ``X . (A X)``
        (any number of columns)."""
        L = self._lower
        typed = L is not None and L.indices.dtype == L.indptr.dtype == np.int32 and L.data.dtype == np.float64
        kernels = _kernels.available_points(len(X)) if typed and np.ndim(X) == 2 and np.shape(X)[1] == 3 else None
        if kernels is not None:
            return float(kernels.lower_quadratic(L.indptr, L.indices, L.data, np.ascontiguousarray(X, dtype=float)))
        return float(np.einsum("ij,ij->", X, self.matrix @ X))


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


#: Sparse Cholesky backends, best first: CHOLMOD (supernodal, through cvxopt, the ``fast`` extra)
#: and SuperLU (scipy, always there). Brain, 151k vertices, 2 cores: CHOLMOD analyses in 0.15 s and
#: factorises in 0.17 s where SuperLU takes 1.25 s; solves cost about the same.
CHOLESKY_BACKENDS = ("cholmod", "superlu")


@functools.cache  # looked up once per process (read-only afterwards)
def _cholmod():
    """cvxopt's CHOLMOD module, or None when cvxopt is missing or ``CONFORMAP_CHOLMOD=0``."""
    if os.environ.get("CONFORMAP_CHOLMOD", "1") == "0":
        return None
    return installed("cvxopt.cholmod")


def cholesky_backend(backend: str = "auto") -> str:
    """The backend ``backend`` names: ``"auto"`` is CHOLMOD where cvxopt is installed, else SuperLU.

    Raises
    ------
    OptionError
        For an unknown name, or ``"cholmod"`` without cvxopt.
    """
    if backend == "auto":
        return "cholmod" if _cholmod() is not None else "superlu"
    if backend not in CHOLESKY_BACKENDS:
        raise OptionError(f"unknown Cholesky backend {backend!r}; choose one of auto, {', '.join(CHOLESKY_BACKENDS)}")
    if backend == "cholmod" and _cholmod() is None:
        raise OptionError("the CHOLMOD backend needs cvxopt; install with: pip install 'conformap[fast]'")
    return backend


class SPDFactor(_OfMatrix):
    """A sparse Cholesky factorisation of a symmetric positive definite matrix, for repeated solves.

    CHOLMOD (through cvxopt) where installed: its fill-reducing ordering and symbolic analysis
    are kept, so :meth:`refactor` of a matrix with the same pattern costs only the numeric
    factorisation. Else SuperLU in symmetric mode (no pivoting off the diagonal) after a reverse
    Cuthill-McKee pre-order: SuperLU's minimum-degree ordering breaks ties by input order, and
    some orders (e.g. an icosphere's) make it slow; the pre-order makes the cost depend on the
    mesh, not on how its vertices happen to be numbered (the heat step of a 40,962-vertex
    icosphere: 21 s with plain MMD_AT_PLUS_A, 0.22 s so).

    Parameters
    ----------
    A : (k, k) sparse matrix, symmetric positive definite, or None with ``lower``
    what : str
        Named in the error when the factorisation fails.
    backend : {"auto", "cholmod", "superlu"}
        See :func:`cholesky_backend`.
    lower : (k, k) scipy.sparse.csc_matrix, optional
        Only ``A``'s lower triangle, sorted (CHOLMOD reads no more), in place of ``A``.
    share : SPDFactor, optional
        A factorisation whose CHOLMOD analysis to reuse where the lower triangles' patterns are
        the same (else, and with SuperLU, this one analyses its own). The two take turns: a solve
        by one after the other has factorised refactorises its own matrix first (numeric work
        only), so each always solves with its own matrix.
    order : (k,) int array, optional
        A fill-reducing elimination order for CHOLMOD's analysis (e.g.
        :func:`conformap.mesh.ordering.geometric_nested_dissection`); CHOLMOD keeps the better of it
        and its own minimum-degree order. SuperLU ignores it.

    Attributes
    ----------
    matrix : sparse matrix
        The matrix last factorised.
    backend : str

    Raises
    ------
    SolverError
        If the matrix is found singular or not positive definite.

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> A = sp.diags([[-1.0] * 3, [4.0] * 4, [-1.0] * 3], [-1, 0, 1])
    >>> b = np.ones(4)
    >>> x = SPDFactor(A).solve(b)
    >>> bool(np.allclose(A @ x, b))
    True
    """

    def __init__(
        self,
        A: sp.spmatrix | None,
        what: str = "the matrix",
        backend: str = "auto",
        *,
        lower: sp.csc_matrix | None = None,
        share: SPDFactor | None = None,
        order: np.ndarray | None = None,
    ):
        self.backend = cholesky_backend(backend)
        self.what = what
        self._order = order
        self._analysis: _Analysis | None = None
        self._token = object()  # (what the shared analysis names as the matrix it holds)
        self._block = None  # (CHOLMOD's block right-hand side, kept for the next solve of its shape)
        if share is not None and share.backend == "cholmod":
            self._analysis = share._analysis
        self._factorise(A, lower)

    def _factorise(self, A: sp.spmatrix | None, lower: sp.csc_matrix | None = None) -> None:
        self._matrix, self._lower = A, lower
        if A is None and self.backend != "cholmod":
            A = self.matrix
        if self.backend == "cholmod":
            from cvxopt import matrix, spmatrix

            L = lower_triangle(A) if lower is None else lower
            L.sort_indices()
            k = L.shape[0]
            a = self._analysis
            if a is None or a.broken or not _same_pattern(a.pattern, (L.indptr, L.indices)):
                ij = (L.indices.astype(np.int64), _columns(L.indptr))
                self._M = spmatrix(L.data, *ij, (k, k))
                symbolic = self._symbolic(self._M)
                a = self._analysis = _Analysis((L.indptr, L.indices), self._M, symbolic, self._token)
            else:
                # A copy of the analysed matrix with these values: its pattern is L's, in L's order
                # (cheaper than building a cvxopt matrix from the triplets)
                self._M = +a.matrix
                self._M.V = matrix(np.ascontiguousarray(L.data, dtype=float))
            with a.lock:
                self._numeric()
            return
        # (scipy.sparse.linalg and csgraph are imported where used: 0.08-0.14 s a process, which a map
        # with CHOLMOD and the compiled kernels never needs)
        import scipy.sparse.linalg as spla
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        A = sp.csr_matrix(A)
        self._perm = reverse_cuthill_mckee(A, symmetric_mode=True)
        A = A[self._perm][:, self._perm].tocsc()
        try:
            self._lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise SolverError(f"factorising {self.what} failed: {exc}") from None

    def _symbolic(self, M):
        """CHOLMOD's analysis of ``M``, with the order given, if any (it keeps the better of that and AMD)."""
        if self._order is None:
            return _cholmod().symbolic(M, uplo="L")
        from cvxopt import matrix

        return _cholmod().symbolic(M, p=matrix(np.asarray(self._order, dtype=np.int32).tolist(), tc="i"), uplo="L")

    def _numeric(self) -> None:
        """CHOLMOD's numeric factorisation of this matrix in the (shared) analysis; the caller holds its lock."""
        a = self._analysis
        a.holder = None
        try:
            _cholmod().numeric(self._M, a.symbolic)
        except ArithmeticError as exc:
            a.broken = True  # (it holds a failed factor: whoever uses it next analyses afresh)
            raise SolverError(f"factorising {self.what} failed: not positive definite (column {exc})") from None
        a.holder = self._token

    @property
    def shares_analysis(self) -> bool:
        """Whether this factorisation kept the analysis of the factorisation given as ``share``."""
        return self._analysis is not None and self._analysis.creator is not self._token

    def refactor(self, A: sp.spmatrix) -> SPDFactor:
        """Factorise ``A`` in place of the matrix factorised so far; returns ``self``.

        With CHOLMOD a matrix of the same pattern reuses the ordering and symbolic analysis.
        """
        self._factorise(A)
        return self

    def refactor_lower(self, L: sp.csc_matrix) -> SPDFactor:
        """:meth:`refactor` given only the lower triangle ``L`` (CSC, sorted), e.g.
        :meth:`conformap.linalg.laplacian.LowerPattern.lower`'s: CHOLMOD takes it as it is."""
        self._factorise(None, L)
        return self

    @classmethod
    def from_lower(
        cls,
        L: sp.csc_matrix,
        what: str = "the matrix",
        backend: str = "auto",
        share: SPDFactor | None = None,
        order: np.ndarray | None = None,
    ) -> SPDFactor:
        """A factorisation of the symmetric matrix whose lower triangle is ``L``."""
        return cls(None, what, backend, lower=L, share=share, order=order)

    @property
    def nnz(self) -> int | None:
        """Entries of the factors (the fill-in), where the backend tells it (SuperLU)."""
        return int(self._lu.L.nnz + self._lu.U.nnz) if self.backend == "superlu" else None

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``A^-1 b`` for one right-hand side (k,) or several, (k, r)."""
        b = np.asarray(b, dtype=float)
        if self.backend == "cholmod":
            from cvxopt import matrix

            if self._analysis.broken:  # (a factorisation sharing it failed)
                self._analysis = _Analysis(self._analysis.pattern, self._M, self._symbolic(self._M), self._token)
            a = self._analysis
            with a.lock:
                if a.holder is not self._token:  # another factorisation shares the analysis and holds it now
                    self._numeric()
                if b.ndim == 2 and b.shape[1] > 1:
                    # cvxopt's solve() takes the columns one by one; spsolve() hands CHOLMOD the block,
                    # whose supernodal solve reads the factor once for all of them
                    return self._block_solve(b)
                B = matrix(np.asfortranarray(b))
                _cholmod().solve(a.symbolic, B)
            return np.ascontiguousarray(np.array(B).reshape(b.shape))  # (cvxopt's are column-major)
        x = np.empty_like(b)
        x[self._perm] = self._lu.solve(np.ascontiguousarray(b[self._perm]))
        return x

    def _block_solve(self, b: np.ndarray) -> np.ndarray:
        """CHOLMOD's solve of the (k, r) block ``b`` (the caller holds the analysis' lock).

        The right-hand side is a sparse matrix with every entry in its pattern, kept from the
        last solve of this shape: only its values are written, through a numpy view of a cvxopt
        column (cvxopt's own dense-to-sparse conversion of a new block each time would cost more
        than the solve).
        """
        from cvxopt import matrix, sparse

        k, r = b.shape
        if self._block is None or self._block[0] != b.shape:
            values = matrix(0.0, (k * r, 1))
            self._block = (b.shape, sparse(matrix(1.0, (k, r))), values, np.asarray(memoryview(values)).reshape(r, k))
        _, B, values, view = self._block
        view[:] = b.T
        B.V = values  # (copied into B's own values, column-major as the view wrote them)
        X = _cholmod().spsolve(self._analysis.symbolic, B)
        if len(X) == k * r:  # (a full pattern, as CHOLMOD gives for a dense block; sorted by column, then row)
            rows = np.asarray(memoryview(X.I)).reshape(r, k)
            if np.array_equal(rows, np.broadcast_to(np.arange(k), (r, k))):
                return np.asarray(memoryview(X.V)).reshape(r, k).T.copy()
        return np.ascontiguousarray(np.array(matrix(X)).reshape(b.shape))  # (entries left out: the general way)


class _Analysis:
    """One CHOLMOD symbolic analysis (ordering, elimination tree, supernodes) of a lower-triangle pattern.

    It holds one numeric factor at a time: :class:`SPDFactor` objects given one another as ``share``
    take turns in it, each refactorising its own matrix (numeric work only) when another has held
    it since. The map's cotangent matrix, the puncture correction's Dirichlet form of it and the
    refinement's preconditioner all have the mesh's edge pattern, so one analysis serves a map
    (the brain: 0.14 s each; 655k vertices: 0.65 s each).
    """

    def __init__(self, pattern: tuple[np.ndarray, np.ndarray], matrix, symbolic, creator):
        # (``matrix``: the cvxopt matrix analysed, whose copies carry the other factorisations' values)
        self.pattern, self.matrix, self.symbolic, self.creator = pattern, matrix, symbolic, creator
        self.holder: object | None = None  # the token of the SPDFactor whose numeric factor it holds
        self.broken = False
        self.lock = threading.Lock()  # (a refactorisation and the solve after it are one step)


def _columns(indptr: np.ndarray) -> np.ndarray:
    """Column index of each stored entry of a CSC matrix."""
    return np.repeat(np.arange(len(indptr) - 1, dtype=np.int64), np.diff(indptr))


def _same_pattern(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> bool:
    return all(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def lower_triangle(A: sp.spmatrix) -> sp.csc_matrix:
    """The lower triangle of ``A`` (row >= column) as a CSC matrix with sorted indices, the form CHOLMOD reads.

    Every diagonal entry is stored, a zero one too (scipy drops those in arithmetic), so the
    pattern is the edge pattern a mesh's factorisations share.
    """
    L = sp.tril(sp.csc_matrix(A), format="csc")
    L.sort_indices()
    return _with_diagonal(L)[0]


def from_lower_triangle(L: sp.spmatrix) -> sp.csr_matrix:
    """The symmetric matrix whose lower triangle is ``L`` (CSR)."""
    return (L + sp.tril(L, -1, format="csc").T).tocsr()


def _with_diagonal(L: sp.csc_matrix) -> tuple[sp.csc_matrix, np.ndarray]:
    """A lower triangle (CSC, sorted) with every diagonal entry stored, and where each is in its data.

    ``L`` itself where it stores them all (each first in its column); else a copy with the missing
    ones stored as zeros (scipy drops exact zeros in arithmetic).
    """
    first = L.indptr[:-1]
    if not (np.diff(L.indptr) > 0).all() or not np.array_equal(L.indices[first], np.arange(L.shape[0])):
        C, n = L.tocoo(), L.shape[0]
        d = np.arange(n)
        L = sp.csc_matrix(
            (np.concatenate([C.data, np.zeros(n)]), (np.concatenate([C.row, d]), np.concatenate([C.col, d]))),
            shape=L.shape,
        )  # (the conversion sums the duplicates and keeps the zeros)
        L.sort_indices()
    return L, L.indptr[:-1]


def scaled_plus_diagonal(L: sp.csc_matrix, scale: float, d: np.ndarray) -> sp.csc_matrix:
    """``scale * L + diag(d)`` for a lower triangle ``L``, in ``L``'s own pattern where it stores the diagonal.

    Keeping the pattern lets its factorisation share the analysis of ``L``'s (the heat method's
    ``M + h^2 D`` and the map's ``D``).
    """
    A, slots = _with_diagonal(L * scale)
    A.data[slots] += d
    return A


def _grounded(L: sp.csc_matrix) -> sp.csc_matrix:
    """``D + d_g e_g e_g^T`` from ``D``'s lower triangle: positive definite, with ``D``'s pattern.

    ``g`` is the vertex with the largest diagonal. For ``f`` summing to zero the solution of
    ``(D + d_g e_g e_g^T) x = f`` has ``x_g = 0`` (sum the rows: ``d_g x_g = sum f``) and so solves
    ``D x = f``: grounding ``g`` without cutting its row and column out, so the factorisation keeps
    the mesh's edge pattern (shared with the correction's and the refinement's).
    """
    d = L.diagonal()
    g = int(np.argmax(d))
    A, slots = _with_diagonal(L.copy())
    A.data[slots[g]] += d[g]
    return A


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
    ):
        self.D = sp.csr_matrix(D)
        n = self.D.shape[0]
        self.method = method = resolve_solver(method, n)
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
            self.factor = SPDFactor.from_lower(_grounded(self.lower), "the cotangent matrix", order=order)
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
) -> tuple[np.ndarray, SolveInfo]:
    """The harmonic extension of ``values`` on the vertices ``fixed``: ``D u = 0`` off them, ``u = values`` on them.

    ``D_II u_I = -D_IB u_B`` on the free vertices ``I``, whose block is positive definite
    once one vertex is fixed. Complex values are solved as two real right-hand sides on
    one factorisation (``"direct"``), by Jacobi-preconditioned CG each (``"cg"``) or by CG with a
    multigrid V-cycle (``"amg"``). The direct and multigrid methods work on ``D`` with the fixed
    rows and columns replaced by the identity's (times ``D``'s mean diagonal): the same solution
    for ``I``, with ``D``'s own pattern, so no block is cut out and the analysis of a
    factorisation of ``D`` can serve (``share``).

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
    method = resolve_solver(method, n)
    rtol = _default_rtol(method) if rtol is None else rtol
    free = np.ones(n, dtype=bool)
    free[fixed] = False
    values = np.asarray(values)
    fixed = np.asarray(fixed)
    if method in ("direct", "amg"):
        L = lower_triangle(D) if lower is None else lower
        return _dirichlet_full(D, L, free, fixed, values, share if method == "direct" else None, method, rtol, guess)
    A, B = D[free][:, free], D[free][:, fixed]
    t0 = time.perf_counter()
    rhs = -(B @ values)
    parts = [rhs.real, rhs.imag] if np.iscomplexobj(rhs) else [rhs]
    starts = _starts(guess, len(parts), free)
    xs, its, res = [], [], []
    for r, x0 in zip(parts, starts, strict=True):
        r = np.ascontiguousarray(r)
        rn = float(np.linalg.norm(r))
        x, k = (np.zeros_like(r), 0) if rn == 0 else _jacobi_cg(A, r, rtol, x0=x0)
        rel = float(np.linalg.norm(A @ x - r) / rn) if rn else 0.0
        if not np.all(np.isfinite(x)) or rel > _tol.SOLVE_FAIL_RTOL:
            raise SolverError(f"{method} Dirichlet solve is inaccurate: relative residual {rel:.2e}")
        xs.append(x)
        its.append(k)
        res.append(rel)
    u = np.zeros(n, dtype=values.dtype)
    u[fixed] = values
    u[free] = xs[0] + 1j * xs[1] if len(xs) == 2 else xs[0]
    return u, SolveInfo(method, its, res, 0.0, time.perf_counter() - t0, None)


def _starts(guess: np.ndarray | None, columns: int, rows=slice(None)) -> list[np.ndarray | None]:
    """CG's start for each real column (the real and the imaginary part of a complex ``guess``, its
    ``rows``), non-finite entries 0; Nones without a guess."""
    if guess is None:
        return [None] * columns
    g = np.asarray(guess)[rows]
    g = np.where(np.isfinite(g), g, 0.0)
    return [np.ascontiguousarray(c, dtype=float) for c in ([g.real, g.imag] if columns == 2 else [g.real])]


def _dirichlet_full(
    D: sp.csr_matrix,
    L: sp.csc_matrix,
    free: np.ndarray,
    fixed: np.ndarray,
    values: np.ndarray,
    share,
    method: str = "direct",
    rtol: float = _tol.CG_RTOL,
    guess: np.ndarray | None = None,
) -> tuple[np.ndarray, SolveInfo]:
    """:func:`solve_dirichlet`'s direct and multigrid methods on ``D``'s whole pattern (fixed rows the identity's)."""
    t0 = time.perf_counter()
    isfixed = ~free
    A, slots = _with_diagonal(L.copy())
    A.data[isfixed[A.indices] | isfixed[_columns(A.indptr)]] = 0.0
    scale = float(np.abs(L.diagonal()).mean()) or 1.0
    A.data[slots[fixed]] = scale
    what = "the Dirichlet block of the cotangent matrix"
    if method == "amg":
        factor = MultigridPreconditioner.from_lower(A, what)
    else:
        factor = SPDFactor.from_lower(A, what, share=share)
    t1 = time.perf_counter()
    u0 = np.zeros(len(free), dtype=values.dtype)
    u0[fixed] = values
    rhs = -(D @ u0)
    rhs[fixed] = scale * values
    cols = [rhs.real, rhs.imag] if np.iscomplexobj(rhs) else [rhs]
    its = [0] * len(cols)
    if method == "amg":
        X = np.zeros((len(free), len(cols)))
        for k, (r, x0) in enumerate(zip(cols, _starts(guess, len(cols)), strict=True)):
            if x0 is not None:
                x0[fixed] = r[fixed] / scale  # (the fixed rows' own solution: no residual there)
            if np.any(r):
                X[:, k], its[k] = factor.cg(r, rtol, 10 * len(free), x0)
    else:
        X = factor.solve(np.stack(cols, axis=1))
    X[fixed] = np.stack([values.real, values.imag] if len(cols) == 2 else [values.real], axis=1)  # (exactly)
    R = D @ X  # (D u on the free vertices is D_II u_I - rhs: the residual)
    res = []
    for k, r in enumerate(cols):
        rn = float(np.linalg.norm(r[free]))
        rel = float(np.linalg.norm(R[free, k]) / rn) if rn else 0.0
        if not np.all(np.isfinite(X[:, k])) or rel > _tol.SOLVE_FAIL_RTOL:
            raise SolverError(f"{method} Dirichlet solve is inaccurate: relative residual {rel:.2e}")
        res.append(rel)
    u = X[:, 0] + 1j * X[:, 1] if len(cols) == 2 else X[:, 0].astype(values.dtype)
    u[fixed] = values
    backend = "pyamg" if method == "amg" else factor.backend
    return u, SolveInfo(method, its, res, t1 - t0, time.perf_counter() - t1, backend)
