"""The library's job functions, which `conformap map`, `texture`, `flatten` and batches all run."""

import json
import threading

import numpy as np
import pytest

from conformap import GenusError, gallery, read_mesh, write_mesh
from conformap.batch import map_one
from conformap.cli import main
from conformap.job import MapJob, run_map


@pytest.fixture
def ball(tmp_path):
    path = tmp_path / "ball.obj"
    write_mesh(path, *gallery.bumpy_sphere(3))
    return path


def test_the_command_prints_the_jobs_report(ball, tmp_path, capsys):
    (rep,) = run_map(MapJob(input=str(ball), output=str(tmp_path / "a.obj"), options={"quality": "fast"}))
    assert main(["map", str(ball), "-o", str(tmp_path / "b.obj"), "--quality", "fast", "--json", "-q"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["distortion"] == json.loads(json.dumps(rep["distortion"]))
    np.testing.assert_array_equal(read_mesh(tmp_path / "a.obj").V, read_mesh(tmp_path / "b.obj").V)


def test_a_bad_surface_raises_its_own_error(tmp_path):
    path = tmp_path / "torus.obj"
    write_mesh(path, *gallery.torus())
    with pytest.raises(GenusError):
        run_map(MapJob(input=str(path)))


def test_batch_tasks_run_side_by_side_and_print_nothing(ball, tmp_path, capsys):
    bad = tmp_path / "torus.obj"
    write_mesh(bad, *gallery.torus())
    rows = {}

    def one(name, path):
        rows[name] = map_one(str(path), str(tmp_path / f"{name}.sphere.obj"), {"options": {"quality": "fast"}})

    threads = [threading.Thread(target=one, args=a) for a in [("a", ball), ("b", ball), ("bad", bad)]]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert rows["a"]["status"] == rows["b"]["status"] == "ok" and rows["a"]["flipped"] == 0
    assert rows["a"]["angle_mean"] == rows["b"]["angle_mean"]
    assert rows["bad"]["status"] == "failed" and rows["bad"]["error"].startswith("GenusError: ")
    assert capsys.readouterr() == ("", "")


def test_a_default_map_of_a_good_mesh_has_no_warning(tmp_path):
    # a preset's budget is its design: a pass stopped by it is no warning
    from conformap.job import map_warnings

    src = write_mesh(tmp_path / "b.obj", *gallery.bumpy_sphere(3))
    (rep,) = run_map(MapJob(input=str(src)))
    assert any(s["stopped"] == "iterations" for s in rep["steps"]) and rep["warnings"] == []
    typical = {"flipped": 0, "angle_max": 20.0, "angle_p99": 8.0}
    assert map_warnings(typical) == []
    assert "worst corner is 116 deg off" in map_warnings(dict(typical, angle_max=116.0))[0]
    assert map_warnings(dict(typical, flipped=3))[0] == "3 triangles are still flipped"


@pytest.mark.needs("trimesh", "PIL")
def test_a_changed_input_and_a_crowded_texture_warn(tmp_path):
    from conformap.job import TextureJob, run_texture

    src = write_mesh(tmp_path / "h.obj", *gallery.hemisphere(3))
    (rep,) = run_map(MapJob(input=str(src), target="sphere", fill_holes=-1))
    assert any("changed before its map" in w for w in rep["warnings"])
    V, F = gallery.bumpy_sphere(3)
    V = V * [6.0, 1.0, 1.0]  # (a long spindle, lying: the conformal map crowds its tips)
    spindle = write_mesh(tmp_path / "s.obj", V, F)
    rep = run_texture(TextureJob(input=str(spindle), output=str(tmp_path / "s.obj.glb"), image=None, checker=True))
    assert any("texture cannot show it" in w for w in rep["warnings"]), rep["warnings"]
