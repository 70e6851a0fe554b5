"""What a mapper knows of its mesh (:class:`MapContext`: the matrix, the solver, the numbering, the
cotangents) and what one map of it owns (:class:`OneMap`: its preconditioner, its progress)."""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sp

from conformap._exceptions import OptionError
from conformap._numeric import fixed_sample, inverse_permutation
from conformap.backend import Backend, resolve_backend
from conformap.linalg.geodesic import HeatGeodesics
from conformap.linalg.laplacian import LowerPattern, cotangents
from conformap.linalg.solve import LaplacianSolver
from conformap.maps.mobius_search import optimal_mobius
from conformap.mesh.distortion import corner_angles, log_area_ratio
from conformap.mesh.geometry import face_areas, vertex_areas
from conformap.refine.descent import RefineInfo, refine_angles
from conformap.refine.energies import angle_energy
from conformap.refine.preconditioner import PreconditionerSlot
from conformap.refine.spaces import SPHERE, SphereSpace

#: The angle gauge's objective is evaluated on a fixed sample of at most this many faces:
#: enough to fix three parameters, and it keeps each evaluation of the search cheap on large meshes.
ANGLE_GAUGE_FACES = 20000


def _silent(name: str) -> None:
    """The progress callback when none is given."""


def progress_callback(progress: Any) -> Callable[[str], None]:
    """A map's ``progress``, or one that says nothing for None; an OptionError for something that
    cannot be called."""
    if progress is None:
        return _silent
    if not callable(progress):
        raise OptionError(f"progress must be a callable taking a stage's name, got {type(progress).__name__}")
    return progress


class _Numbering:
    """A context's numbers of a mesh's faces or vertices against the input's: ``order[k]`` is the
    input's number of element ``k`` (``order`` None: the same numbers)."""

    def __init__(self, order: np.ndarray | None, count: int):
        self.order, self.count = order, count

    @cached_property
    def rank(self) -> np.ndarray:
        """Each input element's number in the context (the inverse of ``order``)."""
        return inverse_permutation(self.order)

    def input(self, k: int) -> int:
        return int(k) if self.order is None else int(self.order[k])

    def context(self, k: int) -> int:
        return int(k) if self.order is None else int(self.rank[k])

    def sample(self, k: int) -> np.ndarray:
        """The context's numbers of :func:`~conformap._numeric.fixed_sample`'s ``k`` input elements, sorted."""
        pick = fixed_sample(self.count, k)
        return pick if self.order is None else np.sort(self.rank[pick])


