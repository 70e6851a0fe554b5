"""Batch mapping on a local Dask cluster (loopback only): every surface in its own task, a manifest,
faults contained, resumable, and each surface's map the same as ``conformap map`` gives it alone."""

import csv
import json
import os
import shutil
import signal

import numpy as np
import pytest

from _common import DATA, SHARED
from conformap import MissingDependencyError, OptionError, gallery, read_mesh, write_mesh
from conformap.cli import main
from conformap.mesh.distortion import degree, flipped_faces

distributed = pytest.importorskip("distributed", reason="batch mapping needs Dask (the batch extra)")
from conformap.batch import find_inputs, local_cluster, map_many, output_name, read_manifest  # noqa: E402

FAST = {"options": {"quality": "fast"}}


@pytest.fixture
def folder(tmp_path):
    """Generated surfaces in a small tree, a shared mesh when ../shared is there, and one invalid file."""
    src = tmp_path / "in"
    (src / "sub").mkdir(parents=True)
    shutil.copy(DATA / "spot.obj", src / "spot.obj")
    write_mesh(src / "sub" / "ico.ply", *gallery.icosphere(3))
    V, F = gallery.brain_like(3)
    write_mesh(src / "sub" / "lh.white", 60 * V, F)
    write_mesh(src / "sub" / "torus.obj", *gallery.torus())  # invalid: genus 1
    if (SHARED / "decimated_knight.obj").exists():
        shutil.copy(SHARED / "decimated_knight.obj", src / "knight.obj")
    return src


@pytest.fixture(scope="module")
def client():
    with local_cluster(2) as cluster, distributed.Client(cluster) as c:
        yield c


def _bumpy_folder(src, count):
    """A folder of ``count`` bumpy spheres, each a little bumpier."""
    src.mkdir()
    for k in range(count):
        write_mesh(src / f"bumpy{k}.obj", *gallery.bumpy_sphere(4, amplitude=0.2 + 0.02 * k))
    return src


def _check_sphere(path, source):
    out, mf = read_mesh(path), read_mesh(source)
    assert out.V.shape == mf.V.shape and np.array_equal(out.F, mf.F)
    r = np.linalg.norm(out.V, axis=1)
    S = out.V / r[:, None]
    assert np.abs(r / r.mean() - 1).max() < 1e-6
    assert degree(S, out.F) == pytest.approx(1.0, abs=1e-6) and flipped_faces(S, out.F).size == 0


def test_a_folder_maps_with_its_invalid_file_failed_alone(folder, tmp_path, client):
    out = tmp_path / "out"
    rows = map_many([folder], out, client=client, job=FAST)
    by_name = {os.path.basename(r["input"]): r for r in rows}
    assert len(rows) == len(find_inputs([folder])) == 4 + (folder / "knight.obj").exists()
    assert by_name["torus.obj"]["status"] == "failed" and by_name["torus.obj"]["error"].startswith("GenusError:")
    for name, r in by_name.items():
        if name == "torus.obj":
            continue
        assert r["status"] == "ok" and r["flipped"] == 0 and r["conformap_version"]
        assert json.loads(r["options"]) == FAST
        _check_sphere(r["output"], r["input"])
    assert (out / "sub" / "lh.white.sphere").exists() and (out / "sub" / "ico.sphere.ply").exists()
    on_disk = read_manifest(out / "manifest.csv")
    assert [r["input"] for r in on_disk] == [r["input"] for r in rows]
    assert [r["status"] for r in on_disk] == [r["status"] for r in rows]
    assert [r["input"] for r in json.loads((out / "manifest.json").read_text())] == [r["input"] for r in rows]


