"""Measure the timings the README and the documentation quote and write them in, none typed in.

Run: python benchmarks/readme_timings.py [--dry-run | --from-json | --missing]

Runs ``benchmarks/speed.py``'s workers (each its own process) for the README's speed table (every
preset and LaPy's map on the meshes in :data:`ROWS`) and its accuracy table (the paper's map, the
default and LaPy's on :data:`ACCURACY_ROWS`) and times the whole ``conformap demo -o`` and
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
#: The pages whose ``timings`` blocks this writes: the README and the documentation's.
PAGES = [README, *sorted((HERE.parent / "docs").glob("*.md"))]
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
#: The accuracy table's rows (shared meshes) and columns: the paper's map, the default, LaPy's.
ACCURACY_ROWS = ["bumpy_cube", "david_choi", "spot", "vaselion_choi", "screwdriver", "brain_rh_white_pycortex_S1",
                 "decimated_max", "cheburashka", "homer", "cube"]  # fmt: skip
ACCURACY_METHODS = ["paper", "balanced", "peer"]
#: Whole ``conformap map rh.white -o rh.sphere`` runs on the 151k brain, by the name of their README block.
FREESURFER = {"freesurfer": "cli-freesurfer", "freesurfer_fast": "cli-freesurfer-fast"}
BRAIN = "brain_rh_white_pycortex_S1"
#: The ``amg`` block: presets without CHOLMOD (speed.py's ``PRESET:superlu`` and ``PRESET:amg``) on one mesh.
AMG_MESH, AMG_PRESETS = "bumpy:8", ["balanced", "fast"]
#: ``best`` is left out above this many vertices (it takes minutes there).
BEST_MAX = 200_000
#: The whole commands timed, by the name of their README block.
COMMANDS = {
    "demo": ["demo", "-o", "{tmp}", "-q"],
    "gallery": ["gallery", "-o", "{tmp}", "-q"],
}
_BLOCK = re.compile(r"<!-- timings:(\w+) -->(.*?)<!-- /timings:\1 -->", re.S)


def _runs() -> list[tuple[str, str]]:
    """Every (mesh, method) the README's blocks show, in order, each once."""
    speed = [(spec, m) for spec, _ in ROWS for m in METHODS]
    accuracy = [(spec, m) for spec in ACCURACY_ROWS for m in ACCURACY_METHODS]
    amg = [(AMG_MESH, f"{p}:{s}") for p in AMG_PRESETS for s in ("superlu", "amg")]
    return list(dict.fromkeys(speed + accuracy + [(BRAIN, m) for m in FREESURFER.values()] + amg))


def measure(old: dict | None = None) -> dict:
    """Run what the blocks show; with ``old`` (figures recorded before) only what it lacks."""
    sys.path.insert(0, str(HERE))
    import speed

    have = {(r["mesh"], r["method"]): r for r in (old or {}).get("rows", [])}
    sizes = {r["mesh"]: r["vertices"] for r in have.values() if "vertices" in r}
    rows = []
    for spec, method in _runs():
        if (spec, method) in have:
            rows.append(have[(spec, method)])
            continue
        if method == "best" and sizes.get(spec, 0) > BEST_MAX:
            continue
        r = speed.run(spec, method, timeout=1800.0)
        sizes[spec] = r.get("vertices", sizes.get(spec, 0))
        rows.append({"mesh": spec, "method": method, **r})
        print(spec, method, {k: r.get(k) for k in ("vertices", "seconds", "angle_mean", "angle_max")}, flush=True)
    commands = dict((old or {}).get("commands", {}))
    for key, argv in COMMANDS.items():
        if key in commands:
            continue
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


def _figures(r: dict) -> str:
    mean, worst = r["angle_mean"], r["angle_max"]
    text = f"{mean:.3f} / {worst:.2f}" if mean < 0.1 else f"{mean:.2f} / {worst:.1f}"
    if r["flipped"]:
        text += f", {int(r['flipped'])} flipped"
    if round(r["degree"]) != 1:
        text += f", degree {int(round(r['degree'])) + 0}"
    return text


def _cell(r: dict | None, seconds: bool = True) -> str:
    if r is None:
        return ""
    if "error" in r:
        return r["error"]
    return f"{_figures(r)}, {_seconds(r['seconds'])}" if seconds else _figures(r)


