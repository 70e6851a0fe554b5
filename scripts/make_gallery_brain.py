"""Make ``src/conformap/data/brain_rh_white_S1_20k.npz``, the gallery's Figure 4 brain.

pycortex's sample subject S1, right white-matter surface (BSD-2-Clause, see
``src/conformap/data/README.md``), decimated with VTK's quadric decimation to about 20,000
triangles and checked to be a valid closed genus-0 mesh. Run from the repository root with
``../shared/meshes`` beside it: ``python scripts/make_gallery_brain.py``.
"""

from pathlib import Path

import numpy as np
import pyvista as pv

from conformap import read_mesh
from conformap.mesh.checks import validate

SOURCE = Path(__file__).resolve().parents[1].parent / "shared" / "meshes" / "brain_rh_white_pycortex_S1.obj"
TARGET = Path(__file__).resolve().parents[1] / "src" / "conformap" / "data" / "brain_rh_white_S1_20k.npz"
TRIANGLES = 20000

mf = read_mesh(SOURCE)
poly = pv.PolyData(mf.V, np.hstack([np.full((len(mf.F), 1), 3), mf.F]).ravel())
d = poly.decimate(1.0 - TRIANGLES / len(mf.F)).triangulate().clean()
V, F = np.asarray(d.points, dtype=np.float32), d.faces.reshape(-1, 4)[:, 1:].astype(np.int32)
report = validate(V.astype(float), F)
if not report.valid:
    raise SystemExit(f"decimated mesh is not a valid genus-0 surface: {report}")
np.savez_compressed(TARGET, V=V, F=F)
print(f"wrote {TARGET}: {len(V)} vertices, {len(F)} faces, {TARGET.stat().st_size / 1024:.0f} KiB")
