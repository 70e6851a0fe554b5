"""Sparse Cholesky factorisations of symmetric positive definite matrices: CHOLMOD (the fast extra)
or SuperLU, one analysis shared by the factorisations of one pattern."""

from __future__ import annotations

import threading

import numpy as np
import scipy.sparse as sp

from conformap._exceptions import SolverError
from conformap.backend import cholesky_backend, cholmod_module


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

    def quadratic(self, X: np.ndarray, kernels=None) -> float:
        """``sum_j X[:, j] . A X[:, j]`` of the matrix ``A`` for an (n, 3) ``X``: in one pass over its lower
        triangle where it was given as one and ``kernels`` (compiled, or None) are given, else
        ``X . (A X)`` (any number of columns)."""
        L = self._lower
        typed = L is not None and L.indices.dtype == L.indptr.dtype == np.int32 and L.data.dtype == np.float64
        kernels = kernels if typed and np.ndim(X) == 2 and np.shape(X)[1] == 3 else None
        if kernels is not None:
            return float(kernels.lower_quadratic(L.indptr, L.indices, L.data, np.ascontiguousarray(X, dtype=float)))
        return float(np.einsum("ij,ij->", X, self.matrix @ X))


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
        See :func:`conformap.backend.cholesky_backend`.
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
            return cholmod_module().symbolic(M, uplo="L")
        from cvxopt import matrix

        order = matrix(np.asarray(self._order, dtype=np.int32).tolist(), tc="i")
        return cholmod_module().symbolic(M, p=order, uplo="L")

    def _numeric(self) -> None:
        """CHOLMOD's numeric factorisation of this matrix in the (shared) analysis; the caller holds its lock."""
        a = self._analysis
        a.holder = None
        try:
            cholmod_module().numeric(self._M, a.symbolic)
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
                cholmod_module().solve(a.symbolic, B)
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
        X = cholmod_module().spsolve(self._analysis.symbolic, B)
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
