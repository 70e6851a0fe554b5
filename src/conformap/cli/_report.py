"""Shared pieces of the subcommands: progress lines and the map report."""

from __future__ import annotations

import json
import sys
import time
from typing import Any

from ..sphere import SphereMap


class Progress:
    """Stage lines on stderr (``[  0.12s] solving``) when enabled."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.t0 = time.perf_counter()

    def __call__(self, msg: str) -> None:
        if self.enabled:
            print(f"[{time.perf_counter() - self.t0:7.2f}s] {msg}", file=sys.stderr, flush=True)


def map_report(m: SphereMap, notes: list[str] | None = None) -> dict[str, Any]:
    """Everything ``conformap map`` reports, as JSON-ready values."""
    d = m.to_dict()
    d["distortion"] = m.distortion()
    d["notes"] = list(notes or [])
    if d["distortion"]["flipped"]:
        d["notes"].append(
            f"{d['distortion']['flipped']} triangles are flipped or collapsed (signed spherical area <= 0): "
            "the paper's method folds triangles where cotangent weights are negative or protrusions crowd; "
            "the default --method conformal repairs them"
        )
    if m.inward:
        d["notes"].append("input faces point inward: each face was reversed for the map; output keeps your faces")
    return d


def print_map_report(rep: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(rep, indent=2))
        return
    dist, solver = rep["distortion"], rep["solver"]
    its = "" if solver["method"] == "direct" else f", {'+'.join(map(str, solver['iterations']))} iterations"
    quality = (rep.get("options") or {}).get("quality")
    quality = f", quality {quality}" if quality else ""
    lines = [
        f"vertices:          {rep['vertices']}",
        f"faces:             {rep['faces']}",
        f"orientation:       {rep['orientation']}",
        f"method:            {rep['method']}{quality}, normalize {rep['normalize']}",
        f"puncture face:     {rep['puncture_face']}",
        *(
            [
                f"poles:             north {rep['poles']['north']}, south {rep['poles']['south']}, "
                f"meridian {rep['poles']['meridian']}"
            ]
            if rep["poles"]
            else []
        ),
        f"solver:            {solver['method']}{its}, relative residual {max(solver['relative_residuals']):.1e}",
        f"solve time:        {solver['factor_seconds'] + solver['solve_seconds']:.3f} s "
        f"(total {rep['timings']['total']:.3f} s)",
        f"stage times:       {stage_times(rep)}",
        f"degree:            {dist['degree']:+.6f}",
        f"flipped triangles: {dist['flipped']}",
        f"angle distortion:  mean {dist['angle_mean']:.2f}, p99 {dist['angle_p99']:.2f}, "
        f"max {dist['angle_max']:.2f} degrees",
        f"area distortion:   mean |log area ratio| {dist['log_area_mean_abs']:.3f}, p99 {dist['log_area_p99_abs']:.3f}",
    ]
    if "texture" in rep:
        lines += [
            f"texture:           {rep['texture']}",
            f"texture vertices:  {rep['output_vertices']} "
            f"({rep['output_vertices'] - rep['vertices']} seam/pole copies; "
            f"{rep['seam_faces']} seam, {rep['pole_faces']} pole triangles, {rep['pole_inside']} with a pole inside; "
            f"max u-span {rep['max_u_span']:.3f})",
        ]
    written = rep.get("output")
    lines += [f"wrote:             {f}" for f in ([written] if isinstance(written, str) else written or [])]
    lines += [f"step:              {st['line']}" for st in rep["steps"] if st["line"] is not None]
    lines += [f"note:              {n}" for n in rep["notes"]]
    print("\n".join(lines))


def stage_times(rep: dict[str, Any]) -> str:
    """The seconds of every stage, in order: the mapper's set-up, then each step of the map."""
    setup = [(k, rep["timings"][k]) for k in ("validate", "laplacian", "factor") if k in rep["timings"]]
    steps = [(s["name"], s["seconds"]) for s in rep["steps"] if s["name"] != "warning"]
    return ", ".join(f"{name} {sec:.2f}" for name, sec in setup + steps) + " s"
