"""Built-in test models, generated deterministically by meshsmooth's own code.

The models stand in for the paper's test objects:

``sphere``
    A polygonal sphere (subdivided icosahedron), Fig. 3 of the paper.
``cad-part``
    A CAD-like part with sharp convex and concave edges, corners and a curved top face,
    triangulated unevenly (graded spacing, random diagonals), in the spirit of Fig. 5.
``blob``
    A smooth organic shape with a highly irregular triangulation (jittered points of
    varying density), in the spirit of the remeshed bunny of Fig. 6.
``remeshed``
    An organic shape meshed like a remeshed scan: uneven density, non-Delaunay (many obtuse
    triangles), with relief at the scale of the edges.
``small-sphere``
    The sphere with 642 vertices (three subdivisions), the sphere of ``reproduce``.
``irregular-bunny``
    A bunny-like shape (ears, head, tail, feet) meshed like a remeshed scan, dense at its
    features and sparse on its body; the bunny of ``meshsmooth reproduce``.

Examples
--------
>>> from meshsmooth import models
>>> models.names()
['sphere', 'cad-part', 'blob', 'remeshed', 'small-sphere', 'irregular-bunny']
>>> models.get("sphere").n_vertices
2562
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .mesh import Mesh

__all__ = ["names", "describe", "get", "resolve", "is_model_name", "icosphere", "cad_part", "blob",
           "remeshed", "irregular_bunny", "BUNNY_FEATURES"]


def icosphere(subdivisions: int = 4, radius: float = 1.0) -> Mesh:
    """Unit icosahedron subdivided ``subdivisions`` times and projected on the sphere.

    Parameters
    ----------
    subdivisions : int
        Each subdivision splits every triangle into four; ``10 * 4**s + 2`` vertices.
    radius : float

    Returns
    -------
    Mesh
    """
    t = (1.0 + 5**0.5) / 2.0
    V = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
        dtype=float,
    )
    F = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]],
        dtype=np.int64,
    )
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    for _ in range(subdivisions):
        V, F = _midpoint_subdivide(V, F)
        V /= np.linalg.norm(V, axis=1, keepdims=True)
    return Mesh(radius * V, F)


def _midpoint_subdivide(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split each triangle into four at its edge midpoints (shared midpoints merged)."""
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    edges, inverse = np.unique(e, axis=0, return_inverse=True)
    mid = len(V) + inverse.reshape(3, -1).T  # midpoint ids of edges (01, 12, 20)
    V = np.vstack([V, 0.5 * (V[edges[:, 0]] + V[edges[:, 1]])])
    a, b, c = F.T
    ab, bc, ca = mid.T
    F = np.concatenate(
        [np.stack(x, axis=1) for x in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))]
    )
    return V, F


def _graded(n: int, length: float, rng: np.random.Generator) -> np.ndarray:
    """``n + 1`` increasing coordinates from 0 to ``length`` with uneven spacing."""
    steps = np.exp(rng.uniform(np.log(0.4), np.log(2.5), n))
    return np.concatenate([[0.0], np.cumsum(steps)]) * (length / steps.sum())


