"""conformap: conformal maps of genus-0 triangle surfaces onto the unit sphere (closed) or the disk (open).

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

import importlib
from typing import Any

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

# The rest is imported when first used (PEP 562): `import conformap` and the command's start-up then
# load no numpy or scipy, so Ctrl-C during those imports lands in the command's own handler.
_SUBMODULES = {
    "batch",
    "disk",
    "distortion",
    "export",
    "flatten",
    "gallery",
    "neuro",
    "prepare",
    "render",
    "repair",
    "texture",
}
_NAMES = {
    "MeshReport": "checks",
    "check_mesh": "checks",
    "validate": "checks",
    "MeshFile": "io",
    "read_mesh": "io",
    "write_mesh": "io",
    "cotangent_laplacian": "laplacian",
    "MapOptions": "options",
    "LaplacianSolver": "solve",
    "SolveInfo": "solve",
    "SphereMap": "sphere",
    "SphereMapper": "sphere",
    "sphere_map": "sphere",
    "Step": "stages",
    "StepKind": "stages",
    "DiskMap": "disk",
    "disk_map": "disk",
    "texture_mesh": "textured",
    "UVMesh": "texture",
    "export_textured": "export",
    "render_mesh": "render",
}


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name in _NAMES:
        value = getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
        globals()[name] = value  # (found directly next time)
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | _SUBMODULES | set(_NAMES))


__version__ = "0.1.0"

__all__ = [
    "sphere_map",
    "SphereMapper",
    "SphereMap",
    "disk_map",
    "DiskMap",
    "texture_mesh",
    "UVMesh",
    "export_textured",
    "render_mesh",
    "MapOptions",
    "Step",
    "StepKind",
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
    "prepare",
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
