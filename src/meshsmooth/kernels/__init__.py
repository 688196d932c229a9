"""Compiled hot loops of the smoothing methods, each with a plain numpy/scipy reference.

Modules, one topic each:

* :mod:`~meshsmooth.kernels.jit` — compilation settings (numba, parallel, cached on disk);
* :mod:`~meshsmooth.kernels.connectivity` — :class:`CompactTopology`, the 32-bit connectivity
  the kernels read, optionally renumbered for memory locality;
* :mod:`~meshsmooth.kernels.bounds` — bounding boxes and finiteness of positions (the
  divergence check), in one pass or on the way of the renumbering gathers;
* :mod:`~meshsmooth.kernels.averaging` — the averaging-Laplacian steps (uniform,
  inverse-distance and cotangent weights computed on the fly);
* :mod:`~meshsmooth.kernels.cotangent` — the pass with cotangent weights recomputed from the
  current positions, in chunks whose cotangents are computed by vectorized loops;
* :mod:`~meshsmooth.kernels.implicit` — the linear system of an implicit mean-curvature-flow
  step on a fixed pattern, and its sparse Cholesky solve;
* :mod:`~meshsmooth.kernels.discrepancy` — the automatic stop's set-up (vertex normals and
  areas, umbrella residual, mean edge length) and its discrepancy D(t);

Importing this package does not import numba; the modules do.
"""

#: Items (faces, records, corners, rows) from which the mesh checks, the readers and the
#: writers use the compiled passes of these modules; below it numpy is as fast, and a process
#: that only handles small meshes does not pay loading a kernel from the cache.
KERNELS_FROM = 100_000