def cad_part(seed: int = 7) -> Mesh:
    """A closed CAD-like part with sharp edges, corners and an uneven triangulation.

    An L-shaped block with a slot cut into its tall part, built as the boundary of a union
    of cells of a rectilinear lattice with graded spacing; every quad is split along a
    random diagonal, and the top face of the tall part is bent into a cylindrical patch (its
    side faces stay planar, so the edges around it stay sharp).

    Parameters
    ----------
    seed : int
        Seed of the spacing and of the diagonal choice.

    Returns
    -------
    Mesh
        Closed, consistently oriented (outward normals), manifold.
    """
    rng = np.random.default_rng(seed)
    xs, ys, zs = _graded(32, 3.0, rng), _graded(22, 2.0, rng), _graded(16, 1.5, rng)
    X = (xs[:-1] + xs[1:]) / 2
    Y = (ys[:-1] + ys[1:]) / 2
    Z = (zs[:-1] + zs[1:]) / 2
    cx, cy, cz = np.meshgrid(X, Y, Z, indexing="ij")
    occupied = (cz < 0.6) | (cx < 1.6)  # L-shaped profile
    occupied &= ~((cx < 1.0) & (np.abs(cy - 1.0) < 0.35) & (cz > 0.9))  # slot in the tall part
    occupied &= ~((cx > 2.3) & (cy < 0.6) & (cz < 0.6) & (cz > 0.25))  # side notch
    quads = _boundary_quads(occupied)
    V, F = _triangulate_lattice_quads(quads, xs, ys, zs, rng)
    top = np.isclose(V[:, 2], zs[-1]) & (V[:, 0] <= 1.6 + 1e-9)
    u = V[top, 0] / 1.6
    V[top, 2] += 0.25 * np.sin(np.pi * u)
    return Mesh(V, F)


def _boundary_quads(occupied: np.ndarray) -> np.ndarray:
    """Outward-oriented boundary quads of a union of lattice cells.

    Returns
    -------
    (q, 4, 3) int array
        Lattice indices (i, j, k) of the four corners of each quad, counter-clockwise seen
        from outside.
    """
    quads = []
    for axis in range(3):
        pad = [(0, 0)] * 3
        pad[axis] = (1, 1)
        P = np.pad(occupied, pad).astype(np.int8)
        d = np.diff(P, axis=axis)  # +1: occupied on the high side, outward normal is -axis
        u, w = (axis + 1) % 3, (axis + 2) % 3
        for sign in (-1, 1):
            idx = np.argwhere(d == sign)  # plane index along axis, cell indices along u, w
            base = idx.copy()
            corners = []
            for du, dw in ((0, 0), (1, 0), (1, 1), (0, 1)):
                c = base.copy()
                c[:, u] += du
                c[:, w] += dw
                corners.append(c)
            q = np.stack(corners, axis=1)
            if sign == 1:  # occupied on the high side: normal -axis, reverse the order
                q = q[:, ::-1]
            quads.append(q)
    return np.concatenate(quads)


