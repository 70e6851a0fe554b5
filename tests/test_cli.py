import json
import shutil

import numpy as np
import pytest

from _common import DATA
from conformap import SphereMapper, gallery, read_mesh, write_mesh
from conformap.cli import main


@pytest.fixture
def spot(tmp_path):
    p = tmp_path / "spot.obj"
    shutil.copy(DATA / "spot.obj", p)
    return p


@pytest.fixture
def torus(tmp_path):
    return write_mesh(tmp_path / "torus.obj", *gallery.torus())


@pytest.mark.needs("meshio")
def test_map_writes_the_sphere_in_input_order(spot, tmp_path, capsys):
    out = tmp_path / "spot_sphere.ply"
    assert main(["map", str(spot), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    for key in (
        "vertices:          2930",
        "degree:            +1.000000",
        "flipped triangles: 0 (0.000% of the sphere's area); sphere covered 100.00%",
        "orientation: rotated to match each vertex's direction from the centroid, mean angle",
        "angle distortion",
        "area distortion",
        "solve time",
    ):
        assert key in text
    S = read_mesh(out)
    np.testing.assert_array_equal(S.F, read_mesh(spot).F)
    assert np.abs(np.linalg.norm(S.V, axis=1) - 1).max() < 1e-12


def test_map_with_the_multigrid_solver_names_it(spot, capsys):
    pytest.importorskip("pyamg", reason="pyamg (the amg extra) is not installed")
    assert main(["map", str(spot), "--solver", "amg"]) == 0
    out = capsys.readouterr().out
    assert "solver:            amg (pyamg)" in out and "iterations" in out
    assert "flipped triangles: 0 " in out


def test_map_json_report(spot, capsys):
    assert main(["map", str(spot), "--json", "--solver", "cg", "--puncture", "10"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["puncture_face"] == 10 and rep["solver"]["method"] == "cg"
    assert rep["distortion"]["flipped"] == 0 and abs(rep["distortion"]["degree"] - 1) < 1e-9
    assert {"angle_mean", "angle_p99", "angle_max", "log_area_mean_abs"} <= set(rep["distortion"])
    assert rep["distortion"]["sphere_covered"] == 1.0 and rep["distortion"]["flipped_area"] == 0.0


def _strict_json(text):
    def refuse(token):
        raise ValueError(f"not JSON: {token}")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.needs("meshio")
def test_map_json_report_is_strict_json_when_figures_are_infinite(tmp_path, capsys):
    # An STL with one coordinate corrupted to 2e8 (found by the fuzz test) maps as a disk whose
    # image has collapsed triangles: their log area ratio is infinite, which JSON cannot spell.
    p = write_mesh(tmp_path / "m.stl", *gallery.icosphere(1))
    data = bytearray(p.read_bytes())
    data[int(0.09154330116368882 * (len(data) - 1))] = 77
    p.write_bytes(bytes(data))
    assert main(["map", str(p), "-o", str(tmp_path / "o.obj"), "--quality", "fast", "--json"]) == 0
    rep = _strict_json(capsys.readouterr().out)
    assert rep["distortion"]["log_area_mean_abs"] is None and rep["distortion"]["log_area_p99_abs"] is None
    assert rep["distortion"]["angle_mean"] > 0


def test_map_rejects_invalid_mesh_and_writes_nothing(torus, tmp_path, capsys):
    out = tmp_path / "out.obj"
    assert main(["map", str(torus), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "GenusError" in err and "genus 1" in err and "Traceback" not in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["torus.obj"]


def test_failed_map_keeps_an_existing_output(torus, tmp_path):
    out = tmp_path / "out.obj"
    out.write_text("keep me\n")
    assert main(["map", str(torus), "-o", str(out)]) == 2
    assert out.read_text() == "keep me\n"


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["map", "{spot}", "--puncture", "99999"], "out of range"),
        (["map", "{spot}", "-o", "{tmp}/x.xyz"], "unknown mesh format"),
        (["map", "{spot}", "-o", "{spot}"], "refusing to overwrite the input"),
        (["map", "{spot}", "-o", "{tmp}/no/such/dir/x.obj"], "does not exist"),
        (["map", "{tmp}/missing.obj"], "no such file"),
        (["map", "{spot}", "--south", "3"], "OptionError: south and meridian need a north pole"),
        (["map", "{spot}", "--method", "paper", "--refine-iterations", "5"], "OptionError: refine_iterations=5"),
        (["texture", "{spot}", "-o", "{tmp}/x.glb", "--north", "0", "--south", "0"], "three different vertices"),
        (["render", "{spot}", "-o", "{tmp}/x.png", "--north", "99999"], "north vertex 99999 is out of range"),
        (["demo", "--subdivisions", "-1"], "--subdivisions must be an integer from 0 to 8, got -1"),
        (["demo", "--subdivisions", "40"], "--subdivisions must be an integer from 0 to 8, got 40"),
        *[
            (
                ["map", "{spot}", "-o", "{tmp}/x.obj", "--radius", r],
                f"--radius must be a number from 1e-30 to 1e+30, got {r}",
            )
            for r in ("nan", "inf", "0.0", "-1.0", "1e-320")
        ],
        (["render", "{spot}", "-o", "{tmp}/x.png", "--size", "-5", "10"], "--size must be an integer from 16 to 8192"),
        (["render", "{spot}", "-o", "{tmp}/x.png", "--size", "0", "0"], "--size must be an integer from 16 to 8192"),
        (["render", "{spot}", "-o", "{tmp}/x.png", "--size", "100000", "100000"], "from 16 to 8192, got 100000"),
        (["render", "{spot}", "-o", "{tmp}/x.png", "--view", "nan,nan"], "the elevation from -90 to 90"),
        (["gallery", "-o", "{tmp}/g", "--size", "-1", "-1"], "--size must be an integer from 16 to 8192"),
        (["gallery", "-o", "{tmp}/g", "--size", "0", "0"], "--size must be an integer from 16 to 8192"),
        (["flatten", "{spot}", "-o", "{tmp}/f.png", "--size", "0", "0"], "--size must be an integer from 16 to 8192"),
        (["texture", "{spot}", "-o", "{tmp}/x.glb", "--uv-scale", "0"], "--uv-scale must be a number from -1e+06"),
        (
            ["texture", "{spot}", "-o", "{tmp}/x.glb", "--uv-shift", "nan", "0"],
            "--uv-shift: 'nan' is not a finite number",
        ),
        (["map", "{spot}", "--bogus"], "unrecognized arguments: --bogus (see conformap --help)"),
        (["map", "{spot}", "--boundary", "arclength"], "--boundary arclength applies to disk maps"),
        (["map", "{spot}", "--overlay-format", "gifti"], "--overlay-format says how --write-distortion writes"),
    ],
)
def test_user_mistakes_are_one_line_and_exit_2(argv, msg, spot, tmp_path, capsys):
    argv = [a.format(spot=spot, tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1
    assert spot.read_bytes() == (DATA / "spot.obj").read_bytes()


@pytest.mark.needs("meshio")
def test_check_exit_codes(spot, torus, tmp_path, capsys):
    assert main(["check", str(spot)]) == 0
    assert "valid:           yes" in capsys.readouterr().out
    assert main(["check", str(torus)]) == 1
    out = capsys.readouterr().out
    assert "GenusError" in out and "genus:           1" in out
    garbage = tmp_path / "g.ply"
    garbage.write_bytes(b"\x00\x01garbage")
    assert main(["check", str(garbage)]) == 2
    assert "MeshReadError" in capsys.readouterr().err
    quad = tmp_path / "q.obj"
    quad.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    assert main(["check", str(quad)]) == 1
    assert "NotTriangleMeshError" in capsys.readouterr().out


def test_check_json(torus, capsys):
    assert main(["check", str(torus), "--json"]) == 1
    rep = json.loads(capsys.readouterr().out)
    assert rep["valid"] is False and rep["genus"] == 1 and rep["problems"][0]["error"] == "GenusError"


def test_demo_without_output_needs_only_the_core(capsys):
    assert main(["demo", "--subdivisions", "3", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["distortion"]["flipped"] == 0 and rep["method"] == "conformal"


def test_demo_refuses_a_file_as_folder(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("x")
    assert main(["demo", "-o", str(f)]) == 2
    assert "not a folder" in capsys.readouterr().err and f.read_text() == "x"


def test_verbose_progress_goes_to_stderr(spot, capsys):
    assert main(["map", str(spot), "-v", "--json"]) == 0
    cap = capsys.readouterr()
    json.loads(cap.out)  # stdout stays pure JSON
    for stage in ("read", "validate", "factor", "solve", "correction", "refine", "angle normalisation"):
        assert f"] {stage}\n" in cap.err


def test_refinement_steps_get_a_line_a_second_and_no_stage_of_their_own(monkeypatch, capsys):
    # a long pass shows it moves (one line once STEP_LINE_SECONDS have passed, not one a step)
    # and its steps stay inside its stage in the --profile table
    from conformap.cli import _report

    clock = [0.0, 0.0, 0.0, 0.4, 1.3, 1.6, 2.5, 2.6, 3.0]  # (the last one for every later call)
    monkeypatch.setattr(_report.time, "perf_counter", lambda: clock.pop(0) if len(clock) > 1 else clock[0])
    monkeypatch.setattr(_report, "_peak_rss_mb", lambda: 100.0)
    progress = _report.Progress(True, profile=True)  # (t0 0.0)
    progress("refine")  # 0.0 (and its row's start)
    for done in (1, 2, 3, 4, 5):  # at 0.4, 1.3, 1.6, 2.5, 2.6
        progress.step(done)
    progress("write")  # 3.0
    progress.finish()  # 3.0
    err = capsys.readouterr().err.splitlines()
    assert [ln.split("] ", 1)[1] for ln in err if ln.startswith("[")] == ["refine", "refine: 2 steps",
                                                                         "refine: 4 steps", "write"]  # fmt: skip
    rows = [ln.split()[0] for ln in err if ln.startswith("  ")][1:-1]  # (between the header and the total)
    assert rows == ["refine", "write"]


def test_a_map_tells_a_progress_with_a_step_method_each_passs_steps(spot):
    class Recorder:
        def __init__(self):
            self.stages, self.steps = [], []

        def __call__(self, stage):
            self.stages.append(stage)

        def step(self, done):
            self.steps.append((self.stages[-1], done))

    rec = Recorder()
    m = SphereMapper(*_spot_arrays(spot)).map(progress=rec)
    passes = [s for s in m.steps if s.iterations]
    runs = {}
    for stage, done in rec.steps:
        runs.setdefault(stage, []).append(done)
    assert len(runs) == len(passes) >= 2  # (the angle and the mean-error refinement at least)
    for counts, step in zip(runs.values(), passes, strict=True):
        assert counts == list(range(1, len(counts) + 1)) and counts[-1] >= step.iterations


def _spot_arrays(path):
    mf = read_mesh(path)
    return mf.V, mf.F


def test_quiet_and_profile(spot, capsys):
    assert main(["map", str(spot), "-q", "--profile"]) == 0
    err = capsys.readouterr().err
    assert "] read" not in err  # no progress lines
    table = [line.strip().rsplit(maxsplit=3) for line in err.splitlines()[2:] if line.startswith("  ")]
    rows = {r[0]: r[1] for r in table if r[0] != "total"}
    assert {"read", "validate", "factor", "solve", "correction", "refine"} <= set(rows)
    assert all(float(v) >= 0 for v in rows.values())
    assert "peak RSS MB" in err


def test_python_dash_m(spot):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "conformap", "check", str(spot)], capture_output=True, text=True)
    assert r.returncode == 0 and "valid" in r.stdout


@pytest.mark.needs("meshio")
def test_inward_input_is_mapped_and_said(tmp_path, capsys):
    V, F = gallery.bumpy_sphere(2)
    src = write_mesh(tmp_path / "inward.off", V, F[:, ::-1])
    out = tmp_path / "s.off"
    assert main(["map", str(src), "-o", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["orientation"].startswith("inward") and any("inward" in n for n in rep["notes"])
    assert abs(rep["distortion"]["degree"] - 1) < 1e-9 and rep["distortion"]["flipped"] == 0
    np.testing.assert_array_equal(read_mesh(out).F, F[:, ::-1])  # the user's faces, untouched
    assert main(["check", str(src)]) == 0
    assert "inward" in capsys.readouterr().out


@pytest.mark.needs("meshio")
def test_stl_input_says_it_merged(tmp_path, capsys):
    src = write_mesh(tmp_path / "m.stl", *gallery.icosphere(2))
    assert main(["map", str(src)]) == 0
    assert "merged 960 triangle corners into 162 vertices" in capsys.readouterr().out


@pytest.mark.needs("meshio")
def test_map_with_poles(spot, tmp_path, capsys):
    out = tmp_path / "s.ply"
    assert main(["map", str(spot), "-o", str(out), "--north", "0", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["poles"]["north"] == 0 and rep["distortion"]["flipped"] == 0
    np.testing.assert_allclose(read_mesh(out).V[0], [0, 0, 1], atol=1e-12)
    assert main(["map", str(spot), "--north", "0"]) == 0
    assert "poles:             north 0, south" in capsys.readouterr().out


def test_a_bug_is_not_taken_for_bad_input(spot, monkeypatch):
    # Only ConformapError is one line and exit 2; any other exception (here a ValueError
    # from inside the pipeline) is a bug and must show its traceback.
    import conformap.job.map as job

    def broken(*args, **kw):
        raise ValueError("an internal bug")

    monkeypatch.setattr(job, "map_report", broken)
    with pytest.raises(ValueError, match="an internal bug"):
        main(["map", str(spot)])


def test_render_reports_as_json(spot, tmp_path, capsys):
    pytest.importorskip("pyvista", reason="rendering needs the render extra (pyvista)")
    from conformap.render import offscreen_available

    ok, why = offscreen_available()
    if not ok:
        pytest.skip(why)
    out = tmp_path / "x.png"
    args = ["render", str(spot), "-o", str(out), "--json", "--refine-iterations", "0", "--size", "64", "48"]
    assert main(args) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["output"] == [str(out)] and rep["options"]["refine_iterations"] == 0 and out.exists()
    assert rep["up"] == "y" and rep["up_reason"].startswith("auto: OBJ")  # (spot is y-up, as most OBJ files)
    assert rep["poles"]["north"] == int(np.argmax(read_mesh(spot).V[:, 1]))  # the highest vertex along up
    assert main([*args, "--up", "z"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["up"] == "z" and rep["poles"]["north"] == int(np.argmax(read_mesh(spot).V[:, 2]))


def test_map_quality_preset_is_reported_with_the_stage_times(spot, tmp_path, capsys):
    out = tmp_path / "s.obj"
    assert main(["map", str(spot), "--quality", "fast", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "method:            conformal, quality fast, normalize angle" in text
    assert f"wrote:             {out}" in text
    (times,) = [line for line in text.splitlines() if line.startswith("stage times:")]
    for stage in ("validate", "factor", "solve", "puncture correction", "angle refinement", "angle gauge"):
        assert f" {stage} " in times
    assert "mean-error refinement" not in times  # fast runs the one pass
    assert main(["map", str(spot), "--json", "--quality", "best"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["options"]["quality"] == "best" and rep["options"]["refine_iterations"] == 250


def test_an_unwritable_output_folder_fails_before_the_map(spot, tmp_path, capsys, monkeypatch):
    import conformap.io.files as cio
    import conformap.job as job

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    def never(*args, **kwargs):
        raise AssertionError("the map started although the output cannot be written")

    monkeypatch.setattr(cio.tempfile, "mkstemp", refuse)
    monkeypatch.setattr(job, "sphere_or_disk", never)
    before = sorted(tmp_path.iterdir())
    assert main(["map", str(spot), "-o", str(tmp_path / "out.obj")]) == 2
    err = capsys.readouterr().err
    assert "cannot write in folder" in err and "Permission denied" in err and err.count("\n") == 1
    assert sorted(tmp_path.iterdir()) == before


def test_sigterm_during_the_write_leaves_no_file(spot, tmp_path, capsys, monkeypatch):
    import os
    import signal
    from pathlib import Path

    import conformap.io as cio

    def killed_write(path, data, **kw):
        def half(tmp):
            Path(tmp).write_bytes(data[: len(data) // 2])  # half a file, then the signal
            os.kill(os.getpid(), signal.SIGTERM)

        return cio.atomic_write(path, half, what="OBJ")

    monkeypatch.setattr(cio, "write_bytes", killed_write)
    handler = signal.getsignal(signal.SIGTERM)
    out = tmp_path / "out.obj"
    assert main(["map", str(spot), "-o", str(out), "--quality", "fast"]) == 128 + signal.SIGTERM
    assert "stopped by SIGTERM" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spot.obj"]  # no out.obj, no .out.obj.*.tmp
    assert signal.getsignal(signal.SIGTERM) is handler  # the caller's handler is back


@pytest.mark.needs("meshio")
def test_bad_input_is_one_line_on_stderr_and_no_warning(tmp_path, capsys):
    import warnings

    inf = tmp_path / "inf.obj"
    inf.write_text("v 0 0 0\nv 1 0 inf\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n")
    header = "ply\nformat ascii 1.0\nelement vertex 400\nproperty float x\nproperty float y\nproperty float z\n"
    header += "element face 4\nproperty list uchar int vertex_indices\nend_header\n"
    ply = tmp_path / "count.ply"  # the header says 400 vertices; the file has 4 and 4 faces
    ply.write_text(header + "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n")
    for path, what in ((inf, "NonFiniteCoordinatesError"), (ply, "MeshReadError")):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # numpy's RuntimeWarnings reached stderr before
            assert main(["map", str(path)]) == 2
        err = capsys.readouterr().err
        assert what in err and err.count("\n") == 1, err


def test_ctrl_c_while_starting_is_one_line_and_130(monkeypatch, capsys):
    # The entry point (conformap.cli) loads no numpy or scipy, so Ctrl-C during those imports
    # reaches main's handler; before, it was a KeyboardInterrupt traceback from the import.
    import subprocess
    import sys

    import conformap.cli as cli

    code = "import sys, conformap.cli; print(sorted(m for m in ('numpy', 'scipy') if m in sys.modules))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stderr

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "subcommands", interrupted)
    assert main(["check", "x.obj"]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and err.count("\n") == 1


def test_the_entry_point_returns_mains_code_and_skips_the_last_collection(monkeypatch):
    # (the console script and python -m conformap: Python's exit then leaves the frozen objects alone)
    import gc
    import signal

    import conformap.cli as cli

    monkeypatch.setattr(cli, "main", lambda: 7)
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert cli.entry() == 7 and gc.get_freeze_count() > 0
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN  # (the work done: a late Ctrl-C changes nothing)
    finally:
        gc.unfreeze()
        for sig, handler in handlers.items():
            signal.signal(sig, handler)


def test_python_m_conformap_runs_the_entry_point(tmp_path):
    import subprocess
    import sys

    V, F = gallery.icosphere(1)
    write_mesh(tmp_path / "s.obj", V, F)
    done = subprocess.run([sys.executable, "-m", "conformap", "check", str(tmp_path / "s.obj")], capture_output=True,
                          text=True)  # fmt: skip
    assert done.returncode == 0 and "genus" in done.stdout.lower()
    bad = subprocess.run([sys.executable, "-m", "conformap", "map", str(tmp_path / "none.obj"), "-o",
                          str(tmp_path / "o.obj")], capture_output=True, text=True)  # fmt: skip
    assert bad.returncode == 2 and not (tmp_path / "o.obj").exists()


def test_a_map_with_the_fast_extra_imports_no_scipy_linalg(tmp_path):
    # scipy.sparse.linalg, csgraph and scipy.linalg cost 0.08-0.14 s a process to import: with
    # CHOLMOD and the built kernels a map needs none of them (nor numba)
    import subprocess
    import sys

    from conformap._compiled import kernels as _kernels
    from conformap.backend import cholesky_backend

    if cholesky_backend("auto") != "cholmod" or _kernels.built() is None:
        pytest.skip("needs cvxopt and the built kernels (the fast extra with a C compiler)")
    heavy = ("scipy.sparse.linalg", "scipy.sparse.csgraph", "scipy.linalg", "scipy.optimize", "numba")
    code = (
        "import sys; from conformap.cli import main; code = main(sys.argv[1:]); "
        f"print(code, sorted(m for m in sys.modules if m.split('.')[0] == 'numba' or m.startswith({heavy})))"
    )
    out = tmp_path / "spot_sphere.obj"
    for poles in ([], ["--north", "5"]):  # (the angle dilation about chosen poles: Newton's, not scipy's Brent)
        run = subprocess.run([sys.executable, "-c", code, "map", str(DATA / "spot.obj"), "-o", str(out), "-q", *poles],
                             capture_output=True, text=True, check=True)  # fmt: skip
        assert run.stdout.splitlines()[-1] == "0 []" and out.exists()


@pytest.mark.parametrize("command", ["map", "check", "texture"])
def test_with_json_an_error_is_json_on_stdout_too(command, torus, tmp_path, capsys):
    out = [] if command == "check" else ["-o", str(tmp_path / ("t.glb" if command == "texture" else "t.obj"))]
    code = main([command, str(tmp_path / "missing.obj"), *out, "--json"])
    assert code == 2
    captured = capsys.readouterr()
    error = json.loads(captured.out)["error"]
    assert error["type"] == "MeshReadError" and "no such file" in error["message"]
    assert captured.err.count("\n") == 1
    assert main(["map", str(torus), "--json"]) == 2
    assert json.loads(capsys.readouterr().out)["error"]["type"] == "GenusError"


def test_signals_held_in_native_code_arrive_after_it():
    import signal

    from conformap._optional import held_signals

    reached = []
    with pytest.raises(KeyboardInterrupt):
        with held_signals():
            signal.raise_signal(signal.SIGINT)  # (as if Ctrl-C came while VTK loads)
            reached.append("the block ran to its end")
    assert reached and signal.getsignal(signal.SIGINT) is signal.default_int_handler
