"""Numerical drivers shared by the numpy references of the methods and their kernels.

* :mod:`~meshsmooth.numerics.tolerances` — the tolerance constants, defined once;
* :mod:`~meshsmooth.numerics.line_search` — the safeguarded Newton line search;
* :mod:`~meshsmooth.numerics.cg` — the nonlinear conjugate gradient loop (Polak–Ribière+);
* :mod:`~meshsmooth.numerics.sparse` — the checked sparse direct solves (Cholesky, with a
  SuperLU fallback);
* :mod:`~meshsmooth.numerics.sums` — the deterministic sum of per-block partial sums;
* :mod:`~meshsmooth.numerics.medians` — medians from one selection (``np.median``'s values).

These modules import numpy and scipy only, never :mod:`meshsmooth.methods` or
:mod:`meshsmooth.kernels`, which both build on them. (Private: an implementation layer.)
"""