class MapContext:
    """One mesh and what every map of it shares, each part computed once when first needed.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array, outward oriented
    D : (n, n) sparse matrix, the cotangent matrix
    solver : LaplacianSolver or None, its factorisation (None where no stage needs it)
    space : SphereSpace, optional
        Where the refinements move the points: the unit sphere, or a planar map's
        (:class:`conformap.maps.disk.PlaneSpace`, points ``(x, y, 1)``).
    pattern : LowerPattern, optional
        The mesh's edge pattern, when the mapper built ``D`` from it (the refinement's
        preconditioner fills it in anew each pass).
    cotangents : (m, 3) float array, optional
        The input's cotangents, when the caller has them.
    face_order : (m,) int array, optional
        Where ``F`` holds the input's faces in another order (``F = F_input[face_order]``, a
        cache-friendly one: :func:`conformap.mesh.ordering.spatial_face_order`), the input's number of
        each row: :meth:`input_face` and :meth:`context_face` translate, steps report the input's
        numbers, and ties and samples go by them.
    vertex_order : (n,) int array, optional
        Likewise for the vertices (``V = V_input[vertex_order]``, ``F`` in these numbers):
        :meth:`input_vertex`, :meth:`context_vertex`, :meth:`vertex_sample` and :meth:`to_input`
        translate (:func:`conformap.mesh.ordering.spatial_layout`).
    backend : Backend, optional
        What every refinement and energy of the maps runs on (default the environment's,
        :func:`conformap.backend.resolve_backend`, resolved here once).
    """

    def __init__(
        self,
        V: np.ndarray,
        F: np.ndarray,
        D: sp.spmatrix,
        solver: LaplacianSolver | None,
        space: SphereSpace = SPHERE,
        *,
        pattern: LowerPattern | None = None,
        cotangents: np.ndarray | None = None,
        face_order: np.ndarray | None = None,
        vertex_order: np.ndarray | None = None,
        backend: Backend | None = None,
    ):
        self.V, self.F, self.D, self.solver, self.space, self.pattern = V, F, D, solver, space, pattern
        self.backend = resolve_backend() if backend is None else backend
        self.face_order, self.vertex_order = face_order, vertex_order
        self.face_areas = face_areas(V, F)
        self.vertex_areas = vertex_areas(V, F, self.face_areas)  # (from those areas: computed once)
        if cotangents is not None:
            self.__dict__["cotangents"] = cotangents  # (the cached property's value, computed by the caller)

    @cached_property
    def _faces(self) -> _Numbering:
        return _Numbering(self.face_order, len(self.F))

    @cached_property
    def _vertices(self) -> _Numbering:
        return _Numbering(self.vertex_order, len(self.V))

    def input_face(self, f: int) -> int:
        """The input's number of the face in row ``f`` of ``F``."""
        return self._faces.input(f)

    def context_face(self, f: int) -> int:
        """The row of ``F`` holding the input's face ``f``."""
        return self._faces.context(f)

    def face_sample(self, k: int) -> np.ndarray:
        """Rows of ``F`` holding ``k`` of the input's faces, the same ones whatever the order of ``F``
        (:func:`~conformap._numeric.fixed_sample` of the input's numbers), sorted."""
        return self._faces.sample(k)

    def input_vertex(self, v: int) -> int:
        """The input's number of vertex ``v`` of ``V``."""
        return self._vertices.input(v)

    def context_vertex(self, v: int | None) -> int | None:
        """The number in ``V`` of the input's vertex ``v`` (None stays None)."""
        return None if v is None else self._vertices.context(v)

    def vertex_sample(self, k: int) -> np.ndarray:
        """Vertices of ``V`` that are ``k`` of the input's, the same ones whatever the numbering (sorted)."""
        return self._vertices.sample(k)

    def to_input(self, X: np.ndarray) -> np.ndarray:
        """Per-vertex rows ``X`` (n, ...) of ``V``'s vertices in the input's order."""
        if self.vertex_order is None:
            return X
        out = np.empty_like(X)
        out[self.vertex_order] = X
        return out

    @cached_property
    def centroid_directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Each vertex's direction from the surface's area-weighted centroid, and its weight.

        The target of the default orientation (:func:`conformap.maps.gauge.orientation_fit`):
        weights are the vertex areas, zero for a vertex at the centroid itself.
        """
        w = self.vertex_areas
        d = self.V - (w @ self.V) / w.sum()
        r = np.linalg.norm(d, axis=1)
        ok = r > 0
        U = np.zeros_like(d)
        U[ok] = d[ok] / r[ok, None]
        return U, np.where(ok, w, 0.0)

    @cached_property
    def theta0(self) -> np.ndarray:
        """The input's corner angles, (m, 3)."""
        return corner_angles(self.V, self.F)

    @cached_property
    def cotangents(self) -> np.ndarray:
        """The cotangents of the input's corner angles, (m, 3)."""
        return cotangents(self.V, self.F)

    def refine(self, S: np.ndarray, iterations: int, **kw: Any) -> tuple[np.ndarray, RefineInfo]:
        """:func:`conformap.refine.refine_angles` of ``S`` with this mesh's angles and cotangents."""
        return refine_angles(
            self.V,
            self.F,
            S,
            iterations=iterations,
            theta0=self.theta0,
            cot=self.cotangents,
            space=self.space,
            backend=self.backend,
            **kw,
        )

    def one_map(self, progress: Callable[[str], None] | None = None) -> OneMap:
        """A view of this context for one map, with what that map keeps to itself.

        Where ``progress`` (the map's stage callback) has a ``step`` method, each refinement
        pass calls it with its steps so far (:class:`conformap.cli._report.Progress` shows a
        long pass's steps that way); a plain callable hears of the stages only.
        """
        return OneMap(self, getattr(progress, "step", None))

    def geodesics(self) -> HeatGeodesics:
        """Heat-method distances for the default poles, on the map's factorisation.

        A new one each call, not kept: a map needs it only while it chooses its poles, before
        its refinement, and its factorisation held on through that would raise the map's peak
        memory.
        """
        return HeatGeodesics(self.V, self.F, D=self.D, solver=self.solver, cot=self.cotangents, areas=self.vertex_areas)

    @cached_property
    def _angle_sample(self) -> tuple[np.ndarray, Callable[[np.ndarray], float]]:
        """The vertices of a fixed face sample, and the angle energy of those faces' points.

        The energy is ``inf`` if any sampled face is flipped and has a ``.gradient``.
        """
        F, th = self.F, self.theta0
        # (the sample of a mesh large enough for the compiled kernels is summed by them too)
        kernels = self.backend.faces(len(F))
        backend = Backend(kernels, every_size=True) if kernels is not None else Backend()
        if len(F) > ANGLE_GAUGE_FACES:
            pick = self.face_sample(ANGLE_GAUGE_FACES)
            F, th = F[pick], th[pick]
        verts, F = np.unique(F, return_inverse=True)
        F = F.reshape(-1, 3)

        def objective(T: np.ndarray) -> float:
            E, _, det, _ = angle_energy(T, F, th, backend=backend)
            return E if np.all(det > 0) else np.inf

        def gradient(T: np.ndarray) -> np.ndarray:
            return angle_energy(T, F, th, gradient=True, backend=backend)[1]

        objective.gradient, objective.mean = gradient, lambda T: _mean_angle_error(T, F, th)
        return verts, objective

    def angle_mobius(self, S: np.ndarray, *, fix_poles: bool = False) -> tuple[np.ndarray, float, float]:
        """:func:`~conformap.maps.mobius_search.optimal_mobius` of the angle energy on a fixed sample of faces.

        Only the sample's vertices are transformed while searching (a 150k-vertex map: 20 times
        fewer points per evaluation). ``fix_poles``: a dilation about the poles only (Newton's
        method over the boosts along their axis).
        """
        verts, objective = self._angle_sample
        return optimal_mobius(S[verts], objective, fix_poles=fix_poles, gradient=objective.gradient)

    def angle_energy_sample(self, S: np.ndarray) -> float:
        """The angle gauge's objective (the angle energy on its face sample) of ``S``."""
        verts, objective = self._angle_sample
        return float(objective(S[verts]))

    def angle_mean(self, S: np.ndarray) -> float:
        """Mean corner-angle error of ``S`` in degrees (as ``angle_distortion``, on the cached :attr:`theta0`)."""
        return _mean_angle_error(S, self.F, self.theta0)

    def log_area_mean(self, S: np.ndarray) -> float:
        """Mean ``|log area ratio|`` of ``S``."""
        return float(np.abs(log_area_ratio(self.V, S, self.F)).mean())


