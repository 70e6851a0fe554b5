"""The balance knob of a sphere map (``balance=``, ``--balance``): conformal at 0 to the bit,
bijective at every value, the gauge's poles kept, its figures in the report."""

import json

import numpy as np
import pytest

from _common import DATA
from conformap import MapOptions, OptionError, read_mesh, sphere_map
from conformap.cli import main
from conformap.mesh.distortion import degree, distortion_summary, length_error
from conformap.mesh.geometry import orientation
from conformap.refine.tradeoff import trade_angle_for_area


@pytest.fixture(scope="module")
def spot():
    mf = read_mesh(DATA / "spot.obj")
    return mf.V, mf.F


def _bijective(m):
    assert np.count_nonzero(orientation(m.S, m.F) <= 0) == 0
    assert degree(m.S, m.F) == pytest.approx(1.0, abs=1e-9)
    assert np.abs(np.linalg.norm(m.S, axis=1) - 1).max() < 1e-12


def _area(figures):
    return figures["log_area_mean_abs"]


def test_balance_0_is_the_conformal_map_to_the_bit(spot):
    m = sphere_map(*spot, quality="fast")
    assert np.array_equal(sphere_map(*spot, quality="fast", balance=0).S, m.S)
    assert not any(s.name == "balance" for s in m.steps)


def test_more_balance_is_less_area_error_at_every_value_bijective(spot):
    V, F = spot
    areas, angles = [], []
    for balance in (0, 0.5, 1):
        m = sphere_map(V, F, quality="fast", balance=balance)
        _bijective(m)
        d = m.distortion()
        areas.append(d["log_area_mean_abs"])
        angles.append(d["angle_mean"])
    assert areas[0] > areas[1] > areas[2] and areas[1] < 0.5 * areas[0]
    assert angles[0] < angles[1] < angles[2]
    step = m.steps[-1]
    assert step.name == "balance" and step.detail["balance"] == 1.0
    assert step.after["log_area_mean_abs"] == pytest.approx(areas[2])


@pytest.mark.parametrize("poles", [{"north": 10}, {"north": 10, "south": 20, "meridian": 30}])
def test_balance_keeps_the_chosen_poles(spot, poles):
    m = sphere_map(*spot, quality="fast", balance=0.5, **poles)
    _bijective(m)
    north, south, meridian = m.poles
    assert m.S[north] == pytest.approx([0, 0, 1], abs=1e-12)
    assert m.S[south] == pytest.approx([0, 0, -1], abs=1e-12)
    assert m.lon[meridian] == pytest.approx(0.0, abs=1e-12)
    assert (
        m.distortion()["log_area_mean_abs"]
        < 0.5 * sphere_map(*spot, quality="fast", **poles).distortion()["log_area_mean_abs"]
    )


def test_balance_keeps_a_north_point_on_the_pole(spot):
    V, F = spot
    point = V[F[100]].mean(axis=0)
    m = sphere_map(V, F, quality="fast", balance=0.5, north_point=point)
    face, bary = m.north_point
    p = bary @ m.S[m.F[face]]
    assert p / np.linalg.norm(p) == pytest.approx([0, 0, 1], abs=1e-9)


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"balance": 1.5}, "balance must be a number from 0"),
        ({"balance": "half"}, "balance must be a number from 0"),
        ({"balance": float("nan")}, "balance must be a number from 0"),
        ({"balance": 0.5, "method": "paper"}, "method='paper'"),
    ],
)
def test_bad_balance_is_an_option_error(kw, words):
    with pytest.raises(OptionError, match=words):
        MapOptions(**kw)


def test_weights_and_fixed_points_of_the_trade(spot):
    V, F = spot
    m = sphere_map(V, F, quality="fast")
    S_len, _ = trade_angle_for_area(V, m.F, m.S, weights=(1, 0, 3), iterations=10)
    assert length_error(V, S_len, m.F) < 0.8 * length_error(V, m.S, m.F)
    assert distortion_summary(V, S_len, m.F)["flipped"] == 0
    fixed = np.array([0, 5, 77])
    S_fix, _ = trade_angle_for_area(V, m.F, m.S, 1.0, fixed=fixed, iterations=5)
    assert np.array_equal(S_fix[fixed], m.S[fixed]) and not np.allclose(S_fix, m.S)
    for bad in ((1, 2), (1, -1, 0), (0, 1, 0)):
        with pytest.raises(ValueError, match="weight"):
            trade_angle_for_area(V, m.F, m.S, weights=bad)
    with pytest.raises(ValueError, match="one of them"):
        trade_angle_for_area(V, m.F, m.S, 0.5, weights=(1, 1, 0))


