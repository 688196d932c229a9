"""Mesh smoothing methods behind one interface.

* :func:`smooth` — one call: positions (or a Mesh) in, smoothed positions (or Mesh) out;
* :func:`smoother` — a :class:`~meshsmooth.methods.base.Smoother` that precomputes what it
  can once and then offers ``step(V)`` and ``iterate(V, n)``.

The methods (names as the API and the command line spell them): ``laplacian``, ``taubin``,
``bilaplacian``, ``mcf`` (implicit mean curvature flow) and ``normal-mean`` (iterative mean
filtering on mesh normals), the paper's; ``windowed-sinc`` (VTK's windowed sinc low-pass
filter), ``two-step`` (MeshLab's two-step smoothing with a feature threshold),
``hc-laplacian``, ``mutable-diffusion``, ``simple`` and ``laplacian-scale-dependent``, the
filters of VTK, trimesh, PyMeshLab and Open3D; and the feature-preserving denoisers
``sun07`` (Sun et al. 2007), ``bilateral-normal`` (Zheng et al. 2011), ``bilateral-vertex``
(Fleishman et al. 2003), ``guided-normal`` (guided mesh normal filtering, Zhang et al. 2015)
and ``l0`` (L0 minimization, He and Schaefer 2013);
:mod:`~meshsmooth.methods.registry` lists their parameters.

Examples
--------
>>> import meshsmooth
>>> mesh = meshsmooth.models.icosphere(2)
>>> sm = meshsmooth.smoother(mesh, "taubin", weights="cotangent")
>>> sm.name, sm.weights, sm.params["lam"]
('taubin', 'cotangent', 0.6307)
>>> out = meshsmooth.smooth(mesh, method="laplacian", iterations=3)
>>> out.n_vertices == mesh.n_vertices
True

References
----------
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods".
"""

from __future__ import annotations

import pkgutil

import numpy as np

from .. import peers
from ..mesh import Mesh
from . import registry
from .base import (FIX_BOUNDARY, Param, ParameterError, Smoother, SmoothingError,
                   UnknownMethodError, as_mesh)
from .style import PlotStyle

__all__ = [  # and every module of the package (the methods are found, not listed)
    "smooth",
    "smoother",
    "registry",
    "Smoother",
    "Param",
    "FIX_BOUNDARY",
    "PlotStyle",
    "SmoothingError",
    "ParameterError",
    "UnknownMethodError",
    *sorted(m.name for m in pkgutil.iter_modules(__path__)
            if not m.name.startswith("_") and m.name != "registry"),
]


def smoother(mesh, method, *, weights: str | None = None, **params) -> Smoother:
    """A smoother for ``mesh`` that precomputes topology and fixed operators once.

    Parameters
    ----------
    mesh : Mesh, (V, F) pair or another library's mesh (:func:`meshsmooth.peers.as_mesh`)
    method : str or Smoother subclass
        A name of :func:`meshsmooth.methods.registry.names`, or a method class.
    weights : str, optional
        Edge weighting (``uniform``, ``inverse-distance``, ``cotangent``) where the method has
        one; default the method's default.
    **params
        Method parameters; unknown names raise :class:`ParameterError` listing the valid ones.
        Also the selections ``fixed=``, ``only=`` and ``feature_angle=``
        (:mod:`~meshsmooth.methods.selection`).

    Returns
    -------
    Smoother
        With ``step(V) -> V``, ``iterate(V, n)`` (generator of ``V_1 ... V_n``), ``name``,
        ``weights`` and ``params``.
    """
    return registry.get(method)(as_mesh(mesh), weights=weights, **params)


def smooth(mesh_or_V, F=None, *, method: str, iterations: int | str,
           weights: str | None = None, full_output: bool = False, **params):
    """Smooth a mesh by ``iterations`` iterations of ``method``.

    Parameters
    ----------
    mesh_or_V : Mesh, mesh object or (n, 3) array_like
        A mesh (a :class:`Mesh`, a ``(V, F)`` pair or another library's mesh: a
        ``trimesh.Trimesh``, an Open3D ``TriangleMesh``, legacy or tensor, a
        ``pyvista.PolyData`` or a ``meshio.Mesh``; :mod:`meshsmooth.peers`), or vertex
        positions with ``F``.
    F : (m, 3) array_like, optional
        Faces, when ``mesh_or_V`` holds positions.
    method : str
    iterations : int or "auto"
        Number of iterations (>= 0; see the methods for what one iteration is), or
        ``"auto"`` to choose it from the noisy mesh alone (:mod:`meshsmooth.autostop`).
    weights : str, optional
    full_output : bool
        Also return what the automatic stop chose.
    **params
        Method parameters, and the selections ``fixed=``, ``only=`` and (explicit filters)
        ``feature_angle=`` of :mod:`~meshsmooth.methods.selection`.

    Returns
    -------
    Mesh, mesh object or (n, 3) float64 array
        The kind given: a new Mesh (same topology) for a Mesh or a ``(V, F)`` pair, a new
        object of the same library for another library's mesh (its other data copied, see
        :func:`meshsmooth.peers.like`), new positions for positions. The inputs are not
        modified.
    auto : AutoStop or None
        Only with ``full_output=True``: the iteration count and criterion value chosen by
        ``iterations="auto"`` (None for a given count).

    Examples
    --------
    >>> import meshsmooth as ms
    >>> noisy = ms.add_noise(ms.models.get("blob"), sigma=0.3, seed=1)
    >>> out, auto = ms.smooth(noisy, method="taubin", iterations="auto", full_output=True)
    >>> auto.criterion, 0 < auto.iterations < 100
    ('discrepancy', True)
    """
    given = peers.kind(mesh_or_V)
    if given is not None and given != "pair" or given == "pair" and F is None:
        if F is not None:
            raise ParameterError("give faces F only with a vertex array, not with a mesh")
        mesh = as_mesh(mesh_or_V)
    else:
        if F is None:
            raise ParameterError(
                f"faces F are needed when smoothing a vertex array (got a "
                f"{type(mesh_or_V).__module__}.{type(mesh_or_V).__qualname__}; a mesh "
                f"object must be {peers.ACCEPTED})"
            )
        mesh = Mesh._reading(mesh_or_V, F)  # only the new positions leave this call
    sm = smoother(mesh, method, weights=weights, **params)
    V = sm.run(mesh.V, iterations)  # a new array, checked finite: the mesh takes it as it is
    out = (peers.like(mesh_or_V, Mesh._from_checked(V, mesh.F, mesh.topology, mesh.attributes))
           if F is None else np.asarray(V))
    if full_output:
        auto = sm.auto_stop if isinstance(iterations, str) else None
        return out, auto
    return out
