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

from conformap._exceptions import (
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
#: The modules reached as attributes of the package (the subpackages, and the public modules of __all__).
_SUBMODULES = {
    "batch": "batch",
    "distortion": "mesh.distortion",
    "flatten": "texture.flatten",
    "gallery": "gallery",
    "io": "io",
    "job": "job",
    "linalg": "linalg",
    "maps": "maps",
    "mesh": "mesh",
    "neuro": "io.neuro",
    "prepare": "mesh.prepare",
    "refine": "refine",
    "render": "render",
    "texture": "texture",
    "view": "view",
}
#: The top-level names and the module each comes from.
_NAMES = {
    "MeshReport": "mesh.problems",
    "check_mesh": "mesh.checks",
    "validate": "mesh.checks",
    "MeshFile": "io",
    "read_mesh": "io",
    "write_mesh": "io",
    "cotangent_laplacian": "linalg.laplacian",
    "MapOptions": "maps.options",
    "LaplacianSolver": "linalg.solve",
    "SolveInfo": "linalg.solve",
    "SphereMap": "maps.sphere",
    "SphereMapper": "maps.sphere",
    "sphere_map": "maps.sphere",
    "Step": "maps.steps",
    "StepKind": "maps.steps",
    "DiskMap": "maps.disk",
    "disk_map": "maps.disk",
    "texture_mesh": "texture.textured",
    "UVMesh": "texture",
    "export_textured": "texture.export",
    "render_mesh": "render",
    "write_viewer": "view",
}


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f".{_SUBMODULES[name]}", __name__)
    if name in _NAMES:
        value = getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
        globals()[name] = value  # (found directly next time)
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_SUBMODULES) | set(_NAMES))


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
    "write_viewer",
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
