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
try:
    conformap.read_mesh(sys.argv[1])
except conformap.MissingDependencyError as exc:
    print(exc)
"""


def test_core_only(tmp_path):
    p = tmp_path / "x.obj"
    p.write_text("v 0 0 0\n")
    r = subprocess.run([sys.executable, "-c", CODE, str(p)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "reading mesh files needs 'meshio'" in r.stdout and "pip install 'conformap[io]'" in r.stdout
