"""Accuracy of conformap's sphere maps, side by side with LaPy's Choi-Lam-Lui map (issue 3).

Run: python benchmarks/accuracy.py [MESH ...] [--no-lapy]

One table, mesh x method:

* ``paper``: the paper's map alone (conformap ``method="paper"``);
* ``conformap``: the default (paper map, flip repair, angle refinement on the sphere);
* ``conformap+area``: the default with ``normalize="area"``;
* ``lapy``: LaPy 1.7 ``spherical_conformal_map`` as installed;
* ``lapy-relaxed``: the same with its absolute 1e-8 zero-area check
  (``_ensure_nonzero_array``) reduced to exact zeros, as Choi's MATLAB original behaves;
* ``...+area``: each LaPy map followed by LaPy's ``mobius_area_correction_spherical``;
* ``lapy-relaxed+ours-area``: the relaxed LaPy map followed by conformap's area
  normalisation, so the two Moebius searches are compared on the same input.

Columns: degree, flipped triangles, corner-angle error mean / p99 / max (degrees),
mean |log area ratio|, seconds (wall, incl. validation). A LaPy run that raises shows
the exception. The last lines compare conformap with lapy-relaxed per the issue's
targets (mean <= 0.7x, max <= its max, log-area with area normalisation <= its +area)
and give the seconds of the area step alone (conformap's Moebius search against
LaPy's mobius_area_correction_spherical).
Nothing here is asserted; LaPy is a benchmark-only extra (``pip install lapy``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import conformap
from conformap.maps.steps import StepKind
from conformap.mesh.distortion import distortion_summary

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"


STEP_SECONDS: dict[str, float] = {}  # seconds of the area step alone, per method label


def _ours(V, F, label, **kw):
    m = conformap.SphereMapper(V, F).map(**kw)
    if kw.get("normalize") == "area":
        # the map's own area step: conformap.maps.mobius_search.area_normalization, the function timed below
        STEP_SECONDS[label] = next(s.seconds for s in m.steps if s.kind is StepKind.AREA_NORMALISATION)
    return m.S


def _lapy_then_ours(V, F):
    """LaPy's relaxed map, then conformap's area normalisation: the two area steps on the same input."""
    from conformap.maps.mobius import mobius_apply_sphere
    from conformap.maps.mobius_search import area_normalization
    from conformap.mesh.geometry import face_areas

    S = _lapy(V, F, True, False)
    t = time.perf_counter()
    M, _, _ = area_normalization(S, F, face_areas(V, F))
    STEP_SECONDS["lapy-relaxed+ours-area"] = time.perf_counter() - t
    return mobius_apply_sphere(M, S)


def _lapy(V, F, relaxed: bool, area: bool):
    import lapy
    import lapy.conformal as lc

    original = lc._ensure_nonzero_array
    if relaxed:

        def exact_zero_only(values, name):
            if np.any(np.asarray(values) == 0):
                raise ValueError(f"{name} contains exact zeros")

        lc._ensure_nonzero_array = exact_zero_only
    try:
        mesh = lapy.TriaMesh(V, F)
        S = lc.spherical_conformal_map(mesh)
        if area:
            t = time.perf_counter()
            S, _ = lc.mobius_area_correction_spherical(mesh, S)
            STEP_SECONDS["lapy-relaxed+area" if relaxed else "lapy+area"] = time.perf_counter() - t
        return S
    finally:
        lc._ensure_nonzero_array = original


def _row(mesh, method, V, F, run):
    t = time.perf_counter()
    try:
        S = run()
    except Exception as exc:  # LaPy raises on many real meshes: say so in the table
        print(f"{mesh:28s} {method:20s} {type(exc).__name__}: {str(exc)[:60]}", flush=True)
        return None
    sec = time.perf_counter() - t
    d = distortion_summary(V, S, F)
    print(
        f"{mesh:28s} {method:20s} {d['degree']:6.2f} {d['flipped']:6d} {d['angle_mean']:7.3f} "
        f"{d['angle_p99']:7.2f} {d['angle_max']:7.2f} {d['log_area_mean_abs']:8.3f} {sec:8.2f}",
        flush=True,
    )
    return d


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", help="OBJ files (default: every valid mesh in ../shared/meshes)")
    ap.add_argument("--no-lapy", action="store_true")
    args = ap.parse_args(argv)
    paths = [Path(p) for p in args.meshes] or sorted(SHARED.glob("*.obj"))
    have_lapy = False
    if not args.no_lapy:
        try:
            import lapy  # noqa: F401

            have_lapy = True
        except ImportError:
            print("LaPy not installed: pip install lapy (benchmark only)")
    print(
        f"{'mesh':28s} {'method':20s} {'degree':>6s} {'flips':>6s} {'mean':>7s} {'p99':>7s} {'max':>7s} "
        f"{'logarea':>8s} {'seconds':>8s}"
    )
    verdicts = []
    for path in paths:
        mf = conformap.read_mesh(path)
        V, F = mf.V, mf.F
        name = path.stem
        res = {}
        ours_kw = (("paper", {"method": "paper"}), ("conformap", {}), ("conformap+area", {"normalize": "area"}))
        for method, kw in ours_kw:
            res[method] = _row(name, method, V, F, lambda kw=kw, V=V, F=F, m=method: _ours(V, F, m, **kw))
        if have_lapy:
            for relaxed in (False, True):
                for area in (False, True):
                    label = ("lapy-relaxed" if relaxed else "lapy") + ("+area" if area else "")
                    res[label] = _row(name, label, V, F, lambda r=relaxed, a=area, V=V, F=F: _lapy(V, F, r, a))
            label = "lapy-relaxed+ours-area"
            res[label] = _row(name, label, V, F, lambda V=V, F=F: _lapy_then_ours(V, F))
        ours, peer = res["conformap"], res.get("lapy-relaxed")
        if ours and peer:
            ok_mean = ours["angle_mean"] <= 0.7 * peer["angle_mean"]
            ok_max = ours["angle_max"] <= peer["angle_max"]
            pa, oa = res.get("lapy-relaxed+area"), res["conformap+area"]
            ok_area = pa is None or oa["log_area_mean_abs"] <= pa["log_area_mean_abs"]
            verdicts.append(
                f"{name:28s} mean ratio {ours['angle_mean'] / peer['angle_mean']:5.2f} ({'ok' if ok_mean else 'MISS'})"
                f"  max {ours['angle_max']:6.2f} vs {peer['angle_max']:6.2f} ({'ok' if ok_max else 'MISS'})"
                f"  log-area+area {oa['log_area_mean_abs']:.3f} vs "
                f"{'-' if pa is None else format(pa['log_area_mean_abs'], '.3f')} ({'ok' if ok_area else 'MISS'})"
                f"  flips {ours['flipped']}/{oa['flipped']}"
                f"  area step {STEP_SECONDS.get('conformap+area', float('nan')):.2f} s vs "
                f"{STEP_SECONDS.get('lapy-relaxed+area', float('nan')):.2f} s"
            )
            same = res.get("lapy-relaxed+ours-area")
            if same and pa:
                verdicts.append(
                    f"{'':28s} same input (LaPy's map): conformap's area step {same['log_area_mean_abs']:.4f} "
                    f"in {STEP_SECONDS.get('lapy-relaxed+ours-area', float('nan')):.2f} s, LaPy's "
                    f"{pa['log_area_mean_abs']:.4f} in {STEP_SECONDS.get('lapy-relaxed+area', float('nan')):.2f} s"
                )
        STEP_SECONDS.clear()
    if verdicts:
        print("\nconformap against lapy-relaxed (targets: mean <= 0.7x, max <= peer's max, log-area <= peer+area)")
        print("\n".join(verdicts))


if __name__ == "__main__":
    main()
