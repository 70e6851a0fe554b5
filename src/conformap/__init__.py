"""conformap: conformal maps of closed genus-0 triangle surfaces onto the unit sphere.

The method is Angenent, Haker, Tannenbaum and Kikinis, "Conformal surface
parameterization for texture mapping" (IEEE TVCG 2000), with its orientation
corrected so that maps have degree +1.

Examples
--------
>>> import conformap
>>> V, F = conformap.gallery.bumpy_sphere(3)
>>> m = conformap.sphere_map(V, F)
>>> m.S.shape == V.shape
True
"""

from __future__ import annotations

from . import distortion, flatten, gallery, neuro
from ._exceptions import (
    ConformapError,
    DegenerateFaceError,
    DisconnectedError,
    DuplicateFaceError,
    FaceIndexError,
    GenusError,
    ImageReadError,
    MeshError,
    MeshReadError,
    MeshWriteError,
    MissingDependencyError,
    NonFiniteCoordinatesError,
    NonManifoldEdgeError,
    NonManifoldVertexError,
    NotClosedError,
    NotTriangleMeshError,
    OptionError,
    OrientationError,
    SolverError,
    UnreferencedVertexError,
)
from .checks import MeshReport, check_mesh, validate
from .io import MeshFile, read_mesh, write_mesh
from .laplacian import cotangent_laplacian
from .options import MapOptions
from .solve import LaplacianSolver, SolveInfo
from .sphere import SphereMap, SphereMapper, sphere_map
from .stages import Step

__version__ = "0.1.0"

__all__ = [
    "sphere_map",
    "SphereMapper",
    "SphereMap",
    "MapOptions",
    "Step",
    "validate",
    "check_mesh",
    "MeshReport",
    "cotangent_laplacian",
    "LaplacianSolver",
    "SolveInfo",
    "read_mesh",
    "write_mesh",
    "MeshFile",
    "gallery",
    "distortion",
    "neuro",
    "flatten",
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
    "ImageReadError",
    "MeshReadError",
    "MeshWriteError",
    "SolverError",
    "MissingDependencyError",
    "OptionError",
]
