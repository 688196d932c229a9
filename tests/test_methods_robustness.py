"""Degenerate input: boundaries, zero-area faces, non-manifold edges, unreferenced vertices.

Every method and weighting must return finite positions, leave fixed and unreferenced
vertices exactly in place, and be scale-invariant with its default parameters.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import meshsmooth
from meshsmooth import Mesh
from meshsmooth.kernels.bounds import block_parts
from meshsmooth.methods import registry
from meshsmooth.methods.stability import CHECK_STRIDE

from conftest import grid_mesh

VARIANTS = registry.all_variants()
IDS = [m if w is None else f"{m}-{w}" for m, w in VARIANTS]


def bumpy_grid(seed: int = 1) -> Mesh:
    """A jittered grid with noisy heights: a mesh with a boundary."""
    g = grid_mesh(8, 8, jitter=0.3, seed=seed)
    V = g.V.copy()
    V[:, 2] = np.random.default_rng(seed).normal(0, 0.03, len(V))
    return Mesh(V, g.F)


def with_zero_area_faces() -> Mesh:
    """Two coincident vertices (faces with a zero-length edge) and a face with collinear
    corners, in the interior of the grid."""
    m = bumpy_grid()
    V = m.V.copy()
    # grid index (i, j) -> i * 9 + j; 30 = (3, 3), 31 = (3, 4), 40 = (4, 4)
    V[31] = V[30]
    V[50] = 0.5 * (V[49] + V[59])  # (5,5) onto the segment (5,4)-(6,5)
    return Mesh(V, m.F)


def with_non_manifold_edge() -> Mesh:
    """A fin: two extra triangles on interior edges, giving edges with three faces."""
    m = bumpy_grid()
    V = np.vstack([m.V, [[0.4, 0.4, 0.3], [0.6, 0.6, 0.25]]])
    n = len(m.V)
    F = np.vstack([m.F, [[30, 40, n], [40, 50, n + 1]]])
    out = Mesh(V, F)
    assert len(out.topology.non_manifold_edges) >= 2
    return out


def with_unreferenced_vertices() -> Mesh:
    m = bumpy_grid()
    V = np.vstack([m.V[:40], [[5.0, 5.0, 5.0]], m.V[40:], [[-3.0, 1.0, 2.0]]])
    F = m.F.copy()
    F[F >= 40] += 1
    out = Mesh(V, F)
    assert np.count_nonzero(~out.topology.referenced_vertices) == 2
    return out


CASES = {
    "boundary": bumpy_grid,
    "zero-area": with_zero_area_faces,
    "non-manifold": with_non_manifold_edge,
    "unreferenced": with_unreferenced_vertices,
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize(("method", "weights"), VARIANTS, ids=IDS)
def test_finite_and_fixed_vertices_kept(case, method, weights):
    mesh = CASES[case]()
    sm = meshsmooth.smoother(mesh, method, weights=weights)
    fixed = mesh.topology.boundary_vertices | ~mesh.topology.referenced_vertices
    for V in sm.iterate(mesh.V, 5):
        assert np.isfinite(V).all()
    np.testing.assert_array_equal(V[fixed], mesh.V[fixed])
    assert np.abs(V[~fixed] - mesh.V[~fixed]).max() > 0


@pytest.mark.parametrize(("method", "weights"), VARIANTS, ids=IDS)
def test_free_boundary_is_finite_and_moves(method, weights):
    mesh = with_unreferenced_vertices()
    V = meshsmooth.smooth(mesh.V, mesh.F, method=method, weights=weights, iterations=3,
                          fix_boundary=False)
    assert np.isfinite(V).all()
    boundary = mesh.topology.boundary_vertices
    assert np.abs(V[boundary] - mesh.V[boundary]).max() > 1e-6
    unreferenced = ~mesh.topology.referenced_vertices
    np.testing.assert_array_equal(V[unreferenced], mesh.V[unreferenced])


def noisy_sphere(seed: int = 2) -> Mesh:
    s = meshsmooth.models.icosphere(3)
    V = s.V * (1 + np.random.default_rng(seed).normal(0, 0.02, (len(s.V), 1)))
    return Mesh(V, s.F)


@pytest.mark.parametrize(("method", "weights"), VARIANTS, ids=IDS)
@pytest.mark.parametrize("mesh_maker", [noisy_sphere, bumpy_grid], ids=["closed", "open"])
def test_scale_invariance(method, weights, mesh_maker):
    """Default parameters are relative to the mesh size, so a mesh scaled by 1000 gives the
    scaled result. Two iterations: the normal mean filter's fit is nonconvex and amplifies
    round-off (by ~30x per iteration on the noisy open grid), so that after many
    iterations the two runs agree only statistically, not to 1e-9."""
    mesh = mesh_maker()
    small = meshsmooth.smooth(mesh, method=method, weights=weights, iterations=2)
    big_mesh = Mesh(1000.0 * mesh.V, mesh.F)
    big = meshsmooth.smooth(big_mesh, method=method, weights=weights, iterations=2)
    size = 1000.0 * mesh.bbox_diagonal
    assert np.abs(big.V - 1000.0 * small.V).max() <= 1e-9 * size
    assert np.abs(small.V - mesh.V).max() > 1e-4 * mesh.bbox_diagonal  # it did smooth


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize(("method", "params"), [
    ("bilateral-normal", {"variant": "global"}), ("normal-mean", {"fit": "vertex-update"}),
    ("bilateral-vertex", {"sigma_s": 0.5}), ("sun07", {"threshold": -1.0})])
def test_variants_beyond_the_defaults_are_finite(case, method, params):
    mesh = CASES[case]()
    for fix_boundary in (True, False):
        V = meshsmooth.smoother(mesh, method, fix_boundary=fix_boundary, **params).run(mesh.V, 4)
        assert np.isfinite(V).all()
        unreferenced = ~mesh.topology.referenced_vertices
        np.testing.assert_array_equal(V[unreferenced], mesh.V[unreferenced])


def option_sets(cls, *names) -> list[dict]:
    """Every combination of True and False of those boolean parameters ``names`` that the
    method ``cls`` has (one empty set where it has none)."""
    flags = [p.name for p in cls.parameters if p.name in names]
    return [dict(zip(flags, values))
            for values in itertools.product((False, True), repeat=len(flags))]


READ_ONLY = [(name, cls) for name, cls in registry.methods().items() if cls.kernel_keeps_input]


@pytest.mark.parametrize(("name", "cls"), READ_ONLY, ids=[n for n, _ in READ_ONLY])
def test_kernels_said_to_keep_their_input_only_read_it(name, cls):
    """A method whose kernel step declares that it leaves its input positions as they were
    (``kernel_keeps_input``: the automatic stop then keeps the state before the last
    iteration without copying it) writes no bit of them, with every weighting and option,
    fixed vertices chosen, and the engine's buffers as a run passes them (its ``out`` and
    ``work`` distinct from the input); the state it returns is another array."""
    assert READ_ONLY and {"laplacian", "simple"} <= dict(READ_ONLY).keys()
    assert "taubin" not in dict(READ_ONLY)  # its mu step writes over its input
    mesh = with_unreferenced_vertices()
    chosen = np.zeros(mesh.n_vertices, dtype=bool)
    chosen[::7] = True
    for weights in cls.weightings or (None,):
        for extra in option_sets(cls, "volume_constraint", "freeze_weights", "fix_boundary"):
            sm = meshsmooth.smoother(mesh, name, weights=weights, fixed=chosen, **extra)
            sm._plan(20)
            X = sm._topo.to_internal(sm.mesh.V + 0.01 * np.sin(7.0 * sm.mesh.V))
            before = X.copy()
            for k in range(4):  # the later steps start from a smoothed state; with the box
                # of the checked iterations taken on the way (kernel_bounds) every other one
                boxed = {"parts": block_parts(len(X))} if cls.kernel_bounds and k % 2 else {}
                Y = sm._kernel_step(X, np.empty_like(X), np.empty_like(X), **boxed)
                assert Y is not X
                np.testing.assert_array_equal(X, before, err_msg=f"{weights} {extra}")
                X, before = Y, Y.copy()


def test_an_automatic_stop_that_falls_back_gives_the_same_bits_with_or_without_the_copy(
        monkeypatch):
    """The state before the crossing, kept without a copy where the kernel step only reads
    its input, is the state a copy would have kept: the automatic runs that fall back on it
    (the uniform Laplacian on this blob falls back at every seed tried), without running
    the iterations again, return the same bits either way, and those of a fixed run of the
    count chosen."""
    from meshsmooth.methods.laplacian import LaplacianSmoother

    assert LaplacianSmoother.kernel_keeps_input
    noisy = meshsmooth.add_noise(meshsmooth.models.get("blob"), sigma=0.3, seed=0)
    run = LaplacianSmoother.run
    results = {}
    for keeps in (True, False):
        monkeypatch.setattr(LaplacianSmoother, "kernel_keeps_input", keeps)
        sm = meshsmooth.smoother(noisy, "laplacian")
        reruns = []  # a fall-back on a state not kept runs the iterations again
        monkeypatch.setattr(LaplacianSmoother, "run",
                            lambda self, V=None, n=1: reruns.append(n) or run(self, V, n))
        results[keeps] = sm.run_auto(noisy.V)
        monkeypatch.setattr(LaplacianSmoother, "run", run)
        assert reruns == []
        n = sm.auto_stop.iterations
        monitor = meshsmooth.autostop.DiscrepancyMonitor(noisy, sm.auto_stop_factor,
                                                         fixed=sm.fixed)
        # it fell back: the iteration after the one chosen crossed the target
        assert monitor.displacement(sm.run(noisy.V, n + 1)) >= sm.auto_stop.target
        np.testing.assert_array_equal(results[keeps], sm.run(noisy.V, n))
    np.testing.assert_array_equal(results[True], results[False])


KEEPING = [(name, cls) for name, cls in registry.methods().items() if cls.kernel_keeps_fixed]


@pytest.mark.parametrize(("name", "cls"), KEEPING, ids=[n for n, _ in KEEPING])
def test_kernels_said_to_keep_fixed_rows_keep_them_exactly(name, cls):
    """A method whose kernels declare that they write fixed rows as they were
    (``kernel_keeps_fixed``: the engine then does not put them back) leaves the boundary, a
    set of chosen vertices and the unreferenced ones bit for bit in place, with every
    weighting and option, over a run long enough for the strided check (which takes the
    box on the way, ``kernel_bounds``)."""
    assert KEEPING and "laplacian" in dict(KEEPING)
    mesh = with_unreferenced_vertices()
    chosen = np.zeros(mesh.n_vertices, dtype=bool)
    chosen[::7] = True
    fixed = chosen | mesh.topology.boundary_vertices | ~mesh.topology.referenced_vertices
    for weights in cls.weightings or (None,):
        for extra in option_sets(cls, "volume_constraint", "freeze_weights"):
            sm = meshsmooth.smoother(mesh, name, weights=weights, fixed=chosen, **extra)
            V = sm.run(mesh.V, CHECK_STRIDE + 8)
            np.testing.assert_array_equal(V[fixed], mesh.V[fixed], err_msg=f"{weights} {extra}")
            assert np.abs(V[~fixed] - mesh.V[~fixed]).max() > 0