def _triangulate_lattice_quads(quads, xs, ys, zs, rng) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (used lattice points only) and triangles of lattice quads."""
    shape = np.array([len(xs), len(ys), len(zs)])
    flat = np.ravel_multi_index(quads.reshape(-1, 3).T, shape).reshape(-1, 4)
    used, inverse = np.unique(flat, return_inverse=True)
    q = inverse.reshape(-1, 4)
    i, j, k = np.unravel_index(used, shape)
    V = np.stack([xs[i], ys[j], zs[k]], axis=1)
    diag = rng.random(len(q)) < 0.5
    t1 = np.where(diag[:, None], q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    t2 = np.where(diag[:, None], q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    return V, np.concatenate([t1, t2])


def _sided_density(sparse_side: float):
    """A density that falls from 1 on the +x side of the unit sphere to ``sparse_side`` on
    its -x side: a callable from unit vectors (k, 3) to (k,) values in (0, 1]."""
    return lambda P: sparse_side + (1 - sparse_side) * (0.5 + 0.5 * np.tanh(2.5 * P[:, 0]))


def _sphere_points(n_points: int, rng: np.random.Generator, *, density=None,
                   jitter: float = 0.35) -> np.ndarray:
    """Jittered Fibonacci points on the unit sphere, thinned to ``density`` (a callable from
    unit vectors to the share of points kept there; default :func:`_sided_density` of
    0.15), shape (k, 3)."""
    i = np.arange(n_points) + 0.5
    z = 1 - 2 * i / n_points
    phi = np.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z**2)
    P = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    P = P[rng.random(n_points) < (density or _sided_density(0.15))(P)]
    P += rng.normal(scale=jitter * np.sqrt(4 * np.pi / n_points), size=P.shape)
    return P / np.linalg.norm(P, axis=1, keepdims=True)


def _hull_faces(P: np.ndarray) -> np.ndarray:
    """Triangles of the convex hull of points on the unit sphere, oriented outwards, (m, 3)."""
    from scipy.spatial import ConvexHull

    F = ConvexHull(P).simplices.astype(np.int64)
    c = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    flip = np.einsum("ij,ij->i", c, P[F].mean(axis=1)) < 0
    F[flip] = F[flip][:, ::-1]
    return F


def _sphere_triangulation(n_points: int, seed: int, **points) -> tuple:
    """The seeded generator, points (k, 3) of :func:`_sphere_points` (``points`` are its
    options) and the outward triangles (m, 3) of their convex hull: the irregular
    triangulation of the unit sphere that :func:`blob`, :func:`remeshed` and
    :func:`irregular_bunny` displace radially into a star-shaped surface (so it stays
    embedded, closed and outward oriented)."""
    rng = np.random.default_rng(seed)
    P = _sphere_points(n_points, rng, **points)
    return rng, P, _hull_faces(P)


def _bump(P: np.ndarray, center, width: float) -> np.ndarray:
    """A Gaussian bump exp(-|P - c|² / width) around the unit vector of ``center``, (k,)."""
    center = np.asarray(center, float) / np.linalg.norm(center)
    return np.exp(-np.sum((P - center) ** 2, axis=1) / width)


def blob(n_points: int = 6000, seed: int = 3) -> Mesh:
    """A smooth organic closed shape with a highly irregular triangulation.

    Jittered points of strongly varying density on the unit sphere are triangulated by their
    convex hull, then displaced radially by a smooth function with two "ears" and a few
    bumps (a star-shaped surface, so the triangulation stays embedded).

    Parameters
    ----------
    n_points : int
        Points before thinning (about 55 % are kept).
    seed : int

    Returns
    -------
    Mesh
        Closed, consistently oriented (outward normals).
    """
    _, P, F = _sphere_triangulation(n_points, seed)

    V = P * _blob_radius(P)[:, None] * np.array([1.0, 0.8, 0.9])
    return Mesh(V, F)


def _flip_edges(P: np.ndarray, F: np.ndarray, rng: np.random.Generator, *, share: float,
                min_cos: float = 0.2) -> np.ndarray:
    """Flip random edges of a triangulation of the unit sphere, making it non-Delaunay.

    Edges are visited in random order; an edge is flipped when neither of its two triangles
    was flipped already, the new edge does not exist yet, and both new triangles stay
    facing outwards (the cosine of their normal with their centroid direction at least
    ``min_cos``), so the surface stays embedded. Stops after ``share * m / 2`` flips.

    Returns
    -------
    (m, 3) int array
        The flipped faces (a new array), still oriented outwards.
    """
    F = F.copy()
    m = len(F)
    he = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    apex = np.concatenate([F[:, 2], F[:, 0], F[:, 1]])
    face = np.tile(np.arange(m), 3)
    twin = {(a, b): k for k, (a, b) in enumerate(he.tolist())}
    edges = {(min(a, b), max(a, b)) for a, b in he.tolist()}
    used = np.zeros(m, dtype=bool)
    todo = int(share * m / 2)
    for k in rng.permutation(len(he)).tolist():
        if todo == 0:
            break
        a, b = he[k]
        k2 = twin[(b, a)]
        c, d = apex[k], apex[k2]  # faces (a, b, c) and (b, a, d)
        if used[face[k]] or used[face[k2]] or (min(c, d), max(c, d)) in edges:
            continue
        new = np.array([[a, d, c], [b, c, d]])
        X = P[new]
        n = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
        g = X.mean(axis=1)
        cos = np.einsum("ij,ij->i", n, g) / (np.linalg.norm(n, axis=1) * np.linalg.norm(g, axis=1))
        if not (cos >= min_cos).all():
            continue
        F[face[k]], F[face[k2]] = new
        used[face[k]] = used[face[k2]] = True
        edges.discard((min(a, b), max(a, b)))
        edges.add((min(c, d), max(c, d)))
        todo -= 1
    return F


def remeshed(n_points: int = 4500, seed: int = 5) -> Mesh:
    """An organic closed shape meshed like a remeshed scan: uneven, non-Delaunay, with
    relief at the scale of its edges.

    The stand-in of the paper's "remeshed Stanford bunny, highly irregular meshing"
    (Fig. 6): points of a density varying tenfold across the surface, jittered, are
    triangulated by their convex hull (on the unit sphere), then 60 % of the triangles have
    an edge flipped at random (many obtuse triangles, as a remesher leaves them), and the
    sphere is displaced radially by the shape of :func:`blob` plus a random relief of
    wavelength ~6 mean edge lengths and amplitude ~0.5 of one (the small-scale detail a scan
    has and a smooth blob lacks). The edge-length coefficient of variation is about 0.6.

    Parameters
    ----------
    n_points : int
        Points before thinning (about half are kept).
    seed : int
        Seed of the points, the flips and the relief.

    Returns
    -------
    Mesh
        Closed, outward oriented; about a fifth of its edges are not locally Delaunay.
    """
    rng, P, F = _sphere_triangulation(n_points, seed, density=_sided_density(0.1), jitter=0.45)
    F = _flip_edges(P, F, rng, share=0.6)
    h = 1.1 * np.sqrt(4 * np.pi / len(P))  # about the mean edge length on the sphere
    waves = rng.normal(size=(60, 3))
    waves *= (2 * np.pi / (6 * h)) / np.linalg.norm(waves, axis=1, keepdims=True)
    phase = rng.uniform(0, 2 * np.pi, len(waves))
    relief = 0.5 * h * np.sqrt(2 / len(waves)) * np.sin(P @ waves.T + phase).sum(axis=1)
    V = P * (_blob_radius(P) + relief)[:, None] * np.array([1.0, 0.8, 0.9])
    return Mesh(V, F)


def _blob_radius(P: np.ndarray) -> np.ndarray:
    """The radial function of :func:`blob` (two "ears", a bump, a wave) at unit vectors P."""
    return (
        1.0
        + 0.55 * _bump(P, [0.3, 0.35, 1.0], 0.05)
        + 0.55 * _bump(P, [-0.3, 0.35, 1.0], 0.05)
        + 0.15 * _bump(P, [0, -1, 0.2], 0.3)
        + 0.08 * np.sin(3 * P[:, 0]) * np.cos(2 * P[:, 1])
    )


#: The features of :func:`irregular_bunny`: (direction, width, height) of radial bumps on the
#: unit sphere: two long ears, the head, the tail and two feet.
BUNNY_FEATURES = (
    ((0.25, 0.3, 1.0), 0.02, 1.2), ((-0.25, 0.3, 1.0), 0.02, 1.2),
    ((0.0, 0.9, 0.5), 0.15, 0.45), ((0.0, -1.0, 0.0), 0.05, 0.25),
    ((0.5, 0.2, -1.0), 0.08, 0.2), ((-0.5, 0.2, -1.0), 0.08, 0.2),
)


def irregular_bunny(n_points: int = 12000, seed: int = 5, *, sparse: float = 0.05,
                    reach: float = 4.0) -> Mesh:
    """A bunny-like closed shape meshed like a remeshed scan: dense at its features, sparse
    on its smooth body.

    The stand-in of the paper's "remeshed Stanford bunny, highly irregular meshing"
    (Fig. 6). A remesher of a scan puts small triangles where the surface bends (the ears,
    the face, the feet) and large ones on the smooth back, so that the mesh's irregularity
    follows its features. Here jittered points on the unit sphere are thinned to a density
    of ``sparse`` away from the features of :data:`BUNNY_FEATURES`, rising to 1 over ``reach``
    times their widths; their convex hull is displaced radially into a body with two long
    ears, a head, a tail and two feet, stretched along its length. Its edge-length
    coefficient of variation is about 0.58 (the Stanford scan: 0.25, the cow of the common
    test models, remeshed adaptively: 0.61), its valences 3-11 (standard deviation 1.3).

    Parameters
    ----------
    n_points : int
        Points before thinning (about a fifth are kept).
    seed : int
        Seed of the thinning and the jitter.
    sparse : float
        Share of the points kept far from the features, in (0, 1].
    reach : float
        How far the dense zone extends around each feature, in widths of its bump.

    Returns
    -------
    Mesh
        Closed, outward oriented, star-shaped around the origin.

    References
    ----------
    A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Fig. 6 and Sec. 4.
    """
    def density(P):
        near = sum(min(1.0, height) * _bump(P, c, reach * w) for c, w, height in BUNNY_FEATURES)
        return sparse + (1 - sparse) * np.clip(near, 0.0, 1.0)

    _, P, F = _sphere_triangulation(n_points, seed, density=density)
    r = 1.0 + sum(height * _bump(P, c, w) for c, w, height in BUNNY_FEATURES)
    r = r + 0.08 * np.sin(3 * P[:, 0]) * np.cos(2 * P[:, 1])
    return Mesh(P * r[:, None] * np.array([1.0, 1.2, 0.9]), F)


_MODELS = {
    "sphere": (lambda: icosphere(4), "polygonal sphere, subdivided icosahedron (paper Fig. 3)"),
    "cad-part": (cad_part, "CAD-like part with sharp edges, uneven triangulation (paper Fig. 5)"),
    "blob": (blob, "smooth organic shape, highly irregular triangulation (paper Fig. 6)"),
    "remeshed": (remeshed, "organic shape meshed like a remeshed scan: uneven, non-Delaunay, "
                 "with relief (paper Fig. 6)"),
    "small-sphere": (lambda: icosphere(3), "polygonal sphere of 642 vertices (the sphere "
                     "experiment of reproduce)"),
    "irregular-bunny": (irregular_bunny, "bunny-like shape meshed like a remeshed scan: dense "
                        "at its ears, face and feet, sparse on its body (paper Fig. 6)"),
}


def names() -> list[str]:
    """Names of the built-in models."""
    return list(_MODELS)


def describe() -> dict[str, str]:
    """One-line description of each built-in model."""
    return {name: desc for name, (_, desc) in _MODELS.items()}


@lru_cache(maxsize=None)
def get(name: str) -> Mesh:
    """The built-in model ``name`` (see :func:`names`).

    Raises
    ------
    UnknownNameError
        For an unknown name (also a ``KeyError``); the message lists the valid ones.
    """
    from .errors import UnknownNameError

    try:
        build, _ = _MODELS[name]
    except (KeyError, TypeError):
        raise UnknownNameError(f"unknown model {name!r}; built-in models: {', '.join(_MODELS)}") from None
    return build()


def is_model_name(spec) -> bool:
    """True when ``spec`` names a built-in model and no file of that name exists."""
    import os

    return isinstance(spec, str) and spec in _MODELS and not os.path.exists(spec)


def resolve(spec) -> Mesh:
    """A mesh from a file path, or the built-in model of that name.

    A file that exists wins over a model name, so a file called ``sphere`` is still read.

    Raises
    ------
    MeshFormatError
        For a path that cannot be read; a missing file's message lists the built-in models.
    """
    from .errors import MeshFormatError
    from .io import load

    if is_model_name(spec):
        return get(spec)
    try:
        return load(spec)
    except MeshFormatError as exc:
        if exc.reason != "no such file":
            raise
        raise MeshFormatError(
            spec, f"no such file (built-in models: {', '.join(_MODELS)})"
        ) from None