def _size(by: dict) -> str:
    n = next((r["vertices"] for r in by.values() if "vertices" in r), None)
    return f" ({n / 1000:.0f}k)" if n and n >= 1000 else (f" ({n})" if n else "")


def blocks(figures: dict) -> dict[str, str]:
    """The README's blocks (their text between the markers) rendered from ``figures``."""
    rows = figures["rows"]
    stamp = (f"\n(mean / max corner error in degrees{{}}; measured {figures['date']} on {figures['machine']} by "
             "`python benchmarks/readme_timings.py`)\n")  # fmt: skip
    lines = ["", "", "| mesh | fast | balanced | best | LaPy (relaxed) |", "|---|---|---|---|---|"]
    for spec, name in ROWS:
        by = {r["method"]: r for r in rows if r["mesh"] == spec}
        lines.append(f"| {name}{_size(by)} | " + " | ".join(_cell(by.get(m)) for m in METHODS) + " |")
    out = {"speed": "\n".join(lines) + "\n" + stamp.format(", seconds of the map call")}
    lines = ["", "", "| mesh | paper | conformap | LaPy (relaxed) |", "|---|---|---|---|"]
    for spec in ACCURACY_ROWS:
        by = {r["method"]: r for r in rows if r["mesh"] == spec}
        lines.append(f"| {spec}{_size(by)} | " + " | ".join(_cell(by.get(m), False) for m in ACCURACY_METHODS) + " |")
    out["accuracy"] = "\n".join(lines) + "\n" + stamp.format("")
    for key, seconds in figures["commands"].items():
        out[key] = _seconds(seconds)
    amg = {r["method"]: r for r in rows if r["mesh"] == AMG_MESH and ":" in r["method"] and "seconds" in r}
    if len(amg) == 2 * len(AMG_PRESETS):
        first, *rest = AMG_PRESETS
        a, b = amg[f"{first}:superlu"], amg[f"{first}:amg"]
        text = (f"a {a['vertices'] / 1000:.0f}k-vertex sphere's {first} map {_seconds(a['seconds'])} -> "
                f"{_seconds(b['seconds'])} and {a['peak_mb'] / 1024:.1f} -> {b['peak_mb'] / 1024:.1f} GB")  # fmt: skip
        for p in rest:
            slow, quick = amg[f"{p}:superlu"]["seconds"], amg[f"{p}:amg"]["seconds"]
            text += f", its {p} map {_seconds(slow)} -> {_seconds(quick)}"
        out["amg"] = text
    for key, method in FREESURFER.items():
        r = next((r for r in rows if r["mesh"] == BRAIN and r["method"] == method and "seconds" in r), None)
        if r is not None:
            out[key] = _seconds(r["seconds"])
    return out


def rewrite(text: str, new: dict[str, str]) -> str:
    """``text`` with each ``timings`` block replaced by ``new``'s; a block ``new`` lacks is kept."""
    return _BLOCK.sub(lambda m: f"<!-- timings:{m[1]} -->{new.get(m[1], m[2])}<!-- /timings:{m[1]} -->", text)


def page_blocks(text: str) -> dict[str, str]:
    """The ``timings`` blocks of ``text``, by name."""
    return {m[1]: m[2] for m in _BLOCK.finditer(text)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dry-run", action="store_true", help="print the blocks; write nothing")
    ap.add_argument("--missing", action="store_true", help=f"measure only what {FIGURES.name} lacks")
    ap.add_argument(
        "--from-json", action="store_true", help=f"rewrite the README from {FIGURES.name}, measuring nothing"
    )
    args = ap.parse_args(argv)
    old = json.loads(FIGURES.read_text()) if (args.from_json or args.missing) and FIGURES.exists() else None
    figures = old if args.from_json else measure(old if args.missing else None)
    new = blocks(figures)
    if args.dry_run:
        for key, text in new.items():
            print(f"--- {key}\n{text}")
        return
    if not args.from_json:
        FIGURES.write_text(json.dumps(figures, indent=1) + "\n")
    for page in PAGES:
        page.write_text(rewrite(page.read_text(), new))
    print(("" if args.from_json else f"wrote {FIGURES}; ") + f"rewrote the pages' blocks: {', '.join(new)}")


if __name__ == "__main__":
    main()
