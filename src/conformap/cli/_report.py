"""Shared pieces of the subcommands: progress lines and the map report."""

from __future__ import annotations

import argparse
import resource
import sys
import time
from typing import Any

from conformap.cli._steps import step_lines
from conformap.io.files import json_text

#: Seconds of the kernels' build (or load) from which the stage times show it as a stage of its own.
KERNELS_SHOWN = 0.05
#: Seconds since the last progress line before a refinement step gets a line of its own.
STEP_LINE_SECONDS = 1.0


class Progress:
    """Stage lines on stderr (``[  0.12s] solve``) when enabled, and with ``profile`` a table of every stage.

    Call it with a stage's name when the stage starts (the map's stages call it through
    ``progress=``); the stage ends when the next one starts or at :meth:`finish`. With
    ``profile`` each stage's seconds, the process's peak resident memory at its end and how much
    the stage raised it are recorded and printed by :meth:`finish` (the resident peak, which costs
    nothing, rather than tracemalloc, which slows Python-heavy stages several times).
    """

    def __init__(self, enabled: bool, profile: bool = False):
        self.enabled, self.profile = enabled, profile
        self.t0 = time.perf_counter()
        self.rows: list[tuple[str, float, float, float]] = []
        self._current: tuple[str, float] | None = None
        self._said = self.t0  # (when the last line was printed)
        self._rss = _peak_rss_mb()

    @classmethod
    def from_args(cls, args: Any) -> Progress:
        """From ``-v``, ``-q`` and ``--profile`` (see :func:`add_progress_args`); on by default on a terminal."""
        quiet = getattr(args, "quiet", False)
        return cls(
            not quiet and (getattr(args, "verbose", False) or sys.stderr.isatty()), getattr(args, "profile", False)
        )

    def __call__(self, msg: str) -> None:
        self._close()
        self._current = (msg, time.perf_counter())
        self._said = self._current[1]
        if self.enabled:
            print(f"[{time.perf_counter() - self.t0:7.2f}s] {msg}", file=sys.stderr, flush=True)

    def step(self, done: int) -> None:
        """A refinement pass has taken ``done`` steps: a line (``[ 40.12s] refine: 6 steps``) where
        :data:`STEP_LINE_SECONDS` have passed since the last line, so that a long pass (a 1M-vertex
        mesh's: 1-2 s a step) shows it moves and a quick one adds nothing. Not a stage of its own."""
        now = time.perf_counter()
        if not self.enabled or self._current is None or now - self._said < STEP_LINE_SECONDS:
            return
        self._said = now
        print(f"[{now - self.t0:7.2f}s] {self._current[0]}: {done} steps", file=sys.stderr, flush=True)

    def _close(self) -> None:
        if self._current is None:
            return
        name, start = self._current
        self._current = None
        if self.profile:
            rss = _peak_rss_mb()
            self.rows.append((name, time.perf_counter() - start, rss - self._rss, rss))
            self._rss = rss

    def finish(self) -> None:
        """End the last stage; with ``profile``, print the table on stderr."""
        self._close()
        if not self.profile:
            return
        width = max([len(r[0]) for r in self.rows] + [5])
        lines = [f"{'stage':{width}s} {'seconds':>8s} {'peak +MB':>10s} {'peak RSS MB':>12s}"]
        lines += [f"{n:{width}s} {t:8.3f} {a:10.1f} {r:12.0f}" for n, t, a, r in self.rows]
        lines.append(f"{'total':{width}s} {sum(r[1] for r in self.rows):8.3f}")
        print("profile:\n" + "\n".join("  " + line for line in lines), file=sys.stderr, flush=True)


def _peak_rss_mb() -> float:
    """The process's peak resident memory so far, MB (``ru_maxrss`` is in kB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def add_progress_args(p: argparse.ArgumentParser) -> None:
    """``-v``, ``-q`` and ``--profile``, the same for every command that maps."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("-v", "--verbose", action="store_true", help="print progress on stderr (default on a terminal)")
    g.add_argument("-q", "--quiet", action="store_true", help="print errors and warnings only: no progress, no report")
    p.add_argument(
        "--profile", action="store_true", help="print each stage's seconds and peak memory on stderr at the end"
    )


