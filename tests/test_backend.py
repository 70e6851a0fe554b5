"""One place chooses the code paths (:mod:`conformap.backend`); a mapper resolves it once."""

import numpy as np
import pytest

import conformap.linalg.solve as solve_module
import conformap.refine.descent as descent_module
import conformap.refine.energies as energies_module
import conformap.refine.tradeoff as tradeoff_module
from conformap import SphereMapper, disk_map, gallery
from conformap.backend import NUMPY, Backend, resolve_backend


def test_the_environment_switches_the_kernels_and_cholmod_off(monkeypatch):
    monkeypatch.setenv("CONFORMAP_NUMBA", "0")
    monkeypatch.setenv("CONFORMAP_CHOLMOD", "0")
    b = resolve_backend()
    assert b.kernels is None and b.cholesky == "superlu" and b.faces(10**7) is None and b.points(10**7) is None


def test_kernels_serve_small_meshes_only_when_built_ahead_of_time():
    k = object()
    jit, built = Backend(k), Backend(k, every_size=True)
    assert jit.faces(10) is None and jit.faces(10**6) is k and jit.points(10**6) is k
    assert built.faces(10) is k and built.points(10) is k
    assert NUMPY.faces(10**7) is None


def test_a_map_resolves_its_backend_once_before_its_work(monkeypatch):
    # every solve, refinement and energy of a map runs on the mapper's backend: none resolves its own
    V, F = gallery.bumpy_sphere(3)
    mapper = SphereMapper(V, F)
    assert mapper.context.backend is mapper.backend and mapper.solver.backend is mapper.backend

    def resolved(*a, **k):
        raise AssertionError("resolved again during the map")

    for module in (solve_module, descent_module, energies_module, tradeoff_module):
        monkeypatch.setattr(module, "resolve_backend", resolved)
    for options in ({}, {"normalize": "area"}, {"north": 0}, {"quality": "best"}, {"balance": 0.5}):
        m = mapper.map(**options)
        assert m.distortion()["flipped"] == 0
    H, G = gallery.hemisphere(3)
    assert disk_map(H, G).distortion()["flipped"] == 0


def test_numpy_and_compiled_refinements_agree():
    # the same pass on the same mesh with and without the kernels: the same energies to rounding
    from conformap import sphere_map
    from conformap.refine.descent import refine_angles

    kernels = resolve_backend().kernels
    if kernels is None:
        pytest.skip("numba is not installed (the fast extra) or CONFORMAP_NUMBA=0: the numpy code ran instead")
    V, F = gallery.bumpy_sphere(3)
    S = sphere_map(V, F, method="paper").S
    a, ia = refine_angles(V, F, S, iterations=5, backend=NUMPY)
    b, ib = refine_angles(V, F, S, iterations=5, backend=Backend(kernels, every_size=True))
    assert ia.iterations == ib.iterations and ib.energy_end == pytest.approx(ia.energy_end, rel=1e-9)
    assert np.abs(a - b).max() < 1e-8