def test_cli_balance_in_the_report_and_json(tmp_path, capsys):
    spot = DATA / "spot.obj"
    assert main(["map", str(spot), "-o", str(tmp_path / "s.obj"), "--quality", "fast", "--balance", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "quality fast, balance 0.5" in out and "step:              balance 0.5: 10 steps" in out
    assert "length error" in out
    assert (
        main(["map", str(spot), "-o", str(tmp_path / "t.obj"), "--quality", "fast", "--balance", "0.5", "--json"]) == 0
    )
    rep = json.loads(capsys.readouterr().out)
    assert rep["options"]["balance"] == 0.5 and rep["distortion"]["flipped"] == 0
    assert rep["steps"][-1]["after"]["length_error"] == pytest.approx(rep["distortion"]["length_error"])
    assert main(["map", str(spot), "-o", str(tmp_path / "u.obj"), "--balance", "2"]) == 2
    assert "balance must be a number from 0" in capsys.readouterr().err
    assert not (tmp_path / "u.obj").exists()


def test_density_gives_the_weighted_part_its_share_of_the_sphere(spot):
    from conformap.mesh.geometry import face_areas

    V, F = spot
    w = np.where(V[:, 0] > np.median(V[:, 0]), 4.0, 1.0)
    weighted = w[F].mean(axis=1) == 4.0
    aimed = (face_areas(V, F) * w[F].mean(axis=1))[weighted].sum() / (face_areas(V, F) * w[F].mean(axis=1)).sum()
    shares = []
    for density in (None, w):
        m = sphere_map(V, F, quality="fast", balance=1, density=density)
        _bijective(m)
        a = face_areas(m.S, m.F)
        shares.append(a[weighted].sum() / a.sum())
    assert shares[0] < 0.5 and shares[1] == pytest.approx(aimed, abs=0.02)


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"density": np.ones(2930)}, "give balance too"),
        ({"balance": 1, "density": np.ones(5)}, "one value per vertex \\(2930\\)"),
        ({"balance": 1, "density": np.r_[np.ones(2928), 0.0, np.nan]}, "2 vertices are not \\(first: 2928, 2929\\)"),
    ],
)
def test_bad_density_is_an_option_error(spot, kw, words):
    with pytest.raises(OptionError, match=words):
        sphere_map(*spot, quality="fast", **kw)


def test_cli_density_shares_out_the_area_and_bad_files_are_one_line(tmp_path, capsys):
    from conformap.mesh.geometry import face_areas

    mf = read_mesh(DATA / "spot.obj")
    w = np.where(mf.V[:, 0] > np.median(mf.V[:, 0]), 4.0, 1.0)
    np.save(tmp_path / "w.npy", w)
    out = tmp_path / "s.obj"
    args = ["map", str(DATA / "spot.obj"), "-o", str(out), "--quality", "fast"]
    assert main([*args, "--balance", "1", "--density", str(tmp_path / "w.npy")]) == 0
    S = read_mesh(out).V
    weighted = w[mf.F].mean(axis=1) == 4.0
    assert face_areas(S, mf.F)[weighted].sum() / face_areas(S, mf.F).sum() > 0.65  # (0.46 without)
    capsys.readouterr()
    np.save(tmp_path / "bad.npy", np.r_[np.ones(2928), 0.0, -1.0])
    for extra, words in (
        (["--density", str(tmp_path / "w.npy")], "give --balance too"),
        (["--balance", "1", "--density", str(tmp_path / "bad.npy")], "2 vertices are not (first: 2928, 2929)"),
    ):
        target = tmp_path / "never.obj"
        assert main(["map", str(DATA / "spot.obj"), "-o", str(target), *extra]) == 2
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1 and not target.exists()


def test_density_of_a_filled_hole_comes_from_its_ring(tmp_path, capsys):
    from conformap.mesh.prepare import pieces

    holes = read_mesh(DATA / "spot_holes.obj")
    values = np.arange(1.0, len(holes.V) + 1)
    (piece,) = pieces(holes.V, holes.F, fill=True)
    d = piece.per_vertex(values)
    k = len(piece.vertices)
    assert np.array_equal(d[:k], values[piece.vertices]) and len(d) > k
    for j in range(k, len(d)):
        ring = np.setdiff1d(np.unique(piece.F[np.any(piece.F == j, axis=1)]), [j])
        assert d[j] == pytest.approx(values[piece.vertices[ring]].mean())
    np.save(tmp_path / "w.npy", np.ones(len(holes.V)))
    base = ["map", str(DATA / "spot_holes.obj"), "--quality", "fast", "--balance", "1"]
    assert main([*base, "-o", str(tmp_path / "f.obj"), "--fill-holes", "--density", str(tmp_path / "w.npy")]) == 0
    capsys.readouterr()
    assert main([*base, "-o", str(tmp_path / "d.obj"), "--target", "disk", "--density", str(tmp_path / "w.npy")]) == 2
    assert "--density applies to sphere maps only" in capsys.readouterr().err


def test_the_shipped_spot_is_the_test_file():
    from conformap import gallery

    V, F = gallery.spot()
    mf = read_mesh(DATA / "spot.obj")
    assert np.array_equal(V, mf.V) and np.array_equal(F, mf.F)


def test_a_coarse_prism_keeps_the_lesser_area_error_at_every_balance():
    # (../shared/meshes/cube.obj: a square prism, nearly authalic already; the descent evens the
    # det-based areas, which part from the chord areas on these large triangles)
    V = np.array(
        [[1, 0, 1], [0, 1, 1], [-1, 0, 1], [0, -1, 1], [1, 0, -1], [0, 1, -1], [-1, 0, -1], [0, -1, -1]], float
    )
    F = np.array([[0, 1, 2], [7, 4, 0], [4, 5, 1], [5, 6, 2], [3, 2, 6], [6, 5, 4], [2, 3, 0], [0, 3, 7], [1, 0, 4],
                  [2, 1, 5], [6, 7, 3], [4, 7, 6]])  # fmt: skip
    for balance in (0.5, 1.0):
        m = sphere_map(V, F, balance=balance)
        _bijective(m)
        step = m.steps[-1]
        kept = step.after["log_area_mean_abs"] < step.before["log_area_mean_abs"]
        assert step.name == "balance" and step.kept == kept
        assert m.distortion()["log_area_mean_abs"] == pytest.approx(
            min(step.before, step.after, key=_area)["log_area_mean_abs"]
        )
