"""The smoothing methods run on the kernels; each agrees with its scipy.sparse reference
(``Smoother.reference_step``) to a relative difference of 1e-12, iteration after iteration,
on shared meshes and on meshes with boundaries, degenerate faces and unreferenced vertices."""

from __future__ import annotations

import numpy as np
import pytest

import meshsmooth
from conftest import grid_mesh
from test_kernels import bumpy, defective_mesh, rel_diff

RTOL = 1e-12
EXPLICIT = [(m, w) for m in ("laplacian", "taubin", "bilaplacian")
            for w in ("uniform", "inverse-distance", "cotangent")]


def reference_iterates(sm, V, n):
    out = []
    X = np.array(V)
    for _ in range(n):
        Y = sm.reference_step(X)
        Y[sm.fixed] = X[sm.fixed]
        out.append(Y)
        X = Y
    return out


def assert_matches(sm, V, n=3, rtol=RTOL):
    got = list(sm.iterate(V, n))
    want = reference_iterates(sm, V, n)
    for t, (a, b) in enumerate(zip(got, want), 1):
        assert np.isfinite(a).all()
        assert rel_diff(a, b) <= rtol, (sm.name, sm.weights, t, rel_diff(a, b))
        assert np.array_equal(a[sm.fixed], np.asarray(V)[sm.fixed])
    single = sm.step(V)
    assert np.array_equal(single, got[0])


@pytest.mark.parametrize(("method", "weights"), EXPLICIT)
@pytest.mark.parametrize("freeze", [False, True])
def test_explicit_methods_small_meshes(method, weights, freeze):
    for mesh in (grid_mesh(8, 9, jitter=0.3, seed=1), defective_mesh()):
        sm = meshsmooth.smoother(mesh, method, weights=weights, freeze_weights=freeze)
        assert_matches(sm, bumpy(mesh, seed=2))


@pytest.mark.shared
@pytest.mark.parametrize(("method", "weights"), EXPLICIT)
def test_explicit_methods_shared_meshes(shared_mesh, method, weights):
    for name in ("fandisk.obj", "stanford-bunny.obj"):
        mesh = shared_mesh(name)
        sm = meshsmooth.smoother(mesh, method, weights=weights)
        assert_matches(sm, bumpy(mesh, seed=3), n=2)


def solver_rtol(sm, V) -> float:
    """1e-12, or more where the system is so ill-conditioned that two backward-stable direct
    solvers (Cholesky and LU) can only agree to about ``cond * eps``."""
    from meshsmooth.methods.mcf import mcf_operators, mcf_system

    P = sm.mesh.V if sm.params["freeze_operator"] else V
    K, M = mcf_operators(P, sm.mesh.F, mass=sm.params["mass"])
    cond = np.linalg.cond(mcf_system(K, M, sm.time_step, sm.free).toarray())
    return max(RTOL, 10 * cond * np.finfo(float).eps)


@pytest.mark.parametrize("mass", ["voronoi", "barycentric"])
@pytest.mark.parametrize("freeze", [False, True])
def test_mcf_small_meshes(mass, freeze):
    # frozen on the defective mesh: its exactly degenerate faces get floored masses and a
    # condition number of about 3e7
    for mesh in (grid_mesh(8, 9, jitter=0.3, seed=1), defective_mesh()):
        sm = meshsmooth.smoother(mesh, "mcf", mass=mass, freeze_operator=freeze)
        V = bumpy(mesh, seed=4)
        assert_matches(sm, V, n=2, rtol=solver_rtol(sm, V))


def test_mcf_preserve_volume_on_a_closed_mesh():
    mesh = meshsmooth.models.icosphere(2)
    sm = meshsmooth.smoother(mesh, "mcf", preserve_volume=True, dt=2.0)
    assert_matches(sm, bumpy(mesh, seed=5), n=2)


@pytest.mark.shared
def test_mcf_shared_mesh(shared_mesh):
    mesh = shared_mesh("stanford-bunny.obj")
    sm = meshsmooth.smoother(mesh, "mcf")
    assert_matches(sm, bumpy(mesh, seed=6), n=2)


def test_unstable_step_raises_with_the_iteration():
    mesh = grid_mesh(6, 6, jitter=0.2, seed=7)
    sm = meshsmooth.smoother(mesh, "laplacian", lam=1e308, allow_unstable=True)
    with pytest.raises(meshsmooth.methods.SmoothingError,
                       match=r"laplacian \(uniform\): diverged at iteration 1: .*; stable "
                             r"range: 0 < lam <= 1"):
        list(sm.iterate(bumpy(mesh, seed=8), 3))


