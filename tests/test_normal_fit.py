"""The normal filter's fit as one compiled loop (meshsmooth.kernels.normal_fit): the Python
loop over the same kernels, bit for bit, and numpy's sums, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import meshsmooth
from meshsmooth import models
from meshsmooth.kernels.normal_fit import pairwise_sum
from test_kernels import bumpy, defective_mesh


WHOLE_ARRAY_PAIRWISE = tuple(int(x) for x in np.__version__.split(".")[:2]) >= (2, 3)


@pytest.mark.parametrize("n", [0, 1, 5, 7, 8, 9, 15, 16, 17, 127, 128, 129, 130, 255, 256,
                               257, 1000, 4097, 8192, 65_537])
def test_pairwise_sum_adds_in_numpys_order(n):
    if n > 8192 and not WHOLE_ARRAY_PAIRWISE:
        pytest.skip("numpy < 2.3 sums arrays longer than its buffer chunk by chunk")
    # magnitudes over ten decades: any other order of the additions rounds otherwise
    rng = np.random.default_rng(n)
    for _ in range(20):
        a = rng.normal(size=n) * 10.0 ** rng.uniform(-5, 5, size=n)
        assert pairwise_sum(a) == a.sum()


def test_pairwise_sum_is_not_sequential_summation():
    # the property above is not vacuous: summing in order differs somewhere
    rng = np.random.default_rng(0)
    a = rng.normal(size=1000) * 10.0 ** rng.uniform(-5, 5, size=1000)
    sequential = 0.0
    for x in a:
        sequential += x
    assert sequential != a.sum() and pairwise_sum(a) == a.sum()


def _fit_both(mesh, V, **options):
    sm = meshsmooth.smoother(mesh.with_vertices(V), "normal-mean", **options)
    kern = sm._kernels
    X = sm._topo.to_internal(V)
    M = kern.mean_face_normals(X)
    opts = sm._fit_options()
    compiled = kern.fit_to_normals(X, M, **opts)
    stepwise = kern.fit_to_normals(X, M, **opts, stepwise=True)
    return X, compiled, stepwise


@pytest.mark.parametrize("name", ["cad-part", "irregular-bunny", "defective"])
def test_the_compiled_fit_is_the_python_loop_bit_for_bit(name):
    if name == "defective":
        mesh = defective_mesh()
        V = bumpy(mesh, seed=3)
        V[:, 2] += 0.3 * np.sin(4 * V[:, 0])
    else:
        mesh = models.get(name)
        V = meshsmooth.add_noise(mesh, sigma=0.3, seed=1).V
    X, compiled, stepwise = _fit_both(mesh, V)
    assert not np.array_equal(compiled, X)  # it moved
    np.testing.assert_array_equal(compiled, stepwise)


@pytest.mark.parametrize("cg_steps", [1, 2, 3])
def test_few_steps_and_fixed_boundaries(cg_steps):
    mesh = defective_mesh()
    V = bumpy(mesh, seed=4)
    X, compiled, stepwise = _fit_both(mesh, V, cg_steps=cg_steps, fix_boundary=True)
    assert not np.array_equal(compiled, X)
    np.testing.assert_array_equal(compiled, stepwise)


def test_a_plane_is_a_fixed_point():
    # all normals already equal their targets: the gradient vanishes, nothing moves
    from conftest import grid_mesh

    mesh = grid_mesh(6, 7, jitter=0.2, seed=2)
    X, compiled, _ = _fit_both(mesh, mesh.V)
    np.testing.assert_allclose(compiled, X, rtol=0, atol=1e-15)


def test_the_compiled_line_search_is_the_python_one():
    # phi'(t) and phi''(t) of faces whose |c(t)|^2 are random quartics with a real minimum
    # along the line: Newton steps, bisections, the bracket ends, an ascent direction
    from meshsmooth.kernels import normal_fit
    from meshsmooth.numerics.line_search import line_search

    rng = np.random.default_rng(8)
    m = 300
    for _ in range(40):
        c0 = rng.normal(size=m)
        c1 = 3.0 * rng.normal(size=m)
        c2 = rng.uniform(0, 2) * rng.normal(size=m)
        Q = np.ascontiguousarray(np.stack([c0 * c0, 2 * c0 * c1, c1 * c1 + 2 * c0 * c2,
                                           2 * c1 * c2, c2 * c2]))
        a1, a2 = rng.normal() * 40, rng.normal() * 5
        slope, curvature = np.empty(m), np.empty(m)
        args = (Q, 1e-14, a1, a2, slope, curvature)

        def derivatives(t):
            return normal_fit._derivatives(Q, float(t), *args[1:])

        for t_max in (1e-3, 0.3, 5.0):
            want = line_search(derivatives, t_max)
            assert normal_fit._line_search(*args, t_max) == want
