"""Mesh denoising via L0 minimization (He and Schaefer 2013): the edge operator's analytic
values, the article's schedule, planes kept exactly, and a noisy staircase made piecewise
flat again with its bends where they were."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp

import meshsmooth
from meshsmooth import Mesh
from meshsmooth.geometry import unit_face_normals
from meshsmooth.methods import l0

from conftest import grid_mesh


def hinge(theta: float) -> Mesh:
    """Edge p1 p3 = (0,0,0)-(1,0,0); face (p1, p2, p3) in z = 0 with p2 = (0.5, -1, 0), face
    (p1, p3, p4) turned up by ``theta`` about the edge from the flat p4 = (0.5, 1, 0): the
    angle between the two face normals is ``theta``."""
    V = np.array([[0.0, 0, 0], [0.5, -1, 0], [1, 0, 0],
                  [0.5, math.cos(theta), math.sin(theta)]])
    return Mesh(V, np.array([[0, 2, 3], [0, 1, 2]]))


@pytest.mark.parametrize("theta", [0.0, 0.2 * math.pi, 0.5 * math.pi, 0.75 * math.pi])
def test_edge_operator_of_a_hinge(theta):
    """Equal areas: X is the midpoint of p2 p4 and D p = X minus its projection on the edge,
    ``(0, (cos(theta) - 1) / 2, sin(theta) / 2)``: zero when flat, of length sin(theta / 2)."""
    mesh = hinge(theta)
    quads, faces = l0.edge_quads(mesh.F, mesh.topology)
    assert sorted(quads[0][[0, 2]]) == [0, 2] and sorted(quads[0][[1, 3]]) == [1, 3]
    D = l0.edge_operator(mesh.V, mesh.F, quads, faces)
    np.testing.assert_allclose(np.asarray(D.sum(axis=1)).ravel(), 0.0, atol=1e-15)
    want = np.array([0.0, (math.cos(theta) - 1) / 2, math.sin(theta) / 2])
    np.testing.assert_allclose(D @ mesh.V, [want], atol=1e-15)
    assert np.linalg.norm(D @ mesh.V) == pytest.approx(math.sin(theta / 2), abs=1e-15)


def test_edge_operator_vanishes_on_planar_meshes_and_unequal_areas():
    g = grid_mesh(6, 5, jitter=0.35, seed=1)
    R = np.linalg.qr(np.random.default_rng(2).normal(size=(3, 3)))[0]
    V = g.V @ R.T + [0.3, -1.0, 2.0]
    quads, faces = l0.edge_quads(g.F, g.topology)
    D = l0.edge_operator(V, g.F, quads, faces)
    assert len(quads) == len(g.topology.edges) - len(g.topology.boundary_edges)
    assert np.abs(D @ V).max() <= 1e-14


def test_mean_dihedral_angle_of_a_hinge_and_a_cube():
    for theta in (0.5 * math.pi, 0.8 * math.pi):
        mesh = hinge(theta)
        assert l0.mean_dihedral_angle(mesh.V, mesh.F, mesh.topology) == pytest.approx(
            theta, abs=1e-12)
    V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    box = Mesh(V, F)
    # 18 edges: 12 cube edges at 90 degrees, 6 face diagonals at 0
    assert l0.mean_dihedral_angle(box.V, box.F, box.topology) == pytest.approx(
        12 * math.pi / 2 / 18, abs=1e-12)


def test_default_schedule_is_the_article_s():
    """beta from 1e-3 by sqrt(2) while below 1e3: 40 steps; alpha = 0.1 gamma halved per
    step; past the schedule the run has ended and the positions stay."""
    mesh = grid_mesh(4, 4, jitter=0.3, seed=3)
    V = mesh.V.copy()
    V[:, 2] = np.random.default_rng(3).normal(0, 0.02, len(V))
    sm = meshsmooth.smoother(Mesh(V, mesh.F), "l0")
    assert sm.schedule_steps == l0.L0Smoother.default_iterations == 40
    betas = [sm.schedule(k)[1] for k in range(42)]
    assert betas[0] == 1e-3 and betas[39] < 1e3 <= 1e-3 * math.sqrt(2) ** 40
    assert betas[1] / betas[0] == pytest.approx(math.sqrt(2))
    assert betas[40] == betas[41] == 1e3
    assert sm.schedule(0)[0] == pytest.approx(0.1 * sm.gamma)
    assert sm.schedule(3)[0] == pytest.approx(0.1 * sm.gamma / 8)
    assert sm.lam == pytest.approx(0.2 * sm.mesh.mean_edge_length**2 * sm.gamma)
    states = list(sm.iterate(sm.mesh.V, 43))
    assert np.abs(states[39] - states[38]).max() > 0
    for later in states[40:]:
        np.testing.assert_array_equal(later, states[39])


@pytest.mark.parametrize("fix_boundary", [True, False])
def test_a_plane_stays_the_plane(fix_boundary):
    """D vanishes on a plane (and the mean dihedral angle, so lambda and alpha, with it): a
    plane is a fixed point, to round-off."""
    g = grid_mesh(9, 7, jitter=0.3, seed=4)
    n = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    V = g.V.copy()
    V[:, 2] = (0.7 - n[0] * V[:, 0] - n[1] * V[:, 1]) / n[2]
    out = meshsmooth.smooth(Mesh(V, g.F), method="l0", iterations=40, fix_boundary=fix_boundary)
    assert np.abs(out.V @ n - 0.7).max() <= 1e-12
    assert np.abs(out.V - V).max() <= 1e-12


def staircase(noise: float, seed: int):
    """A height field on a 20 x 20 grid of [0, 1]^2: z = 0, 0.25, 0.5 on three steps (risers
    one cell wide at x in [0.5, 0.55] and [0.75, 0.8]), Gaussian noise of ``noise`` mean edge
    lengths on z."""
    g = grid_mesh(20, 20)
    V = g.V.copy()
    V[:, 2] = 0.25 * (V[:, 0] > 0.5 + 1e-9) + 0.25 * (V[:, 0] > 0.75 + 1e-9)
    clean = Mesh(V.copy(), g.F)
    V[:, 2] += np.random.default_rng(seed).normal(0, noise * g.mean_edge_length, len(V))
    return clean, Mesh(V, g.F)


def bent_edges(mesh: Mesh, V: np.ndarray, degrees: float = 1.0) -> np.ndarray:
    """Indices (into the interior edges) of the edges whose faces' normals differ by more
    than ``degrees``."""
    N, _ = unit_face_normals(V, mesh.F)
    _, pairs = mesh.topology.interior_edges
    cos = np.einsum("ij,ij->i", N[pairs[:, 0] // 3], N[pairs[:, 1] // 3])
    return np.flatnonzero(cos < math.cos(math.radians(degrees)))


@pytest.mark.parametrize("seed", [1, 2])
def test_noisy_staircase_becomes_piecewise_flat(seed):
    """The article's claim: the result is piecewise flat, bent only where the clean steps
    bend. With noise of 0.1 mean edge lengths more than 90 % of the edges are bent; after the
    default run the bent edges are those of the clean staircase (to a few), and the treads
    are level."""
    clean, noisy = staircase(0.1, seed)
    want = bent_edges(clean, clean.V)
    assert len(bent_edges(noisy, noisy.V)) > 0.9 * len(noisy.topology.interior_edges[0])
    out = meshsmooth.smooth(noisy, method="l0", iterations=l0.L0Smoother.default_iterations,
                            fix_boundary=False)
    got = bent_edges(out, out.V)
    assert len(np.setxor1d(got, want)) <= 4, (len(got), len(want))
    N, _ = unit_face_normals(out.V, out.F)
    x = clean.V[clean.F, 0]
    tread = ((x <= 0.5 + 1e-9).all(1) | ((x >= 0.55 - 1e-9) & (x <= 0.75 + 1e-9)).all(1)
             | (x >= 0.8 - 1e-9).all(1))
    assert np.degrees(np.arccos(N[tread, 2])).max() < 3.0


def test_step_continues_the_run_of_its_input_or_starts_one():
    clean, noisy = staircase(0.1, 3)
    sm = meshsmooth.smoother(noisy, "l0")
    run = list(sm.iterate(noisy.V, 3))
    fresh = meshsmooth.smoother(noisy, "l0")
    X = noisy.V
    for want in run:
        X = fresh.step(X)
        np.testing.assert_array_equal(X, want)
    # other positions start a new run: its first step (beta0, p* = those positions)
    other = run[1] + 1e-3 * clean.V
    again = meshsmooth.smoother(noisy, "l0")
    np.testing.assert_array_equal(fresh.step(other), next(again.iterate(other, 1)))
    # the third step of the run differs from a first step from the second result
    first_from_second = meshsmooth.smoother(noisy, "l0").step(run[1])
    assert np.abs(first_from_second - run[2]).max() > 1e-9


def test_system_on_its_pattern_matches_the_sparse_products():
    """L0System's matrix and right-hand side against the scipy.sparse assembly
    ``(I + alpha R^T R + beta D^T D)[free][:, free]`` with the fixed vertices' coupling moved
    to the right-hand side."""
    from meshsmooth.methods.l0_system import L0System

    g = grid_mesh(7, 6, jitter=0.3, seed=5)
    rng = np.random.default_rng(5)
    V = g.V + rng.normal(0, 0.05, g.V.shape)
    start = V + rng.normal(0, 0.01, V.shape)
    quads, faces = l0.edge_quads(g.F, g.topology)
    free = ~g.topology.boundary_vertices
    free[3] = False                                  # an interior fixed vertex too
    alpha, beta = 0.3, 7.0
    D = l0.edge_operator(V, g.F, quads, faces)
    R = l0.regularizer(quads, len(V))
    M = (sp.identity(len(V)) + alpha * (R.T @ R) + beta * (D.T @ D)).tocsr()
    delta = (D @ V) * (rng.random((len(quads), 1)) > 0.5)
    fixed_part = np.where(free[:, None], 0.0, V)
    want_rhs = (start + beta * (D.T @ delta) - M @ fixed_part)[free]
    system = L0System(quads, free)
    coef = l0.edge_coefficients(V, g.F, quads, faces)
    A = system.matrix(coef, alpha, beta)
    want = M[free][:, free]
    assert abs(A - want).max() <= 1e-12 * abs(want).max()
    np.testing.assert_allclose(system.right_hand_side(start, V, coef, delta, alpha, beta),
                               want_rhs, rtol=0, atol=1e-12 * np.abs(want_rhs).max())


@pytest.mark.parametrize("fix_boundary", [False, True])
def test_run_with_a_reused_factor_matches_direct_solves(fix_boundary):
    """The solver of a run (an earlier step's factor preconditioning CG, the system summed on
    its fixed pattern) against the direct solve of each step's system assembled by sparse
    products from the same positions (the reference): equal to round-off, with fewer
    factorizations than steps."""
    clean, noisy = staircase(0.1, 4)
    sm = meshsmooth.smoother(noisy, "l0", fix_boundary=fix_boundary)
    n = l0.L0Smoother.default_iterations
    states = list(sm.iterate(noisy.V, n))
    reuse = sm.run_solver
    assert reuse.factorizations < n // 2
    X, start = noisy.V, noisy.V
    for k, got in enumerate(states):
        want = sm.solve_step(X, start, k)
        want[sm.fixed] = X[sm.fixed]
        assert np.abs(got - want).max() <= 1e-9 * np.abs(want).max(), k
        X = got
