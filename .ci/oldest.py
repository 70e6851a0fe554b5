"""Print the oldest versions pyproject.toml allows, one ``name==floor`` a line, for an extra and its parts.

Usage: python .ci/oldest.py EXTRA   (e.g. test: the core dependencies, the test extra and every
extra it names). .ci/run installs exactly these, so a floor that is wrong cannot land.
"""

import re
import sys
import tomllib
from pathlib import Path

project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
extras = project["optional-dependencies"]


def requirements(extra: str) -> list[str]:
    out = []
    for req in extras[extra]:
        inner = re.fullmatch(r"conformap\[([\w,]+)\]", req)
        out += [r for e in inner.group(1).split(",") for r in requirements(e)] if inner else [req]
    return out


pins = {}
for req in project["dependencies"] + requirements(sys.argv[1]):
    name, floor = re.fullmatch(r"([\w.-]+)>=([\w.]+)", req).groups()
    pins[name] = floor
print("\n".join(f"{name}=={floor}" for name, floor in pins.items()))