@pytest.mark.parametrize("fix_boundary", [True, False])
def test_normal_mean_one_iteration_small_meshes(fix_boundary):
    for mesh in (grid_mesh(8, 9, jitter=0.3, seed=1), defective_mesh()):
        V = bumpy(mesh, seed=9)
        V[:, 2] += 0.3 * np.sin(4 * V[:, 0])  # not planar: a real fit
        sm = meshsmooth.smoother(mesh, "normal-mean", cg_steps=10, fix_boundary=fix_boundary)
        assert_matches(sm, V, n=1)


@pytest.mark.shared
@pytest.mark.parametrize(("cg_steps", "rtol"), [(10, RTOL), (50, 1e-10)])
def test_normal_mean_shared_mesh(shared_mesh, cg_steps, rtol):
    # the fit is nonconvex and amplifies round-off: with the default 50 CG steps the kernel
    # and reference iterations (summing in different orders) agree to about 5e-12
    mesh = shared_mesh("pairs/Fandisk0.3/noisy.obj")
    sm = meshsmooth.smoother(mesh, "normal-mean", cg_steps=cg_steps)
    assert_matches(sm, mesh.V, n=1, rtol=rtol)


def test_normal_mean_pieces_match_reference():
    from meshsmooth.kernels.connectivity import CompactTopology
    from meshsmooth.kernels.normals import NormalFilterKernels
    from meshsmooth.methods import normal_filter as nf

    mesh = defective_mesh()
    V = bumpy(mesh, seed=10)
    topo = CompactTopology(mesh.topology, fixed=mesh.topology.boundary_vertices)
    kern = NormalFilterKernels(topo)
    X = topo.to_internal(V)
    m_ref = nf.mean_face_normals(V, mesh.F, nf.face_ring_matrix(mesh.topology))
    m = kern.mean_face_normals(X)
    assert rel_diff(m, m_ref[topo.face_order]) <= RTOL
    ops = nf.EdgeOperators(mesh.F, mesh.n_vertices)
    G_ref = nf.fit_gradient(V, m_ref, ops)
    G_ref[mesh.topology.boundary_vertices] = 0.0
    G = topo.to_external(kern.fit_gradient(X, m)[0])
    assert rel_diff(G, G_ref) <= RTOL
    D = -G_ref
    t_max = 0.5 * mesh.mean_edge_length / np.abs(D).max()
    t_ref = nf.line_minimum(V, m_ref, D, ops, t_max)
    t = nf.line_search(kern.line_derivatives(X, topo.to_internal(D), m), t_max)
    assert 0 < t_ref <= t_max
    assert abs(t - t_ref) <= 1e-9 * t_max  # both stop within the line search's 1e-12 tolerances


@pytest.mark.parametrize(("method", "weights"), [("taubin", "uniform"), ("taubin", "cotangent"),
                                               ("mcf", None), ("normal-mean", None),
                                               ("windowed-sinc", None), ("two-step", None)])
def test_thread_count_changes_no_bit(method, weights, monkeypatch):
    import numba

    from meshsmooth.kernels import jit

    monkeypatch.setattr(jit, "SERIAL_BELOW", 0)
    monkeypatch.setattr(jit, "ADAPT_THREADS", False)
    mesh = grid_mesh(100, 90, jitter=0.3, seed=11)
    assert mesh.n_vertices > 2 * jit.BLOCK  # the uniform passes split the rows by blocks
    V = bumpy(mesh, seed=12)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = meshsmooth.smoother(mesh, method, weights=weights).run(V, 2)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = meshsmooth.smoother(mesh, method, weights=weights).run(V, 2)
    finally:
        numba.set_num_threads(before)
    assert np.array_equal(one, many)


@pytest.mark.parametrize(("method", "weights"), EXPLICIT)
@pytest.mark.parametrize("freeze", [False, True])
def test_run_iterate_and_step_agree_on_a_mesh_of_several_blocks(method, weights, freeze):
    # the iterations reuse two position buffers (Taubin writes its mu step over its input):
    # every yielded array must stay as it was, and run/iterate/step must agree bit for bit
    from meshsmooth.kernels import jit

    mesh = grid_mesh(100, 90, jitter=0.3, seed=13)
    assert mesh.n_vertices > 2 * jit.BLOCK
    V = bumpy(mesh, seed=14)
    keep = V.copy()
    sm = meshsmooth.smoother(mesh, method, weights=weights, freeze_weights=freeze)
    states = list(sm.iterate(V, 4))
    copies = [s.copy() for s in states]
    X = V
    for s, c in zip(states, copies):
        assert np.array_equal(s, c)
        X = sm.step(X)
        assert np.array_equal(X, s)
    assert np.array_equal(sm.run(V, 4), states[-1])
    assert np.array_equal(V, keep)
    zero = sm.run(V, 0)
    assert np.array_equal(zero, V) and not np.shares_memory(zero, V)