def test_local_workers_run_single_threaded_blas_and_keep_their_memory(client):
    from conformap.batch import MALLOC_TRIM

    env = client.run(lambda: {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_")})
    assert all(e == {"OMP_NUM_THREADS": "1", "MALLOC_TRIM_THRESHOLD_": str(MALLOC_TRIM)} for e in env.values()), env


def test_a_surface_maps_in_a_batch_as_on_its_own(tmp_path, client):
    import subprocess
    import sys

    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(DATA / "spot.obj", src / "spot.obj")
    rows = map_many([src / "spot.obj"], tmp_path / "a", client=client)
    alone = tmp_path / "alone.obj"
    pinned = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "conformap", "map", str(src / "spot.obj"), "-o", str(alone), "-q"]
    subprocess.run(cmd, env=pinned, check=True, capture_output=True)
    batch = read_mesh(rows[0]["output"]).V
    assert np.array_equal(batch, read_mesh(alone).V)  # single-threaded BLAS both: the same bits
    again = map_many([src / "spot.obj"], tmp_path / "b", client=client)
    assert np.array_equal(read_mesh(again[0]["output"]).V, batch)


def test_an_interrupted_batch_resumes_without_redoing(folder, tmp_path, client):
    out = tmp_path / "out"
    seen = []

    def stop_after_two(row, done, total):
        seen.append(row)
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        map_many([folder], out, client=client, job=FAST, progress=stop_after_two)
    first = read_manifest(out / "manifest.csv")
    assert len(first) == 2 and {r["input"] for r in first} == {r["input"] for r in seen}
    stamps = {r["input"]: os.stat(r["output"]).st_mtime_ns for r in first if r["status"] == "ok"}
    rows = map_many([folder], out, client=client, job=FAST, resume=True)
    assert len(rows) == len(find_inputs([folder]))
    for r in rows:
        if r["input"] in stamps:
            assert r["status"] == "skipped" and os.stat(r["output"]).st_mtime_ns == stamps[r["input"]]
        else:
            assert r["status"] in ("ok", "failed")
    # other options: nothing is skipped
    assert all(r["status"] != "skipped" for r in map_many([folder], out, client=client, resume=True))


@pytest.mark.slow
def test_a_killed_worker_loses_no_surface(tmp_path):
    src = _bumpy_folder(tmp_path / "in", 6)
    killed = []
    with local_cluster(2) as cluster, distributed.Client(cluster) as c:
        pids = c.run(os.getpid)

        def kill_one(row, done, total):
            if not killed:  # after the first result, while others run: one worker process dies
                victim = sorted(pids)[0]
                killed.append(victim)
                os.kill(pids[victim], signal.SIGKILL)

        rows = map_many([src], tmp_path / "out", client=c, progress=kill_one)
    assert killed and len(rows) == 6 and all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    for r in rows:
        _check_sphere(r["output"], r["input"])


def test_the_command_reports_and_exits_1_when_a_surface_failed(folder, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["batch", str(folder / "sub"), "-o", str(out), "--workers", "2", "--quality", "fast", "-q"])
    text = capsys.readouterr().out
    assert code == 1 and "batch:" in text and "1 failed" in text and "GenusError" in text
    with open(out / "manifest.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == 3
    assert main(["batch", str(folder / "spot.obj"), "-o", str(out), "--workers", "1", "--json", "-q",
                 "--texture", "obj", "--checker", "--quality", "fast"]) == 0  # fmt: skip
    (row,) = json.loads(capsys.readouterr().out)
    assert row["status"] == "ok" and len(row["output"].split(";")) == 2
    assert (out / "spot.texture.obj").exists() and list(out.glob("*.png"))  # (the image's name is trimesh's)


def test_inputs_and_names():
    assert output_name(__import__("pathlib").Path("a/lh.white")).as_posix() == "a/lh.white.sphere"
    assert output_name(__import__("pathlib").Path("b.surf.gii.gz")).name == "b.surf.sphere.gii"
    assert output_name(__import__("pathlib").Path("c.ply"), "obj").name == "c.sphere.obj"
    with pytest.raises(OptionError, match="no such file"):
        find_inputs(["/no/such/place"])
    with pytest.raises(OptionError, match="matches no file"):
        find_inputs(["/no/such/*.obj"])
    assert [b.relative.name for b in find_inputs([str(DATA / "*.obj")])] == ["david_choi.obj", "spot.obj",
                                                                            "spot_holes.obj"]  # fmt: skip


@pytest.mark.needs("meshio")
def test_inputs_of_one_name_get_outputs_of_their_own(tmp_path, client):
    # ico.off, ico.stl, ico.ply and ico.obj mapped to OBJ: four maps, four files (the suffix kept)
    src = tmp_path / "in"
    src.mkdir()
    for suffix in (".off", ".stl", ".ply", ".obj"):
        write_mesh(src / f"ico{suffix}", *gallery.icosphere(2))
    write_mesh(src / "alone.obj", *gallery.icosphere(1))
    rows = map_many([src], tmp_path / "out", client=client, job=FAST, fmt="obj", texture=(".obj", {}))
    outputs = [r["output"] for r in rows]
    assert all(r["status"] == "ok" for r in rows) and len(set(outputs)) == 5
    names = sorted(os.path.basename(o.split(";")[0]) for o in outputs)
    assert names == ["alone.sphere.obj", "ico.obj.sphere.obj", "ico.off.sphere.obj", "ico.ply.sphere.obj",
                     "ico.stl.sphere.obj"]  # fmt: skip


def test_an_output_folder_inside_the_inputs_is_left_out(tmp_path, client):
    src = tmp_path / "in"
    src.mkdir()
    write_mesh(src / "ico.obj", *gallery.icosphere(2))
    first = map_many([src], src / "out", client=client, job=FAST)
    again = map_many([src], src / "out", client=client, job=FAST)
    assert [r["input"] for r in first] == [r["input"] for r in again] == [str(src / "ico.obj")]


def test_workers_are_bounded_by_the_machine(tmp_path, capsys):
    from conformap.batch import max_workers

    most, why = max_workers()
    assert 1 <= most <= (os.cpu_count() or 1)
    assert main(["batch", str(DATA / "spot.obj"), "-o", str(tmp_path / "o"), "--workers", "100000"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"must be an integer from 1 to {most}, got 100000" in err and "cores" in err
    assert not (tmp_path / "o").exists()


def test_without_dask_the_command_says_how_to_install(monkeypatch, tmp_path, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(MissingDependencyError, match=r"conformap\[batch\]"):
        map_many([DATA / "spot.obj"], tmp_path)
    assert main(["batch", str(DATA / "spot.obj"), "-o", str(tmp_path)]) == 2
    assert "pip install 'conformap[batch]'" in capsys.readouterr().err


def _batch_process(args, tmp_path):
    import subprocess
    import sys

    return subprocess.Popen(
        [sys.executable, "-m", "conformap", "batch", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.3, 0.8, 1.5, 3.0])
def test_ctrl_c_while_dask_starts_is_one_line_and_exit_130(tmp_path, delay):
    import time

    proc = _batch_process([str(DATA / "spot.obj"), "-o", str(tmp_path / "o"), "--workers", "1"], tmp_path)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    if proc.returncode == 0:  # (done before the signal came: a whole batch)
        assert read_manifest(tmp_path / "o" / "manifest.csv")[0]["status"] == "ok"
        return
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err, err


def test_the_command_keeps_dask_info_lines_off_the_terminal():
    # (a stream closing after a Ctrl-C once printed at INFO below the batch's one line)
    import subprocess
    import sys

    code = (
        "import logging\n"
        "import distributed\n"
        "from conformap.cli.batch import quiet_dask\n"
        "log = logging.getLogger('distributed.core')\n"
        "log.info('before: shown')\n"
        "quiet_dask()\n"
        "log.info('Received close-stream; closing.')\n"
        "log.error('an error: shown')\n"
    )
    err = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stderr
    assert "before: shown" in err and "an error: shown" in err and "close-stream" not in err


@pytest.mark.slow
def test_a_batch_stopped_says_how_many_surfaces_are_done(tmp_path):
    import time

    src = _bumpy_folder(tmp_path / "in", 8)
    out = tmp_path / "o"
    proc = _batch_process([str(src), "-o", str(out), "--workers", "1", "--quality", "fast", "-q"], tmp_path)
    deadline = time.monotonic() + 60
    while len(read_manifest(out / "manifest.csv")) < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    done = read_manifest(out / "manifest.csv")
    assert proc.returncode == 130 and 1 <= len(done) < 8 and len(err.strip().splitlines()) == 1, err
    assert f"{len(done)} of 8 surfaces done" in err and "--resume" in err


def test_batch_options_that_cannot_work_are_one_line_before_any_work(tmp_path, capsys):
    spot = str(DATA / "spot.obj")
    (tmp_path / "afile").write_text("")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "manifest.csv").write_bytes(bytes(range(256)))
    cases = [
        (["-o", str(tmp_path / "afile")], "is a file"),
        (["-o", "/proc/conformap-batch"], "cannot make the output folder"),
        (["-o", str(bad), "--resume"], "is not a batch manifest"),
        (["-o", str(tmp_path / "s"), "--scheduler", "notanaddress"], "--scheduler notanaddress"),
    ]
    for args, said in cases:
        assert main(["batch", spot, *args]) == 2, args
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and said in err and "OptionError" in err, err
    assert (bad / "manifest.csv").read_bytes() == bytes(range(256))  # (left as it was)


def test_a_full_disk_leaves_no_empty_manifest(tmp_path, monkeypatch):
    import errno

    import conformap.batch as batch

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(batch.csv.DictWriter, "writeheader", full)
    with pytest.raises(OSError, match="No space"):
        batch._Manifest(tmp_path / "manifest.csv", [])
    assert not (tmp_path / "manifest.csv").exists()
