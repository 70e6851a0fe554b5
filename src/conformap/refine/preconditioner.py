"""The refinement's preconditioner: a cotangent Laplacian of the image, factorised once a pass and kept for the next."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from conformap.linalg.factor import SPDFactor
from conformap.linalg.iterative import MultigridPreconditioner
from conformap.linalg.laplacian import LowerPattern

#: Cotangent weights are clamped to at least this in the repair patch and the preconditioner.
WEIGHT_FLOOR = 1e-3


#: ... and at most this (the cotangent of about 5.7 degrees).
WEIGHT_CAP = 10.0


#: The preconditioner's cotangent weights are at least this (obtuse corners would make it
#: indefinite), and its diagonal is lifted by this fraction (it is singular on the constants).
PRECOND_COT_FLOOR = 0.05


PRECOND_SHIFT = 1e-8


class PreconditionerSlot:
    """The refinement's preconditioner, kept between the passes over one mesh.

    Each pass refactorises it in place, so CHOLMOD's ordering and symbolic analysis of the
    mesh's edge pattern are done once per map, not once per pass (the brain: 0.14 s each), and
    given ``share`` (the map's factorisation of that pattern) not even once.

    Parameters
    ----------
    pattern : LowerPattern, optional
        The mesh's edge pattern, when the caller has it.
    share : SPDFactor, optional
        See :class:`conformap.linalg.factor.SPDFactor`.
    multigrid : bool
        A multigrid V-cycle (:class:`conformap.linalg.iterative.MultigridPreconditioner`) in place of the
        factorisation, for maps with the ``"amg"`` solver.
    held : (n,) bool array, optional
        Vertices that do not move (:class:`PatchSpace`'s): their rows and columns are the
        identity's, so the preconditioner is the free vertices' Dirichlet problem.
    """

    def __init__(
        self,
        pattern: LowerPattern | None = None,
        share: SPDFactor | None = None,
        multigrid: bool = False,
        held: np.ndarray | None = None,
    ) -> None:
        self.factor: SPDFactor | MultigridPreconditioner | None = None
        self.pattern = pattern  # (the mesh's edges: each pass's weights fill it in)
        self.share = share  # (a factorisation of that pattern whose analysis to reuse: the map's)
        self.multigrid = multigrid
        self.held = held


def _preconditioner(F: np.ndarray, cot: np.ndarray, area2: np.ndarray, n: int, slot: PreconditionerSlot):
    """The preconditioner's factorisation, kept in ``slot``: the one there (this pass's, or an earlier
    pass's over the same mesh) is refactorised in place, which keeps CHOLMOD's ordering and analysis
    (same pattern: the mesh's edges)."""
    # The energy's Hessian scales like the mesh Laplacian divided by the image's triangle size.
    w = np.maximum(cot, PRECOND_COT_FLOOR) / np.maximum(area2, np.finfo(float).tiny)[:, None]
    if slot.pattern is None or slot.pattern.n != n:
        slot.pattern = LowerPattern(F, n)
    K = slot.pattern.lower(w, PRECOND_SHIFT)  # (its lower triangle, all CHOLMOD reads)
    if slot.held is not None:
        _hold_rows(K, slot.held)
    if slot.factor is None and slot.multigrid:
        slot.factor = MultigridPreconditioner.from_lower(K, "the refinement's preconditioner")
    elif slot.factor is None:
        slot.factor = SPDFactor.from_lower(K, "the refinement's preconditioner", share=slot.share)
    else:
        slot.factor.refactor_lower(K)
    return slot.factor


def _hold_rows(K: sp.csc_matrix, held: np.ndarray) -> None:
    """Make the rows and columns of ``held`` those of the identity in a lower triangle ``K`` (CSC,
    each column's diagonal stored first, as :class:`LowerPattern` gives it), in place.

    Free of its neighbours, the preconditioner is the free vertices' Dirichlet problem: with the
    held rows merely left out of the steps, the free ones next to them are solved as if their
    held neighbours could float along, and the steps shrink to nothing (the brain's patches
    around its worst corners: not a degree gained).
    """
    columns = np.repeat(np.arange(K.shape[1]), np.diff(K.indptr))
    K.data[held[K.indices] | held[columns]] = 0.0
    K.data[K.indptr[:-1][held]] = 1.0
