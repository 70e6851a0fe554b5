"""What the checks find: a :class:`Problem` per kind of defect, with counts and the first offending
indices, and the :class:`MeshReport` of a mesh."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from conformap._exceptions import (
    MeshError,
)

#: How many offending indices a message names.
N_FIRST = 5


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a mesh.

    Attributes
    ----------
    error : type
        The :class:`~conformap.MeshError` subclass that names it.
    message : str
        One line: what, how many, the first offenders, what to do.
    count : int
        How many faces, edges or vertices are affected.
    first : list
        The first offending indices (faces, vertices or ``(i, j)`` edges).
    """

    error: type[MeshError]
    message: str
    count: int
    first: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "error": self.error.__name__,
            "message": self.message,
            "count": int(self.count),
            "first": [list(map(int, x)) if isinstance(x, tuple) else int(x) for x in self.first],
        }


@dataclass
class MeshReport:
    """Validity and topology of a triangle mesh, as found by :func:`validate`.

    Counts that could not be computed (because an earlier problem made them
    meaningless) are ``None``.
    """

    n_vertices: int | None = None
    n_faces: int | None = None
    n_edges: int | None = None
    n_boundary_edges: int | None = None
    n_boundary_loops: int | None = None
    boundary_loop_edges: list[int] = field(default_factory=list)
    n_components: int | None = None
    euler_characteristic: int | None = None
    genus: int | None = None
    signed_volume: float | None = None
    problems: list[Problem] = field(default_factory=list)

    @property
    def valid(self) -> bool:
        """True when a sphere map can be computed."""
        return not self.problems

    @property
    def inward(self) -> bool | None:
        """True when the faces are consistently oriented with normals pointing in."""
        if self.signed_volume is None:
            return None
        return self.signed_volume < 0

    def raise_first(self) -> None:
        """Raise the first problem as its own exception type; do nothing when valid."""
        if self.problems:
            p = self.problems[0]
            more = len(self.problems) - 1
            tail = f" (and {more} more problem{'s' if more > 1 else ''}; run `conformap check`)" if more else ""
            raise p.error(p.message + tail)

    def to_dict(self) -> dict[str, Any]:
        return {
            "valid": self.valid,
            "vertices": self.n_vertices,
            "faces": self.n_faces,
            "edges": self.n_edges,
            "boundary_edges": self.n_boundary_edges,
            "boundary_loops": self.n_boundary_loops,
            "boundary_loop_edges": list(self.boundary_loop_edges),
            "components": self.n_components,
            "euler_characteristic": self.euler_characteristic,
            "genus": self.genus,
            "signed_volume": self.signed_volume,
            "orientation": None if self.inward is None else ("inward" if self.inward else "outward"),
            "problems": [p.to_dict() for p in self.problems],
        }

    def format(self) -> str:
        """A short human-readable report, one fact per line."""

        def show(x: object) -> str:
            return "-" if x is None else str(x)

        lines = [
            f"vertices:        {show(self.n_vertices)}",
            f"faces:           {show(self.n_faces)}",
            f"edges:           {show(self.n_edges)}",
            f"boundary edges:  {show(self.n_boundary_edges)} in {show(self.n_boundary_loops)} loop(s)",
            f"components:      {show(self.n_components)}",
            f"euler char.:     {show(self.euler_characteristic)}",
            f"genus:           {show(self.genus)}",
        ]
        if self.inward is not None:
            lines.append(
                "orientation:     "
                + (
                    "inward (faces will be flipped for the map; your file is kept as it is)"
                    if self.inward
                    else "outward"
                )
            )
        if self.valid and self.n_boundary_loops:
            lines.append("valid:           yes, a genus-0 surface with one boundary loop: it maps to the disk")
        elif self.valid:
            lines.append("valid:           yes, a closed genus-0 surface")
        else:
            lines.append(f"valid:           no, {len(self.problems)} problem(s)")
            lines += [f"  {p.error.__name__}: {p.message}" for p in self.problems]
        return "\n".join(lines)


def _first(idx: np.ndarray) -> list:
    return [int(i) for i in np.asarray(idx).ravel()[:N_FIRST]]


def _first_edges(e: np.ndarray) -> list:
    return [(int(a), int(b)) for a, b in np.asarray(e)[:N_FIRST]]


def _fmt(idx: list) -> str:
    return ", ".join(str(i) for i in idx)


def _fmt_edges(e: list) -> str:
    return ", ".join(f"{a}-{b}" for a, b in e)