@pytest.mark.parametrize("method", ["laplacian", "taubin", "bilaplacian"])
def test_non_finite_input_names_the_original_vertex(method):
    from meshsmooth.errors import MeshValidationError

    mesh = grid_mesh(100, 90, jitter=0.3, seed=15)
    sm = meshsmooth.smoother(mesh, method)
    V = bumpy(mesh, seed=16)
    V[1234, 2] = np.inf
    sm._plan(None)  # the numbering of a series of steps
    assert sm._topo.rank[1234] != 1234  # renumbered inside: the message must not say so
    for call in (lambda: sm.run(V, 3), lambda: sm.run(V, 0), lambda: next(sm.iterate(V, 2))):
        with pytest.raises(MeshValidationError, match=r"^vertex 1234 has a non-finite"):
            call()


def kernel_variants():
    """Every registered method with both a kernel and a numpy reference, with each of its
    weightings: a new kernel method is tested here without editing this file."""
    from meshsmooth.methods import registry

    return [(name, w) for name, cls in registry.methods().items()
            if cls.has_kernel() and cls.has_reference() for w in (cls.weightings or (None,))]


@pytest.mark.parametrize(("method", "weights"), kernel_variants())
def test_every_kernel_method_agrees_with_its_reference_step(method, weights):
    # default parameters, one iteration, on a mesh with a boundary and on one with
    # degenerate faces and unreferenced vertices. One: a nonconvex fit amplifies the
    # round-off of summing in another order from iteration to iteration (normal-mean on the
    # defective mesh: 5e-13 after one iteration, 1e-4 after two); 1e-10 allows for the
    # conditioning of implicit solves, and is far below what a wrong kernel gives
    # the volume constraint needs a closed mesh: these open ones run without it (the
    # constrained kernels have their own tests in test_kernels_peer_filters.py)
    cls = meshsmooth.methods.registry.get(method)
    params = {"volume_constraint": False} if "volume_constraint" in cls.parameter_names() else {}
    for mesh in (grid_mesh(8, 9, jitter=0.3, seed=1), defective_mesh()):
        sm = meshsmooth.smoother(mesh, method, weights=weights, **params)
        V = bumpy(mesh, seed=12)
        V[:, 2] += 0.3 * np.sin(4 * V[:, 0])  # not planar: every method moves it
        assert_matches(sm, V, n=1, rtol=1e-10)


def test_the_registry_test_covers_the_papers_kernel_methods():
    assert {m for m, _ in kernel_variants()} >= {"laplacian", "taubin", "bilaplacian", "mcf",
                                                  "normal-mean"}


@pytest.mark.parametrize("fix_boundary", [True, False])
@pytest.mark.parametrize("normalize", [True, False])
def test_windowed_sinc_small_meshes(fix_boundary, normalize):
    for mesh in (grid_mesh(8, 9, jitter=0.3, seed=1), defective_mesh()):
        for degree in (1, 2, 20):
            sm = meshsmooth.smoother(mesh, "windowed-sinc", fix_boundary=fix_boundary,
                                     normalize=normalize, degree=degree, window="hamming")
            assert_matches(sm, bumpy(mesh, seed=17))


@pytest.mark.shared
def test_windowed_sinc_shared_mesh(shared_mesh):
    mesh = shared_mesh("stanford-bunny.obj")
    for fix_boundary in (True, False):
        sm = meshsmooth.smoother(mesh, "windowed-sinc", fix_boundary=fix_boundary)
        assert_matches(sm, bumpy(mesh, seed=18), n=2)


@pytest.mark.parametrize("fix_boundary", [True, False])
@pytest.mark.parametrize("ring", ["full", "meshlab"])
def test_two_step_small_meshes(fix_boundary, ring):
    for mesh in (grid_mesh(8, 9, jitter=0.3, seed=1), defective_mesh()):
        sm = meshsmooth.smoother(mesh, "two-step", fix_boundary=fix_boundary, ring=ring)
        assert_matches(sm, bumpy(mesh, seed=21))


@pytest.mark.shared
def test_two_step_shared_mesh(shared_mesh):
    mesh = shared_mesh("stanford-bunny.obj")
    sm = meshsmooth.smoother(mesh, "two-step")
    # 40 passes per iteration (20 renormalized normal means, 20 fits) on heavy noise: the
    # kernel and the reference, summing in different orders, drift apart to about 1e-12
    assert_matches(sm, bumpy(mesh, seed=22), n=2, rtol=1e-11)


#: The peer filters, numbered by the same rule as the uniform explicit filters.
RENUMBERED_PEERS = [(m, None) for m in ("hc-laplacian", "simple", "laplacian-scale-dependent")]


