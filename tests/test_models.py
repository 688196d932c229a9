"""Built-in models: closed, manifold, connected, outward oriented, deterministic."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from meshsmooth import geometry, models

BUILDERS = {"sphere": lambda: models.icosphere(4), "cad-part": models.cad_part, "blob": models.blob,
            "remeshed": models.remeshed, "small-sphere": lambda: models.icosphere(3),
            "irregular-bunny": models.irregular_bunny}


@pytest.fixture(scope="module", params=models.names())
def model(request):
    return request.param, models.get(request.param)


def test_names_and_builders_agree():
    assert models.names() == ["sphere", "cad-part", "blob", "remeshed", "small-sphere",
                              "irregular-bunny"] \
        == list(BUILDERS)
    assert set(models.describe()) == set(models.names())


def test_closed_manifold_single_component(model):
    name, m = model
    t = m.topology
    assert len(t.boundary_edges) == 0 and len(t.non_manifold_edges) == 0
    assert (t.edge_face_counts == 2).all()
    assert t.n_components == 1
    assert t.referenced_vertices.all()
    # vertex-manifold: the faces around each vertex form one closed fan, so each vertex has
    # as many incident faces as incident edges, and its link is a single cycle
    indptr, faces = t.vertex_faces
    degree = np.diff(t.vertex_adjacency.indptr)
    assert np.array_equal(np.diff(indptr), degree)
    for v in range(0, m.n_vertices, max(1, m.n_vertices // 200)):
        link = {}
        for f in m.F[faces[indptr[v] : indptr[v + 1]]].tolist():
            i = f.index(v)
            link[f[(i + 1) % 3]] = f[(i + 2) % 3]  # next corner -> the one after, around v
        start = next(iter(link))
        walk, u = 1, link[start]
        while u != start:
            u, walk = link[u], walk + 1
        assert walk == len(link) == degree[v]


def test_consistently_oriented_outward(model):
    name, m = model
    he = m.topology.halfedges
    assert len(np.unique(he, axis=0)) == len(he)  # each directed edge once: consistent
    assert geometry.enclosed_volume(m.V, m.F) > 0  # outward normals enclose positive volume
    assert len(m.degenerate_faces()) == 0


def test_deterministic(model):
    name, m = model
    again = BUILDERS[name]()
    assert np.array_equal(again.V, m.V) and np.array_equal(again.F, m.F)


def test_deterministic_across_processes():
    # a new interpreter with another hash seed builds the same bytes
    code = ("import hashlib, sys; from meshsmooth import models\n"
            "for n in models.names():\n"
            "    m = models.get(n)\n"
            "    print(n, hashlib.sha256(m.V.tobytes() + m.F.tobytes()).hexdigest())\n")
    src = str(Path(__file__).resolve().parents[1] / "src")
    env = {**os.environ, "PYTHONHASHSEED": "12345", "PYTHONPATH": src}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=300, check=True).stdout.split()
    here = []
    for n in models.names():
        m = models.get(n)
        here += [n, hashlib.sha256(m.V.tobytes() + m.F.tobytes()).hexdigest()]
    assert out == here


def test_sphere_is_unit_and_sized_by_subdivision():
    m = models.get("sphere")
    assert np.abs(np.linalg.norm(m.V, axis=1) - 1.0).max() < 1e-15
    for s in range(4):
        ico = models.icosphere(s, radius=2.5)
        assert (ico.n_vertices, ico.n_faces) == (10 * 4**s + 2, 20 * 4**s)
        assert np.allclose(np.linalg.norm(ico.V, axis=1), 2.5, rtol=0, atol=1e-14)
    # the enclosed volume approaches that of the ball from below
    assert 0.98 * 4 / 3 * np.pi < geometry.enclosed_volume(m.V, m.F) < 4 / 3 * np.pi


def test_unknown_model_lists_the_valid_names():
    with pytest.raises(
        KeyError, match="unknown model 'cube'; built-in models: sphere, cad-part, blob, remeshed, "
              "small-sphere, irregular-bunny"
    ):
        models.get("cube")


def _edge_lengths(m):
    E = m.topology.edges
    return np.linalg.norm(m.V[E[:, 0]] - m.V[E[:, 1]], axis=1)


def _opposite_angles(m):
    """The two angles opposite each interior edge, (k, 2) radians, from the faces."""
    he = m.topology.halfedges  # row 3f + c: the edge (F[f, c], F[f, c + 1])
    apex = np.roll(m.F, -2, axis=1).reshape(-1)  # F[f, c + 2], the corner opposite it
    a, b, c = m.V[he[:, 0]], m.V[he[:, 1]], m.V[apex]
    u, w = a - c, b - c
    ang = np.arccos(np.clip(np.einsum("ij,ij->i", u, w)
                            / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1)), -1, 1))
    key = np.sort(he, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    return ang[order].reshape(-1, 2)  # closed mesh: each edge's two half-edges adjacent


def test_remeshed_is_irregular_like_a_remeshed_scan():
    m = models.get("remeshed")
    L = _edge_lengths(m)
    assert L.std() / L.mean() >= 0.4  # the Stanford scan itself: 0.25; remeshed scans more
    # the edge flips leave it far from Delaunay: an edge is locally Delaunay iff its two
    # opposite angles sum to at most pi; blob, the same kind of hull of points on a sphere
    # without the flips, is nearly Delaunay still after its radial displacement
    def share(mesh):
        return (_opposite_angles(mesh).sum(axis=1) > np.pi + 1e-9).mean()

    assert share(m) > 0.15 and share(m) > 3 * share(models.get("blob"))


def test_small_sphere_is_the_icosphere_of_three_subdivisions():
    m = models.get("small-sphere")
    assert (m.n_vertices, m.n_faces) == (642, 1280)
    assert np.allclose(np.linalg.norm(m.V, axis=1), 1.0, rtol=0, atol=1e-14)


def test_irregular_bunny_is_meshed_finely_at_its_features_and_coarsely_elsewhere():
    m = models.get("irregular-bunny")
    L = _edge_lengths(m)
    assert L.std() / L.mean() >= 0.4  # the Stanford scan: 0.25; an adaptive remesh: ~0.6
    deg = np.diff(m.topology.vertex_adjacency.indptr)
    assert deg.min() >= 3 and deg.std() > 1.0  # valence spread of an irregular remesh
    # a remesher's sizes follow the shape: edges near the features (ears, head, tail, feet)
    # are much shorter than on the smooth body, measured on the sphere the shape is built on
    E = m.topology.edges
    U = m.V / np.array([1.0, 1.2, 0.9])
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    mid = U[E[:, 0]] + U[E[:, 1]]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    # nearness as the model's density uses it: 1 in the dense zones, 0 far from them
    near = sum(min(1.0, h) * models._bump(mid, c, 4.0 * w) for c, w, h in models.BUNNY_FEATURES)
    chord = np.linalg.norm(U[E[:, 0]] - U[E[:, 1]], axis=1)
    dense, sparse = near > 0.8, near < 0.05
    assert dense.sum() > 500 and sparse.sum() > 500
    # points thinned to 5 % have spacings ~ 1 / sqrt(0.05) ~ 4.5 times longer
    assert np.median(chord[dense]) < 0.4 * np.median(chord[sparse])


PAPER_VARIANTS = [("laplacian", None), ("mcf", None), ("taubin", "uniform"),
                  ("taubin", "inverse-distance"), ("taubin", "cotangent"), ("bilaplacian", None),
                  ("normal-mean", None)]


def test_irregular_bunny_ranks_mcf_as_the_real_bunny_does():
    # on the Stanford scan (normal noise, sigma 0.3, seed 1) MCF is the last of these seven
    # variants by E_v(tau) and by E_n(tau) (docs/choices.md); on the smooth stand-ins (blob,
    # remeshed) it is the first by E_n. The built-in bunny must put it among the last two by
    # both metrics, with a Taubin weighting ahead of it, as the scan does.
    from meshsmooth import add_noise
    from meshsmooth.metrics import Reference
    from meshsmooth.study.protocol import run_curve

    m = models.get("irregular-bunny")
    noisy = add_noise(m, sigma=0.3, direction="normal", seed=1)
    ref = Reference(m)
    runs = {(meth, w): run_curve(ref, noisy, meth, weights=w) for meth, w in PAPER_VARIANTS}
    for metric in ("E_v_at_tau", "E_n_at_tau"):
        order = sorted(runs, key=lambda k: getattr(runs[k], metric))
        assert order.index(("mcf", None)) >= len(order) - 2, (metric, order)
        assert order[0][0] in ("taubin", "bilaplacian", "normal-mean"), (metric, order)
