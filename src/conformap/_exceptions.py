"""Exception types raised by conformap.

Every problem a user can cause derives from :class:`ConformapError`; the CLI
turns those into one line on stderr and exit code 2. Mesh problems each have
their own class deriving from :class:`MeshError` so callers can catch exactly
the one they care about.
"""

from __future__ import annotations

__all__ = [
    "ConformapError",
    "MeshError",
    "NotTriangleMeshError",
    "NonFiniteCoordinatesError",
    "FaceIndexError",
    "DegenerateFaceError",
    "DuplicateFaceError",
    "UnreferencedVertexError",
    "NonManifoldEdgeError",
    "NonManifoldVertexError",
    "NotClosedError",
    "OrientationError",
    "DisconnectedError",
    "GenusError",
    "MeshReadError",
    "MeshWriteError",
    "SolverError",
    "MissingDependencyError",
    "OptionError",
    "ImageReadError",
]


class ConformapError(Exception):
    """Base class of every error conformap raises for a user's input or setup."""


class MeshError(ConformapError, ValueError):
    """The mesh cannot be mapped to the sphere; subclasses name the problem."""


class NotTriangleMeshError(MeshError):
    """Arrays of the wrong shape or type, or faces that are not triangles."""


class NonFiniteCoordinatesError(MeshError):
    """Some vertex coordinates are NaN or infinite."""


class FaceIndexError(MeshError):
    """A face refers to a vertex index out of range, or repeats an index."""


class DegenerateFaceError(MeshError):
    """Some faces have zero area (collinear or coincident corners)."""


class DuplicateFaceError(MeshError):
    """Some faces use the same three vertices as another face."""


class UnreferencedVertexError(MeshError):
    """Some vertices belong to no face."""


class NonManifoldEdgeError(MeshError):
    """An edge is shared by more than two faces."""


class NonManifoldVertexError(MeshError):
    """The faces around a vertex form more than one fan (a pinched vertex)."""


class NotClosedError(MeshError):
    """The surface has boundary edges (holes): a sphere map needs a closed surface."""


class OrientationError(MeshError):
    """Neighbouring faces are oriented inconsistently (or the surface is non-orientable)."""


class DisconnectedError(MeshError):
    """The mesh has more than one connected component."""


class GenusError(MeshError):
    """The surface is closed but not a topological sphere (Euler characteristic != 2)."""


class MeshReadError(ConformapError, OSError):
    """A mesh file is missing, unreadable or in an unknown format."""


class ImageReadError(ConformapError, OSError):
    """A texture image is missing, unreadable or not an image."""


class MeshWriteError(ConformapError, OSError):
    """An output file could not be written (nothing was left behind)."""


class SolverError(ConformapError, RuntimeError):
    """A linear solve failed: NaN, non-convergence or a singular factorisation."""


class MissingDependencyError(ConformapError, ImportError):
    """An optional dependency needed for this feature is not installed."""


class OptionError(ConformapError, ValueError):
    """An option's value, or a combination of options, that a map cannot use."""
