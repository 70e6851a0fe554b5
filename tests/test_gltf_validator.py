"""Every glTF conformap writes passes the Khronos glTF validator with no error (npm's
``gltf-validator``, run by Node where ``CONFORMAP_GLTF_VALIDATOR`` names its folder; CI installs it)."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from _common import DATA
from conformap.cli import main

VALIDATOR = os.environ.get(
    "CONFORMAP_GLTF_VALIDATOR", str(Path(__file__).parents[1] / ".ci-node/node_modules/gltf-validator")
)
SCRIPT = """
const fs = require('fs');
const validator = require(process.argv[1]);  // (node -e: the arguments follow node itself)
validator.validateBytes(new Uint8Array(fs.readFileSync(process.argv[2]))).then((r) => {
  const errors = r.issues.messages.filter((m) => m.severity === 0);
  console.log(JSON.stringify({errors: r.issues.numErrors, messages: errors}));
});
"""


def _validated(path: Path) -> dict:
    if shutil.which("node") is None or not Path(VALIDATOR).is_dir():
        pytest.skip(f"needs Node and the Khronos glTF validator in {VALIDATOR} (npm install gltf-validator)")
    out = subprocess.run(["node", "-e", SCRIPT, VALIDATOR, str(path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip(), out.stderr
    return json.loads(out.stdout)


@pytest.mark.slow
@pytest.mark.needs("PIL", "trimesh", "embreex")
@pytest.mark.parametrize(
    "args",
    [
        ["texture", "{spot}", "-o", "{out}", "--grid"],
        ["bake", "{spot}", "-o", "{out}", "--layer", "lighting", "occlusion", "normal", "--samples", "4"],
        ["bake", "{spot}", "-o", "{out}", "--layer", "curvature", "--size", "64", "64"],
        ["bake", "{spot}", "-o", "{out}", "--layer", "lighting", "tangent", "--size", "128", "128"],
    ],
    ids=["texture", "bake-occlusion", "bake-curvature", "bake-tangent"],
)
def test_the_gltf_written_passes_the_khronos_validator(tmp_path, capsys, args):
    out = tmp_path / "spot.glb"
    filled = [a.format(spot=DATA / "spot.obj", out=out) for a in args]
    assert main([*filled, "--quality", "fast", "-q"]) == 0
    report = _validated(out)
    assert report["errors"] == 0, report["messages"]