#: What each figure of a map's report measures and what good looks like: ``--help`` of every command
#: that maps and the README's "Reading the report" print these same words (a test holds them equal).
GLOSSES = {
    "degree": "how many times the map wraps the target, counting orientation: +1 keeps it (-1 is a mirror "
    "image); for a disk or plane map, the boundary's winding number. Good: +1.000000",
    "flipped triangles": "triangles whose image is folded over (signed area <= 0), with their share of the "
    "area. Good: 0, a map that is one-to-one",
    "sphere covered": "the share of the sphere the image covers. Good: 100%",
    "angle distortion": "|corner angle on the image - corner angle on the surface| in degrees, over every "
    "triangle corner: mean, 99th percentile, max. Good: a mean of a few tenths of a degree on a fine, smooth "
    "mesh, a few degrees on a coarse one; the max sits at slivers",
    "area distortion": "|log (a triangle's share of the image's area / its share of the surface's)|: 0 keeps "
    "every share. A conformal map must trade area for angles: 0.1-0.5 is usual for blob-like shapes, several "
    "units where long protrusions (limbs, ears) shrink; --balance evens the areas at a cost in angles",
    "length distortion": "|an edge's length on the image / on the surface - 1|, the image scaled to the "
    "surface's total area, averaged over the triangles' edges (FreeSurfer's distance error in spirit). 0 keeps "
    "every length; no map to the sphere keeps them all, and a conformal map's error grows with its area "
    "distortion: about 0.3 on a brain hemisphere, 0.4-0.6 for the bunny and spot",
    "texture vertices": "(texture, render) the textured mesh's vertices: the input's, then a copy wherever a "
    "vertex needs a second (u, v), along the date-line seam and at the poles (the index map names each copy's "
    "vertex); seam and pole triangles are those that needed copies, 'with a pole inside' those no "
    "latitude/longitude image can draw (they show one column of it); max u-span: the widest a triangle spans in "
    "u after the split. Good: copies a few percent of the vertices, 0 with a pole inside, a u-span far below 0.5",
}


def glossary() -> str:
    """The figures' glosses as ``--help`` shows them."""
    import textwrap

    items = [
        textwrap.fill(f"{name}: {text}", 100, initial_indent="  ", subsequent_indent="    ")
        for name, text in GLOSSES.items()
    ]
    return "the report's figures:\n" + "\n".join(items)


def print_map_reports(reports: list[dict[str, Any]], as_json: bool, quiet: bool = False) -> None:
    """Several pieces' reports: a JSON list, or each report under its piece's label (``quiet``: their
    warnings alone, on stderr)."""
    if as_json:
        print(json_text(reports))
        return
    if quiet:
        for rep in reports:
            _print_warnings(rep)
        return
    for i, rep in enumerate(reports):
        print(("\n" if i else "") + f"piece:             {rep['piece']['label']}")
        print_map_report(rep, False)


def _tail(rep: dict[str, Any]) -> list[str]:
    """The report's last lines, the same for every target: what was written, the steps, the notes."""
    lines = [
        f"overlay {name + ':':11s}{o['path']} (mean {o['mean']:.4g}, mean |value| {o['mean_abs']:.4g})"
        for name, o in (rep.get("distortion_overlays") or {}).items()
    ]
    written = rep.get("output")
    lines += [f"wrote:             {f}" for f in ([written] if isinstance(written, str) else written or [])]
    lines += [f"step:              {line}" for line in step_lines(rep["steps"])]
    lines += [f"warning:           {w}" for w in rep.get("warnings", [])]
    lines += [f"note:              {n}" for n in rep["notes"]]
    return lines


def _texture_lines(rep: dict[str, Any]) -> list[str]:
    if "texture" not in rep:
        if "up" in rep:  # (flatten: no texture, the flat map's north)
            return [f"up axis:           {rep['up']} ({rep['up_reason']}; the flat map's north)"]
        return []
    up = []
    if "up" in rep:
        up = [f"up axis:           {rep['up']} ({rep['up_reason']}; the default pole is the highest vertex along it)"]
    return up + _texture_lines_only(rep) + _bake_lines(rep)


def _bake_lines(rep: dict[str, Any]) -> list[str]:
    if "bake" not in rep:
        return []
    b = rep["bake"]
    said = []
    for name, layer in b["layers"].items():
        if "min" in layer:
            said.append(f"{name} {layer['min']:.4g} to {layer['max']:.4g} (16-bit in {layer['data']})")
        else:
            said.append(f"{name} ({layer['as']})")
    return [
        f"baked:             {b['size'][0]}x{b['size'][1]} texels, {100 * b['covered']:.1f}% covered, margin "
        f"{b['margin']}, {b['seconds']:.2f} s: {'; '.join(said)}"
    ]


