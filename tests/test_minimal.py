"""conformap imports and maps with numpy and scipy alone; extras fail with an install hint."""

import subprocess
import sys

CODE = """
import sys
sys.modules["meshio"] = None  # unimportable, as when the io extra is not installed
import conformap
assert "meshio" not in [m for m in sys.modules if sys.modules[m] is not None]
m = conformap.sphere_map(*conformap.gallery.icosphere(2))
assert m.distortion()["flipped"] == 0
print("obj vertices", len(conformap.read_mesh(sys.argv[1]).V))  # OBJ: conformap's own reader
try:
    conformap.read_mesh(sys.argv[2])
except conformap.MissingDependencyError as exc:
    print(exc)
"""


def test_core_only(tmp_path):
    p, q = tmp_path / "x.obj", tmp_path / "x.ply"
    p.write_text("v 0 0 0\n")
    q.write_text("ply\n")
    r = subprocess.run([sys.executable, "-c", CODE, str(p), str(q)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "obj vertices 1" in r.stdout
    assert "reading mesh files needs 'meshio'" in r.stdout and "pip install 'conformap[io]'" in r.stdout
