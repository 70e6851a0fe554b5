"""Measure the timings the README quotes and write them into it, so that no figure there is typed in.

Run: python benchmarks/readme_timings.py [--dry-run | --from-json]

Runs ``benchmarks/speed.py``'s workers (each its own process) for the README's speed table (every
preset and LaPy's map on the meshes in :data:`ROWS`) and times the whole ``conformap demo -o`` and
``conformap gallery -o`` commands. Writes the raw figures, the date and the machine to
``benchmarks/readme_timings.json`` and rewrites each README block between ``<!-- timings:NAME -->``
and ``<!-- /timings:NAME -->`` from them (``--dry-run``: prints the blocks instead). The tests
render the blocks from the JSON file again and hold the README to them. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

HERE = Path(__file__).resolve().parent
README = HERE.parent / "README.md"
FIGURES = HERE / "readme_timings.json"
#: The speed table's rows: (speed.py's name of the mesh, the name the README shows).
ROWS = [
    ("spot", "spot"),
    ("david_choi", "david_choi"),
    ("vaselion_choi", "vaselion_choi"),
    ("armadillo", "armadillo"),
    ("brain_rh_white_pycortex_S1", "brain_rh_white_pycortex_S1"),
    ("bumpy:7", "bumpy sphere, generated"),
    ("bumpy:8", "bumpy sphere, generated"),
]
METHODS = ["fast", "balanced", "best", "peer"]
#: ``best`` is left out above this many vertices (it takes minutes there).
BEST_MAX = 200_000
#: The whole commands timed, by the name of their README block.
COMMANDS = {
    "demo": ["demo", "-o", "{tmp}", "-q"],
    "gallery": ["gallery", "-o", "{tmp}", "-q"],
}
_BLOCK = re.compile(r"<!-- timings:(\w+) -->(.*?)<!-- /timings:\1 -->", re.S)


def measure() -> dict:
    sys.path.insert(0, str(HERE))
    import speed

    rows = []
    for spec, name in ROWS:
        size = 0
        for method in METHODS:
            if method == "best" and size > BEST_MAX:
                continue
            r = speed.run(spec, method, timeout=1800.0)
            size = r.get("vertices", size)
            rows.append({"mesh": spec, "name": name, "method": method, **r})
            print(spec, method, {k: r.get(k) for k in ("vertices", "seconds", "angle_mean", "angle_max")}, flush=True)
    commands = {}
    for key, argv in COMMANDS.items():
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            args = [a.format(tmp=tmp) for a in argv]
            subprocess.run([sys.executable, "-m", "conformap", *args], check=True, capture_output=True)
            commands[key] = time.perf_counter() - t
        print(key, round(commands[key], 1), flush=True)
    machine = f"{os.cpu_count()} cores, {platform.machine()}, Python {platform.python_version()}"
    return {"date": date.today().isoformat(), "machine": machine, "rows": rows, "commands": commands}


def _seconds(s: float) -> str:
    return f"{s:.2f} s" if s < 1 else (f"{s:.1f} s" if s < 20 else f"{s:.0f} s")


def _cell(r: dict | None) -> str:
    if r is None:
        return ""
    if "error" in r:
        return r["error"]
    mean, worst = r["angle_mean"], r["angle_max"]
    figures = f"{mean:.3f} / {worst:.2f}" if mean < 0.1 else f"{mean:.2f} / {worst:.1f}"
    flips = f", {int(r['flipped'])} flipped" if r["flipped"] else ""
    return f"{figures}{flips}, {_seconds(r['seconds'])}"


def blocks(figures: dict) -> dict[str, str]:
    """The README's blocks (their text between the markers) rendered from ``figures``."""
    rows = figures["rows"]
    head = [
        "",
        "",
        "| mesh | fast | balanced | best | LaPy (relaxed) |",
        "|---|---|---|---|---|",
    ]
    lines = []
    for spec, name in ROWS:
        by = {r["method"]: r for r in rows if r["mesh"] == spec}
        n = next((r["vertices"] for r in by.values() if "vertices" in r), None)
        size = f" ({n / 1000:.0f}k)" if n else ""
        lines.append(f"| {name}{size} | " + " | ".join(_cell(by.get(m)) for m in METHODS) + " |")
    stamp = (f"\n(mean / max corner error in degrees, seconds of the map call; measured {figures['date']} on "
             f"{figures['machine']} by `python benchmarks/readme_timings.py`)\n")  # fmt: skip
    out = {"speed": "\n".join(head + lines) + "\n" + stamp}
    for key, seconds in figures["commands"].items():
        out[key] = _seconds(seconds)
    return out


def rewrite(text: str, new: dict[str, str]) -> str:
    """``text`` with each ``timings`` block replaced by ``new``'s; a block ``new`` lacks is kept."""
    return _BLOCK.sub(lambda m: f"<!-- timings:{m[1]} -->{new.get(m[1], m[2])}<!-- /timings:{m[1]} -->", text)


def readme_blocks(text: str) -> dict[str, str]:
    """The ``timings`` blocks of ``text``, by name."""
    return {m[1]: m[2] for m in _BLOCK.finditer(text)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dry-run", action="store_true", help="print the blocks; write nothing")
    ap.add_argument(
        "--from-json", action="store_true", help=f"rewrite the README from {FIGURES.name}, measuring nothing"
    )
    args = ap.parse_args(argv)
    figures = json.loads(FIGURES.read_text()) if args.from_json else measure()
    new = blocks(figures)
    if args.dry_run:
        for key, text in new.items():
            print(f"--- {key}\n{text}")
        return
    if not args.from_json:
        FIGURES.write_text(json.dumps(figures, indent=1) + "\n")
    README.write_text(rewrite(README.read_text(), new))
    print(("" if args.from_json else f"wrote {FIGURES}; ") + f"rewrote the README's blocks: {', '.join(new)}")


if __name__ == "__main__":
    main()
