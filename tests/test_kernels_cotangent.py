"""The staged cotangent pass (:mod:`meshsmooth.kernels.cotangent`): the scipy reference at
1e-12, and bit for bit a plain loop over the (vertex, face) pairs with the scalar guarded
formula, on rows wider than a chunk, on degenerate triangles and on the shared meshes."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import grid_mesh
from meshsmooth import Mesh

numba = pytest.importorskip("numba")
from numba import prange  # noqa: E402
from meshsmooth.kernels import averaging as av  # noqa: E402
from meshsmooth.kernels.connectivity import CompactTopology  # noqa: E402
from meshsmooth.kernels.cotangent import CHUNK_PAIRS  # noqa: E402
from meshsmooth.kernels.jit import kernel  # noqa: E402
from meshsmooth.operators import _ROW_SUM_FLOOR  # noqa: E402
from test_kernels import defective_mesh, rel_diff  # noqa: E402


@kernel
def _plain_pass(vf_indptr, corners, indptr, indices, movable, P, Y, lam, base, use_base, out):
    """One pair after the other, each with the guarded scalar formula (the pass as it was
    before the staged loops, which must reproduce it)."""
    for r in prange(len(indptr) - 1):
        s0 = s1 = s2 = ws = 0.0
        if movable[r]:
            was = 0.0
            for t in range(vf_indptr[r], vf_indptr[r + 1]):
                j = corners[t, 0]
                k = corners[t, 1]
                wj, wk = av.corner_weights(P, r, j, k)
                s0 += wj * Y[j, 0] + wk * Y[k, 0]
                s1 += wj * Y[j, 1] + wk * Y[k, 1]
                s2 += wj * Y[j, 2] + wk * Y[k, 2]
                ws += wj + wk
                was += abs(wj) + abs(wk)
            if was > 0 and ws <= _ROW_SUM_FLOOR * was:
                s0, s1, s2 = av._neighbour_sum(indices, indptr[r], indptr[r + 1], Y)
                ws = float(indptr[r + 1] - indptr[r])
        av._finish_row(out, r, Y, base, use_base, lam, s0, s1, s2, ws)


def plain_step(topo, P, Y, lam):
    vf_indptr, corners = topo.vertex_corners
    out = np.empty_like(Y)
    _plain_pass(vf_indptr, corners, topo.indptr, topo.indices, topo.movable, P, Y, lam, Y,
                True, out)
    return out


def fan_mesh(spokes: int, seed: int = 0) -> Mesh:
    """A bumpy cone: an apex joined to a closed ring of ``spokes`` vertices (its row has
    ``spokes`` pairs), around a second ring; some spokes nearly collinear."""
    rng = np.random.default_rng(seed)
    a = np.linspace(0, 2 * np.pi, spokes, endpoint=False)
    inner = np.stack([np.cos(a), np.sin(a), 0.1 * rng.standard_normal(spokes)], axis=1)
    outer = np.stack([2 * np.cos(a), 2 * np.sin(a), 0.1 * rng.standard_normal(spokes)], axis=1)
    V = np.vstack([[[0.0, 0.0, 0.5]], inner, outer])
    i = np.arange(spokes)
    n = (i + 1) % spokes
    F = np.vstack([np.stack([np.zeros(spokes, int), 1 + i, 1 + n], axis=1),
                   np.stack([1 + i, 1 + spokes + i, 1 + n], axis=1),
                   np.stack([1 + n, 1 + spokes + i, 1 + spokes + n], axis=1)])
    return Mesh(V, F)


def test_a_row_wider_than_a_chunk_matches_the_reference():
    spokes = 3 * CHUNK_PAIRS + 7
    mesh = fan_mesh(spokes)
    fixed = mesh.topology.boundary_vertices
    topo = CompactTopology(mesh.topology, fixed=fixed, reorder=None)
    assert np.diff(topo.vertex_corners[0]).max() > CHUNK_PAIRS
    X = topo.to_internal(mesh.V)
    got = topo.to_external(av.averaging_step(X, topo, "cotangent", 0.5))
    want = av.reference_step(mesh.V, mesh.topology, "cotangent", 0.5, fixed=fixed)
    assert rel_diff(got, want) <= 1e-12
    assert np.array_equal(got, topo.to_external(plain_step(topo, X, X, 0.5)))
    # the apex moves towards its flat ring: down, and stays on the axis
    assert got[0, 2] < mesh.V[0, 2]
    assert np.abs(got[0, :2]).max() < 0.05


@pytest.mark.parametrize("reorder", [None, "rcm-degree"])
def test_staged_loops_equal_the_plain_pair_loop_bit_for_bit(reorder):
    # degenerate triangles (zero-length edge, collinear face, fin) go through the guarded
    # formula; the weights are taken at P and applied to a different Y (the bilaplacian)
    mesh = defective_mesh()
    rng = np.random.default_rng(5)
    topo = CompactTopology(mesh.topology, fixed=mesh.topology.boundary_vertices,
                           reorder=reorder)
    P = topo.to_internal(mesh.V)
    Y = P + 0.01 * rng.standard_normal(P.shape)
    got = av.laplacian_pass(Y, topo, "cotangent", 0.7, P=P, base=Y)
    assert np.array_equal(got, plain_step(topo, P, Y, 0.7))
    same = av.laplacian_pass(P, topo, "cotangent", -0.6, base=P)
    assert np.array_equal(same, plain_step(topo, P, P, -0.6))


def test_plain_loop_matches_the_reference():
    # the loop the staged pass is compared with is itself the reference's operator
    mesh = grid_mesh(12, 9, jitter=0.3, seed=2)
    V = mesh.V.copy()
    V[:, 2] = 0.05 * np.random.default_rng(1).standard_normal(len(V))
    fixed = mesh.topology.boundary_vertices
    topo = CompactTopology(mesh.topology, fixed=fixed, reorder=None)
    X = topo.to_internal(V)
    want = av.reference_step(V, mesh.topology, "cotangent", 0.4, fixed=fixed)
    assert rel_diff(topo.to_external(plain_step(topo, X, X, 0.4)), want) <= 1e-12


@pytest.mark.shared
def test_shared_bunny_bit_for_bit(shared_mesh):
    mesh = shared_mesh("stanford-bunny.obj")
    topo = CompactTopology(mesh.topology, fixed=mesh.topology.boundary_vertices,
                           reorder="rcm-degree")
    X = topo.to_internal(mesh.V)
    assert np.array_equal(av.averaging_step(X, topo, "cotangent", 0.6307),
                          plain_step(topo, X, X, 0.6307))
