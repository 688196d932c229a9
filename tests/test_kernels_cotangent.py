"""The windowed cotangent pass (:mod:`meshsmooth.kernels.cotangent`): the face formula against
analytic values and the numpy reference, the pass against the scipy reference at 1e-12 and
bit for bit against a plain loop that computes each (vertex, face) pair's weights from the
face alone, whatever the window, the thread split and the numbering; on rows wider than a
chunk, on degenerate triangles and on the shared meshes."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import grid_mesh
from meshsmooth import Mesh
from meshsmooth.operators import corner_cotangents

numba = pytest.importorskip("numba")
from numba import prange  # noqa: E402
from meshsmooth.kernels import averaging as av  # noqa: E402
from meshsmooth.kernels.connectivity import CompactTopology  # noqa: E402
from meshsmooth.kernels.cotangent import (CHUNK_FACES, FaceWindow,  # noqa: E402
                                          cotangent_pass, face_half_cotangents)
from meshsmooth.kernels.jit import kernel, serial_kernel  # noqa: E402
from meshsmooth.operators import _ROW_SUM_FLOOR  # noqa: E402
from test_kernels import defective_mesh, rel_diff  # noqa: E402


@serial_kernel
def _half_cotangents_of(P, faces, out):
    for f in range(len(faces)):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        h = face_half_cotangents(P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2],
                                 P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2])
        out[f, 0], out[f, 1], out[f, 2] = h


def half_cotangents(P, F):
    out = np.empty((len(F), 3))
    _half_cotangents_of(np.asarray(P, dtype=np.float64), np.asarray(F, dtype=np.int64), out)
    return out


@kernel
def _plain_pass(vf_indptr, vf, faces, indptr, indices, movable, P, Y, lam, base, use_base,
                out):
    """One pair after the other in face order, each face's half cotangents computed with
    the scalar formula at its first corner (what the windowed pass must reproduce)."""
    for r in prange(len(indptr) - 1):
        s0 = s1 = s2 = ws = 0.0
        if movable[r]:
            was = 0.0
            for t in range(vf_indptr[r], vf_indptr[r + 1]):
                f = vf[t]
                a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
                h0, h1, h2 = face_half_cotangents(
                    P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2],
                    P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2])
                if a == r:  # j, k: the next two corners; w_rj is the half cot at k
                    j, k, wj, wk = b, c, h2, h1
                elif b == r:
                    j, k, wj, wk = c, a, h0, h2
                else:
                    j, k, wj, wk = a, b, h1, h0
                s0 += wj * Y[j, 0] + wk * Y[k, 0]
                s1 += wj * Y[j, 1] + wk * Y[k, 1]
                s2 += wj * Y[j, 2] + wk * Y[k, 2]
                ws += wj + wk
                was += abs(wj) + abs(wk)
            if was > 0 and ws <= _ROW_SUM_FLOOR * was:
                s0, s1, s2 = av._neighbour_sum(indices, indptr[r], indptr[r + 1], Y)
                ws = float(indptr[r + 1] - indptr[r])
        av._finish_row(out, r, Y, base, use_base, lam, s0, s1, s2, ws)


def plain_pass(topo, P, Y, lam, base=None):
    vf_indptr, vf = topo.vertex_faces
    out = np.empty_like(Y)
    _plain_pass(vf_indptr, vf, topo.faces, topo.indptr, topo.indices, topo.movable, P, Y,
                lam, Y if base is None else base, base is not None, out)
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


def bumpy_grid(nx, ny, seed=2):
    mesh = grid_mesh(nx, ny, jitter=0.3, seed=seed)
    V = mesh.V.copy()
    V[:, 2] = 0.05 * np.random.default_rng(seed).standard_normal(len(V))
    return Mesh(V, mesh.F)


# -- the face formula -----------------------------------------------------------------------
def test_half_cotangents_of_known_triangles():
    s3 = np.sqrt(3.0)
    P = np.array([[0, 0, 0], [1, 0, 0], [0.5, s3 / 2, 0],  # equilateral: cot 60 = 1/sqrt3
                  [0, 0, 0], [1, 0, 0], [0, 1, 0],  # right angle at corner 0, then 45, 45
                  [0, 0, 0], [s3, 0, 0], [0, 1, 0]], dtype=float)  # 90, 30, 60 degrees
    h = half_cotangents(P, np.arange(9).reshape(3, 3))
    want = 0.5 * np.array([[1 / s3] * 3, [0.0, 1.0, 1.0], [0.0, s3, 1 / s3]])
    np.testing.assert_allclose(h, want, rtol=1e-14, atol=1e-15)


def test_half_cotangents_satisfy_the_triangle_identity_and_match_the_numpy_reference():
    # cot A cot B + cot B cot C + cot C cot A = 1 for the angles of any triangle; each
    # corner as the numpy reference computes it (from the edges at that corner), to
    # round-off, and the same whichever corner comes first
    rng = np.random.default_rng(3)
    P = rng.standard_normal((300, 3))
    F = np.arange(300).reshape(100, 3)
    cot = 2 * half_cotangents(P, F)
    identity = cot[:, 0] * cot[:, 1] + cot[:, 1] * cot[:, 2] + cot[:, 2] * cot[:, 0]
    np.testing.assert_allclose(identity, 1.0, rtol=1e-9)
    ref = corner_cotangents(P, F)
    np.testing.assert_allclose(cot, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    rotated = 2 * half_cotangents(P, F[:, [1, 2, 0]])
    np.testing.assert_allclose(rotated[:, [2, 0, 1]], cot, rtol=1e-10,
                               atol=1e-12 * np.abs(ref).max())


def test_degenerate_faces_get_the_floored_cotangents_of_the_reference():
    mesh = defective_mesh()  # a zero-length edge, a collinear face
    got = 2 * half_cotangents(mesh.V, mesh.F)
    ref = corner_cotangents(mesh.V, mesh.F)
    assert np.isfinite(got).all()
    assert np.abs(got).max() > 1e6  # the floored corners are there
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)


# -- the pass -------------------------------------------------------------------------------
def test_a_row_wider_than_a_chunk_matches_the_reference():
    spokes = 3 * CHUNK_FACES + 7
    mesh = fan_mesh(spokes)
    fixed = mesh.topology.boundary_vertices
    topo = CompactTopology(mesh.topology, fixed=fixed, reorder=None)
    assert np.diff(topo.vertex_faces[0]).max() > CHUNK_FACES
    X = topo.to_internal(mesh.V)
    got = topo.to_external(av.averaging_step(X, topo, "cotangent", 0.5))
    want = av.reference_step(mesh.V, mesh.topology, "cotangent", 0.5, fixed=fixed)
    assert rel_diff(got, want) <= 1e-12
    assert np.array_equal(got, topo.to_external(plain_pass(topo, X, X, 0.5, X)))
    # the apex moves towards its flat ring: down, and stays on the axis
    assert got[0, 2] < mesh.V[0, 2]
    assert np.abs(got[0, :2]).max() < 0.05


@pytest.mark.parametrize("reorder", [None, "bfs", "rcm-degree"])
@pytest.mark.parametrize("windowed", [True, False])
def test_the_pass_equals_the_plain_loop_bit_for_bit(reorder, windowed):
    # degenerate triangles (zero-length edge, collinear face, fin) go through the guarded
    # formula; the weights are taken at P and applied to a different Y (the bilaplacian);
    # every split of the rows into runs gives the same bits
    mesh = defective_mesh()
    rng = np.random.default_rng(5)
    topo = CompactTopology(mesh.topology, fixed=mesh.topology.boundary_vertices,
                           reorder=reorder)
    window = FaceWindow(topo, windowed=windowed)
    P = topo.to_internal(mesh.V)
    Y = P + 0.01 * rng.standard_normal(P.shape)
    want = plain_pass(topo, P, Y, 0.7, Y)
    for segments in (1, 2, 3, 7):
        got = cotangent_pass(Y, topo, P, 0.7, Y, True, np.empty_like(Y), window=window,
                             segments=segments)
        assert np.array_equal(got, want)
    got = cotangent_pass(Y, topo, P, -0.6, Y, False, np.empty_like(Y), window=window)
    assert np.array_equal(got, plain_pass(topo, P, Y, -0.6))


def test_the_numbering_changes_no_bit():
    mesh = bumpy_grid(30, 24)
    fixed = mesh.topology.boundary_vertices
    results = []
    for reorder in (None, "bfs", "rcm", "rcm-degree"):
        topo = CompactTopology(mesh.topology, fixed=fixed, reorder=reorder)
        X = topo.to_internal(mesh.V)
        results.append(topo.to_external(av.averaging_step(X, topo, "cotangent", 0.6)))
    for other in results[1:]:
        assert np.array_equal(other, results[0])
    want = av.reference_step(mesh.V, mesh.topology, "cotangent", 0.6, fixed=fixed)
    assert rel_diff(results[0], want) <= 1e-12


def test_plain_loop_matches_the_reference():
    # the loop the pass is compared with is itself the reference's operator
    mesh = bumpy_grid(12, 9)
    fixed = mesh.topology.boundary_vertices
    topo = CompactTopology(mesh.topology, fixed=fixed, reorder=None)
    X = topo.to_internal(mesh.V)
    want = av.reference_step(mesh.V, mesh.topology, "cotangent", 0.4, fixed=fixed)
    assert rel_diff(topo.to_external(plain_pass(topo, X, X, 0.4, X)), want) <= 1e-12


def test_the_window_holds_the_faces_each_chunk_reads():
    # on a renumbered grid the window is a small share of the faces (the default pass is
    # windowed); in the input numbering of a mesh whose new vertices were appended, every
    # face is computed first
    mesh = bumpy_grid(120, 100)
    topo = CompactTopology(mesh.topology, reorder="bfs")
    w = topo.face_window
    assert w.windowed and w.width < len(mesh.F) / 16
    owners = w.faces.min(axis=1)
    assert np.all(np.diff(owners.astype(np.int64)) >= 0)
    assert np.array_equal(np.bincount(owners, minlength=topo.n_vertices),
                          np.diff(w.owner_ptr))
    # the faces themselves, each with its corners in their order
    assert np.array_equal(np.unique(w.faces, axis=0), np.unique(topo.faces, axis=0))
    X = topo.to_internal(mesh.V)
    got = av.averaging_step(X, topo, "cotangent", 0.5)
    assert np.array_equal(got, plain_pass(topo, X, X, 0.5, X))
    shuffled = np.random.default_rng(0).permutation(topo.n_vertices)
    V = np.empty_like(mesh.V)
    V[shuffled] = mesh.V
    scattered = Mesh(V, shuffled[mesh.F])
    t2 = CompactTopology(scattered.topology, reorder=None)
    assert not t2.face_window.windowed
    got2 = t2.to_external(av.averaging_step(t2.to_internal(V), t2, "cotangent", 0.5))
    assert np.array_equal(got2[shuffled], topo.to_external(got))


@pytest.mark.shared
@pytest.mark.parametrize("reorder", ["bfs", "rcm-degree"])
def test_shared_bunny_bit_for_bit(shared_mesh, reorder):
    # breadth-first: a window of 2 % of the faces; RCM with blocks sorted by degree moves
    # rows within blocks of 4096, a window of a quarter of this mesh: all faces first
    mesh = shared_mesh("stanford-bunny.obj")
    topo = CompactTopology(mesh.topology, fixed=mesh.topology.boundary_vertices,
                           reorder=reorder)
    assert topo.face_window.windowed == (reorder == "bfs")
    X = topo.to_internal(mesh.V)
    assert np.array_equal(av.averaging_step(X, topo, "cotangent", 0.6307),
                          plain_pass(topo, X, X, 0.6307, X))