@pytest.mark.parametrize(("method", "weights"), EXPLICIT + RENUMBERED_PEERS)
def test_the_renumbering_rule_changes_no_bit(method, weights):
    # a first call of few iterations keeps the input numbering, a longer one numbers the
    # vertices breadth-first, a series of steps (or a long run) by RCM: the results must not
    # tell which
    from meshsmooth.methods.laplacian import RCM_AFTER, RENUMBER_AFTER, reordering

    mesh = grid_mesh(100, 90, jitter=0.3, seed=17)
    V = bumpy(mesh, seed=18)
    few = meshsmooth.smoother(mesh, method, weights=weights)
    short = few.run(V, 1)
    rule = few._reordering_weights()  # a peer filter's: the uniform one
    assert rule == (weights or "uniform")
    assert 1 < RENUMBER_AFTER[rule] and few._topo.reorder is None
    passes = few.passes_per_iteration  # the rule counts passes: two per Taubin iteration
    n = -(-2 * RENUMBER_AFTER[rule] // passes)
    many = meshsmooth.smoother(mesh, method, weights=weights)
    long = many.run(V, n)
    assert many._topo.reorder == "bfs" and not np.array_equal(many._topo.order,
                                                              np.arange(len(V)))
    k = -(-2 * RCM_AFTER[rule] // passes)  # (recomputed cotangent weights diverge
    assert reordering(rule, k, passes=passes) == "rcm-degree"  # on this grid by then)
    assert reordering(rule, k - 1, passes=passes) == "bfs"
    stepped = meshsmooth.smoother(mesh, method, weights=weights)
    X = stepped.step(V)
    assert stepped._topo.reorder == "rcm-degree"
    assert np.array_equal(short, X)
    assert np.array_equal(few.run(V, n), long)
    assert np.array_equal(list(few.iterate(V, 1))[-1], short)


@pytest.mark.parametrize(("method", "weights"), [("laplacian", "uniform"),
                                                 ("laplacian", "cotangent")])
def test_a_volume_constraint_changes_no_bit_with_the_numbering(method, weights):
    # the enclosed volume is summed over the faces in their input order, whatever the
    # kernels' vertex numbering: a first call of 2 iterations (input numbering), of many
    # (renumbered) and a series of steps (RCM) give the same bits
    mesh = meshsmooth.models.icosphere(4)
    V = bumpy(mesh, seed=31)
    results, orders = [], []
    for first in (2, 30, None):
        sm = meshsmooth.smoother(mesh, method, weights=weights, volume_constraint=True)
        if first is None:
            sm.step(V)
        else:
            sm.run(V, first)
        orders.append(sm._topo.reorder)
        results.append(sm.run(V, 3))
    assert orders == [None, "bfs", "rcm-degree"]  # every numbering was taken
    for other in results[1:]:
        np.testing.assert_array_equal(other, results[0])


def test_mutable_diffusion_keeps_one_numbering_whatever_the_first_call():
    # its mean rate sums over the vertices in the kernels' order: a short first call, a long
    # one and a series of steps all number by RCM, and give the same bits
    mesh = meshsmooth.models.icosphere(4)
    V = bumpy(mesh, seed=32)
    results = []
    for first in (2, 30, None):
        sm = meshsmooth.smoother(mesh, "mutable-diffusion")
        if first is None:
            sm.step(V)
        else:
            sm.run(V, first)
        assert sm._topo.reorder == "rcm-degree"
        results.append(sm.run(V, 3))
    for other in results[1:]:
        np.testing.assert_array_equal(other, results[0])


def test_frozen_weights_are_numbered_by_their_own_rule():
    # a frozen pass reads one stored weight per half-edge and no faces: a 2-iteration
    # cotangent call renumbers when the weights are recomputed, not when frozen; frozen
    # weights renumber from RENUMBER_AFTER["frozen"] iterations (their face tables with
    # them), later than uniform ones
    from meshsmooth.methods.laplacian import RENUMBER_AFTER

    mesh = meshsmooth.models.icosphere(3)
    V = bumpy(mesh, seed=33)
    assert RENUMBER_AFTER["cotangent"] <= 2 < RENUMBER_AFTER["uniform"] < RENUMBER_AFTER["frozen"]
    orders = {}
    k = RENUMBER_AFTER["frozen"]
    for weights, frozen, n in (("cotangent", False, 2), ("cotangent", True, 2),
                               ("cotangent", True, k - 1), ("cotangent", True, k),
                               ("inverse-distance", True, k), ("uniform", True, k - 1)):
        sm = meshsmooth.smoother(mesh, "taubin", weights=weights, freeze_weights=frozen)
        sm.run(V, n)
        orders[weights, frozen, n] = sm._topo.reorder
    assert orders == {("cotangent", False, 2): "bfs", ("cotangent", True, 2): None,
                      ("cotangent", True, k - 1): None, ("cotangent", True, k): "bfs",
                      ("inverse-distance", True, k): "bfs", ("uniform", True, k - 1): "bfs"}