def _texture_lines_only(rep: dict[str, Any]) -> list[str]:
    if rep.get("target") in ("disk", "plane"):
        return [f"texture:           {rep['texture']} (coordinates straight from the {rep['target']} map, no seam)"]
    copies = rep["output_vertices"] - rep["vertices"]
    if rep.get("layout") == "octahedral":
        return [
            f"texture:           {rep['texture']} (octahedral layout)",
            f"texture vertices:  {rep['output_vertices']} ({copies} seam copies; {rep['seam_faces']} seam "
            f"triangles, {rep['pole_inside']} around the layout's four singular points)",
        ]
    return [
        f"texture:           {rep['texture']}",
        f"texture vertices:  {rep['output_vertices']} "
        f"({copies} seam/pole copies; "
        f"{rep['seam_faces']} seam, {rep['pole_faces']} pole triangles, {rep['pole_inside']} with a pole inside; "
        f"max u-span {rep['max_u_span']:.3f})",
    ]


def _distortion_lines(dist: dict[str, Any]) -> list[str]:
    return [
        f"angle distortion:  mean {dist['angle_mean']:.2f}, p99 {dist['angle_p99']:.2f}, "
        f"max {dist['angle_max']:.2f} degrees",
        f"area distortion:   mean |log area ratio| {dist['log_area_mean_abs']:.3f}, p99 {dist['log_area_p99_abs']:.3f}",
        f"length distortion: mean relative edge length error {dist['length_error']:.3f} (at equal total area)",
    ]


def print_disk_report(rep: dict[str, Any]) -> None:
    """The text report of a disk or plane map."""
    dist = rep["distortion"]
    where = "the unit disk" if rep["target"] == "disk" else "the plane (free boundary)"
    boundary = f", boundary {rep['boundary']}" if rep["target"] == "disk" else ""
    radius = f", max |radius - 1| on the boundary {dist['max_radius_error']:.1e}" if "max_radius_error" in dist else ""
    lines = [
        f"vertices:          {rep['vertices']}",
        f"faces:             {rep['faces']}",
        f"target:            {where}{boundary} ({rep['boundary_vertices']} boundary vertices)",
        f"quality:           {rep['quality']}",
        f"stage times:       {stage_times(rep)}",
        f"degree:            {dist['degree']:+.6f} (the boundary's winding number)",
        f"flipped triangles: {dist['flipped']} ({100 * dist['flipped_area']:.3f}% of the image's area){radius}",
        *_distortion_lines(dist),
        *_texture_lines(rep),
    ]
    print("\n".join(lines + _tail(rep)))


def _print_warnings(rep: dict[str, Any]) -> None:
    for w in rep.get("warnings", []):
        print(f"warning: {w}", file=sys.stderr)


def print_map_report(rep: dict[str, Any], as_json: bool, quiet: bool = False) -> None:
    """A map's report on stdout, or JSON; ``quiet`` (``-q``, as in pip and git): its warnings alone, on stderr."""
    if as_json:
        print(json_text(rep))
        return
    if quiet:
        _print_warnings(rep)
        return
    if rep.get("target") in ("disk", "plane"):
        print_disk_report(rep)
        return
    dist, solver = rep["distortion"], rep["solver"]
    its = "" if solver["method"] == "direct" else f", {'+'.join(map(str, solver['iterations']))} iterations"
    its = f" ({solver['backend']}){its}" if solver.get("backend") else its
    quality = (rep.get("options") or {}).get("quality")
    quality = f", quality {quality}" if quality else ""
    balance = (rep.get("options") or {}).get("balance")
    quality += f", balance {balance:g}" if balance else ""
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
        f"flipped triangles: {dist['flipped']} ({100 * dist['flipped_area']:.3f}% of the sphere's area); "
        f"sphere covered {100 * dist['sphere_covered']:.2f}%",
        *_distortion_lines(dist),
    ]
    lines += _texture_lines(rep)
    print("\n".join(lines + _tail(rep)))


def stage_times(rep: dict[str, Any]) -> str:
    """The seconds of every stage, in order: the mapper's set-up, then each step of the map."""
    setup = [(k, rep["timings"][k]) for k in ("validate", "laplacian", "factor") if k in rep["timings"]]
    if rep["timings"].get("kernels", 0.0) >= KERNELS_SHOWN:  # (the first map on a machine builds them)
        setup.insert(0, ("compile kernels", rep["timings"]["kernels"]))
    steps = [(s["name"], s["seconds"]) for s in rep["steps"]]
    return ", ".join(f"{name} {sec:.2f}" for name, sec in setup + steps) + " s"