def _mean_angle_error(S: np.ndarray, F: np.ndarray, theta0: np.ndarray) -> float:
    """Mean |corner angle of ``S`` - ``theta0``| over the faces ``F``, in degrees."""
    return float(np.degrees(np.abs(corner_angles(S, F) - theta0)).mean())


def _shared(name: str) -> property:
    """A :class:`OneMap` attribute that is its context's ``name``."""
    return property(lambda self: getattr(self.context, name), doc=f"The context's ``{name}``.")


class OneMap:
    """One map's view of a :class:`MapContext`: everything the context shares between maps, plus
    the refinement's preconditioner, which this map's passes refactorise in turn. Its factor is
    this map's own, in the CHOLMOD analysis of the mapper's cotangent factor (the correction's
    too): factors sharing an analysis take turns in it, each refactorising its own matrix when
    another held it last, so maps of one mapper, even in threads at once, never solve with
    another's matrix (:class:`conformap.linalg.factor.SPDFactor`).
    """

    def __init__(self, context: MapContext, steps: Callable[[int], None] | None = None):
        self.context = context
        factor = None if context.solver is None else context.solver.factor
        amg = context.solver is not None and context.solver.method == "amg"
        self.preconditioner = PreconditionerSlot(pattern=context.pattern, share=factor, multigrid=amg)
        self.step_progress = steps  # (told each refinement pass's steps so far: see one_map)

    # What the mesh owns, read from its context (named one by one: a map's view adds, never hides)
    V = _shared("V")
    F = _shared("F")
    D = _shared("D")
    solver = _shared("solver")
    backend = _shared("backend")
    space = _shared("space")
    vertex_areas = _shared("vertex_areas")
    face_areas = _shared("face_areas")
    theta0 = _shared("theta0")
    cotangents = _shared("cotangents")
    vertex_order = _shared("vertex_order")
    face_order = _shared("face_order")
    pattern = _shared("pattern")
    to_input = _shared("to_input")
    input_face = _shared("input_face")
    input_vertex = _shared("input_vertex")
    context_face = _shared("context_face")
    context_vertex = _shared("context_vertex")
    face_sample = _shared("face_sample")
    vertex_sample = _shared("vertex_sample")
    centroid_directions = _shared("centroid_directions")
    geodesics = _shared("geodesics")
    angle_mobius = _shared("angle_mobius")
    angle_energy_sample = _shared("angle_energy_sample")
    angle_mean = _shared("angle_mean")
    log_area_mean = _shared("log_area_mean")
    _angle_sample = _shared("_angle_sample")

    def refine(self, S: np.ndarray, iterations: int, **kw: Any) -> tuple[np.ndarray, RefineInfo]:
        """:meth:`MapContext.refine` with this map's preconditioner (and its step progress)."""
        kw.setdefault("progress", self.step_progress)
        return self.context.refine(S, iterations, preconditioner=self.preconditioner, **kw)
