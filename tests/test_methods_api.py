"""The smoothing interface: smooth(), smoother(), the registry, parameters and errors."""

from __future__ import annotations

import numpy as np
import pytest

import meshsmooth
from meshsmooth import Mesh, MeshsmoothError, MeshValidationError
from meshsmooth.methods import ParameterError, SmoothingError, registry
from meshsmooth.methods import laplacian, mcf, normal_filter
from meshsmooth.methods.stability import CHECK_STRIDE

from conftest import grid_mesh

VARIANTS = registry.all_variants()
IDS = [m if w is None else f"{m}-{w}" for m, w in VARIANTS]


@pytest.fixture(scope="module")
def bumpy():
    g = grid_mesh(10, 10, jitter=0.3)
    V = g.V.copy()
    V[:, 2] = np.random.default_rng(0).normal(0, 0.03, len(V))
    return Mesh(V, g.F)


def test_registry_names_and_variants():
    # the paper's methods first, in its order; the others by name
    names = registry.names()
    assert names[:5] == ["laplacian", "taubin", "bilaplacian", "mcf", "normal-mean"]
    assert names[5:] == ["bilateral-normal", "bilateral-vertex", "guided-normal", "hc-laplacian", "l0",
                         "laplacian-scale-dependent", "mutable-diffusion", "simple", "sun07",
                         "two-step", "windowed-sinc"]  # by name
    assert registry.default_variants()[:7] == [
        ("laplacian", "uniform"),
        ("taubin", "uniform"),
        ("taubin", "inverse-distance"),
        ("taubin", "cotangent"),
        ("bilaplacian", "uniform"),
        ("mcf", "cotangent"),
        ("normal-mean", None),
    ]
    assert registry.default_variants()[7:] == [(n, None) for n in names[5:]]
    assert len(registry.all_variants()) == 22


def test_registry_describes_the_issue_defaults():
    d = {e["name"]: e for e in registry.describe()}
    defaults = {n: {p["name"]: p["default"] for p in e["parameters"]} for n, e in d.items()}
    assert defaults["laplacian"]["lam"] == 0.5
    assert (defaults["taubin"]["lam"], defaults["taubin"]["mu"]) == (0.6307, -0.6732)
    # Taubin's pass band k_PB = 1/lam + 1/mu is about 0.1
    assert 1 / 0.6307 + 1 / -0.6732 == pytest.approx(0.1, abs=2e-3)
    for name, entry in d.items():
        assert entry["summary"] and "\n" not in entry["summary"]
        assert defaults[name]["fix_boundary"] is True
        assert all(p["doc"] for p in entry["parameters"])
    assert d["mcf"]["weightings"] == ["cotangent"]
    assert d["normal-mean"]["weightings"] == []
    # the peers' defaults and names (VTK's vtkWindowedSincPolyDataFilter, PyMeshLab's
    # apply_coord_two_steps_smoothing)
    assert {k: defaults["windowed-sinc"][k] for k in ("degree", "pass_band", "window")} == {
        "degree": 20, "pass_band": 0.1, "window": "nuttall"}
    assert {k: defaults["two-step"][k] for k in
            ("normal_threshold", "normal_steps", "fit_steps")} == {
        "normal_threshold": 60.0, "normal_steps": 20, "fit_steps": 20}
    peer = {n: {p["name"]: p.get("peer", "") for p in e["parameters"]} for n, e in d.items()}
    assert peer["windowed-sinc"]["degree"] == "VTK: NumberOfIterations"
    assert peer["two-step"]["normal_steps"] == "PyMeshLab: stepnormalnum"
    assert all(peer["windowed-sinc"].values()) and all(peer["two-step"].values())


@pytest.mark.parametrize(("method", "weights"), VARIANTS, ids=IDS)
def test_smoother_exposes_name_weights_params(bumpy, method, weights):
    sm = meshsmooth.smoother(bumpy, method, weights=weights)
    assert sm.name == method
    assert sm.weights == weights
    entry = registry.describe(method)
    assert sm.params == {p["name"]: p["default"] for p in entry["parameters"]}


@pytest.mark.parametrize(("method", "weights"), VARIANTS, ids=IDS)
def test_iterate_equals_repeated_steps_and_inputs_are_untouched(bumpy, method, weights):
    V0 = bumpy.V.copy()
    V0.setflags(write=True)
    keep = V0.copy()
    sm = meshsmooth.smoother(bumpy, method, weights=weights)
    states = list(sm.iterate(V0, 3))
    assert len(states) == 3
    X = V0
    for state in states:
        X = sm.step(X)
        np.testing.assert_array_equal(state, X)
        assert state.dtype == np.float64 and not np.shares_memory(state, V0)
    np.testing.assert_array_equal(V0, keep)
    np.testing.assert_array_equal(bumpy.V, keep)
    out = meshsmooth.smooth(V0, bumpy.F, method=method, weights=weights, iterations=3)
    np.testing.assert_array_equal(out, states[-1])
    np.testing.assert_array_equal(V0, keep)


def test_smooth_returns_a_mesh_for_a_mesh(bumpy):
    out = meshsmooth.smooth(bumpy, method="taubin", iterations=2)
    assert isinstance(out, Mesh) and out.topology is bumpy.topology
    same = meshsmooth.smooth(bumpy, method="taubin", iterations=0)
    np.testing.assert_array_equal(same.V, bumpy.V)


def test_default_weights_and_frozen_variants_differ_where_they_should(bumpy):
    a = meshsmooth.smooth(bumpy, method="laplacian", iterations=3)
    b = meshsmooth.smooth(bumpy, method="laplacian", weights="uniform", iterations=3)
    np.testing.assert_array_equal(a.V, b.V)
    live = meshsmooth.smooth(bumpy, method="taubin", weights="cotangent", iterations=3)
    frozen = meshsmooth.smooth(bumpy, method="taubin", weights="cotangent", iterations=3,
                               freeze_weights=True)
    assert np.abs(live.V - frozen.V).max() > 1e-9
    # with one iteration the lambda step uses the input weights either way; frozen weights
    # are stored normalized (w_ij / sum_k w_ik, kernels.frozen), so the sums run in another
    # order and agree to round-off, not bit for bit
    one_live = meshsmooth.smoother(bumpy, "laplacian", weights="cotangent").step()
    one_frozen = meshsmooth.smoother(bumpy, "laplacian", weights="cotangent",
                                     freeze_weights=True).step()
    scale = np.abs(one_live).max()
    assert np.abs(one_live - one_frozen).max() <= 1e-12 * scale


def count_calls(monkeypatch, module, name):
    calls = []
    original = getattr(module, name)

    def wrapper(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapper)
    return calls


def test_fixed_operators_are_built_once(bumpy, monkeypatch):
    # the reference path (scipy operators) builds a fixed operator once; the kernels that
    # iterate() runs evaluate the weights on the fly and build no sparse matrix at all
    calls = count_calls(monkeypatch, laplacian, "averaging_laplacian")
    for method, kwargs in (("laplacian", {}), ("taubin", {}), ("bilaplacian", {}),
                           ("taubin", {"weights": "cotangent", "freeze_weights": True})):
        calls.clear()
        sm = meshsmooth.smoother(bumpy, method, **kwargs)
        list(sm.iterate(bumpy.V, 4))
        assert len(calls) == 0, method
        V = bumpy.V
        for _ in range(4):
            V = sm.reference_step(V)
        assert len(calls) == 1, method
    calls.clear()
    sm = meshsmooth.smoother(bumpy, "taubin", weights="inverse-distance")
    V = bumpy.V
    for _ in range(4):
        V = sm.reference_step(V)
    assert len(calls) == 8  # recomputed before the lambda and the mu step


def test_mcf_factors_once_when_frozen(bumpy, monkeypatch):
    from meshsmooth.numerics import sparse

    calls = count_calls(monkeypatch, mcf, "fast_factor")
    sm = meshsmooth.smoother(bumpy, "mcf", freeze_operator=True)
    list(sm.iterate(bumpy.V, 4))
    assert len(calls) == 1
    calls.clear()
    made = count_calls(monkeypatch, sparse.PatternFactor, "__call__")
    fallbacks = count_calls(monkeypatch, sparse, "fast_factor")
    list(meshsmooth.smoother(bumpy, "mcf").iterate(bumpy.V, 4))
    # weights and mass change with the positions: factored at every step, by LDL^T alone
    assert len(calls) == 0 and len(made) == 4 and len(fallbacks) == 0


def test_normal_mean_builds_rings_once(bumpy, monkeypatch):
    # the kernels read the topology's rings; the reference builds its ring matrix once
    calls = count_calls(monkeypatch, normal_filter, "face_ring_matrix")
    sm = meshsmooth.smoother(bumpy, "normal-mean", cg_steps=3)
    list(sm.iterate(bumpy.V, 3))
    assert len(calls) == 0
    V = bumpy.V
    for _ in range(3):
        V = sm.reference_step(V)
    assert len(calls) == 1


@pytest.mark.parametrize(("method", "weights"), VARIANTS, ids=IDS)
def test_boundary_fixed_by_default_and_free_with_the_option(bumpy, method, weights):
    boundary = bumpy.topology.boundary_vertices
    fixed = meshsmooth.smooth(bumpy, method=method, weights=weights, iterations=2)
    np.testing.assert_array_equal(fixed.V[boundary], bumpy.V[boundary])
    free = meshsmooth.smooth(bumpy, method=method, weights=weights, iterations=2,
                             fix_boundary=False)
    assert np.abs(free.V[boundary] - bumpy.V[boundary]).max() > 1e-5


# -- errors -----------------------------------------------------------------------------------
def test_unknown_method_lists_the_valid_ones(bumpy):
    with pytest.raises(ParameterError, match=r"unknown method 'foo'; valid: laplacian, taubin, "
                                             r"bilaplacian, mcf, normal-mean"):
        meshsmooth.smoother(bumpy, "foo")


def test_unknown_parameter_lists_the_valid_ones(bumpy):
    with pytest.raises(ParameterError, match=r"taubin: unknown parameter 'dt'; valid: lam, mu, "
                                             r"freeze_weights, fix_boundary"):
        meshsmooth.smooth(bumpy, method="taubin", iterations=1, dt=0.1)


@pytest.mark.parametrize(("method", "params", "match"), [
    ("laplacian", {"lam": -0.5}, r"'lam' must be a finite number > 0, got -0.5"),
    ("laplacian", {"lam": "abc"}, r"'lam' must be a finite number"),
    ("laplacian", {"lam": float("nan")}, r"'lam' must be a finite number"),
    ("taubin", {"mu": 0.5}, r"'mu' must be a finite number < 0"),
    ("mcf", {"dt": 0}, r"'dt' must be a finite number > 0"),
    ("mcf", {"mass": "cotan"}, r"'mass' must be one of voronoi, barycentric"),
    ("normal-mean", {"cg_steps": 0}, r"'cg_steps' must be an integer >= 1"),
    ("normal-mean", {"cg_steps": 2.5}, r"'cg_steps' must be an integer"),
    ("laplacian", {"fix_boundary": "maybe"}, r"'fix_boundary' must be true or false"),
    ("laplacian", {"weights": "cot"}, r"unknown weights 'cot'; valid: uniform, inverse-distance"),
    ("mcf", {"weights": "uniform"}, r"mcf: unknown weights 'uniform'; valid: cotangent"),
    ("normal-mean", {"weights": "uniform"}, r"unknown weights 'uniform'; valid: none"),
])
def test_invalid_parameters(bumpy, method, params, match):
    with pytest.raises(ParameterError, match=match):
        meshsmooth.smoother(bumpy, method, **params)


def test_parameters_from_strings(bumpy):
    sm = meshsmooth.smoother(bumpy, "mcf", dt="0.5", preserve_volume="false",
                             fix_boundary="no", freeze_operator="1")
    assert sm.params == {"dt": 0.5, "mass": "voronoi", "preserve_volume": False,
                         "freeze_operator": True, "fix_boundary": False}
    assert meshsmooth.smoother(bumpy, "normal-mean", cg_steps="7").params["cg_steps"] == 7


def test_iterations_must_be_a_non_negative_integer(bumpy):
    for bad in (-1, 2.5, "x", True):
        with pytest.raises(ParameterError, match="iterations must be a non-negative integer"):
            meshsmooth.smooth(bumpy, method="laplacian", iterations=bad)


def test_positions_are_validated(bumpy):
    sm = meshsmooth.smoother(bumpy, "laplacian")
    with pytest.raises(MeshValidationError, match=r"vertices must have shape \(121, 3\)"):
        sm.step(bumpy.V[:-1])
    V = bumpy.V.copy()
    V[7, 1] = np.nan
    with pytest.raises(MeshValidationError, match="vertex 7 has a non-finite coordinate"):
        sm.step(V)


def test_smooth_argument_errors(bumpy):
    with pytest.raises(ParameterError, match="faces F are needed"):
        meshsmooth.smooth(bumpy.V, method="laplacian", iterations=1)
    with pytest.raises(ParameterError, match="give faces F only with a vertex array"):
        meshsmooth.smooth(bumpy, bumpy.F, method="laplacian", iterations=1)
    with pytest.raises(MeshValidationError,
                       match=r"^mesh must be a Mesh, a \(V, F\) pair, .*, got str$"):
        meshsmooth.smoother("not a mesh", "laplacian")


def test_preserve_volume_needs_a_closed_mesh(bumpy):
    with pytest.raises(ParameterError, match="preserve_volume needs a closed mesh; this one has "
                                             r"40 boundary edges"):
        meshsmooth.smoother(bumpy, "mcf", preserve_volume=True)


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_a_diverging_step_raises_instead_of_returning_inf(bumpy):
    sm = meshsmooth.smoother(bumpy, "bilaplacian", lam=1e300, allow_unstable=True)
    with pytest.raises(SmoothingError, match=r"bilaplacian \(uniform\): diverged at iteration 1"
                                             r": .*; stable range: 0 < lam <= 0.5"):
        list(sm.iterate(bumpy.V, 3))
    assert issubclass(SmoothingError, MeshsmoothError)


def test_smoothers_from_vertex_face_pairs(bumpy):
    a = meshsmooth.smoother((bumpy.V, bumpy.F), "taubin").step()
    b = meshsmooth.smoother(bumpy, "taubin").step()
    np.testing.assert_array_equal(a, b)


def test_mcf_factor_falls_back_to_pivoting_and_reports_singular_systems():
    import scipy.sparse as sp

    needs_pivoting = sp.csc_matrix(np.array([[0.0, 2.0], [2.0, 1.0]]))
    rhs = np.array([[2.0], [3.0]])
    np.testing.assert_allclose(mcf.factor(needs_pivoting)(rhs), [[1.0], [1.0]], atol=1e-15)
    with pytest.raises(SmoothingError, match="mcf: the implicit system is singular"):
        mcf.factor(sp.csc_matrix(np.array([[1.0, 1.0], [1.0, 1.0]])))(rhs)


def test_smooth_of_arrays_reads_them_in_place_and_returns_new_positions(bumpy):
    """smooth(V, F) validates and reads the caller's arrays without copying them, and leaves
    them, their flags and their values as they were; its result shares no memory with them
    and equals smoothing the Mesh (which copies); bad input is refused as Mesh refuses it."""
    V, F = np.array(bumpy.V), np.array(bumpy.F)
    V0, F0 = V.copy(), F.copy()
    out = meshsmooth.smooth(V, F, method="taubin", iterations=3)
    assert V.flags.writeable and F.flags.writeable
    assert np.array_equal(V, V0) and np.array_equal(F, F0)
    assert not np.shares_memory(out, V) and out.flags.writeable
    assert np.array_equal(out, meshsmooth.smooth(Mesh(V, F), method="taubin", iterations=3).V)
    out[:] = 0.0  # the caller owns the result
    assert np.array_equal(V, V0)
    F[0, 1] = F[0, 0]
    with pytest.raises(MeshValidationError, match=r"^face 0 .* repeats a vertex"):
        meshsmooth.smooth(V, F, method="taubin", iterations=3)
    V[3, 1] = np.nan
    with pytest.raises(MeshValidationError, match=r"^vertex 3 has a non-finite coordinate"):
        meshsmooth.smooth(V, F0, method="taubin", iterations=3)


def test_kernel_promises_belong_to_the_class_that_defines_the_kernel_step(bumpy):
    """kernel_bounds, kernel_keeps_fixed and kernel_keeps_input describe the _kernel_step
    of the class that sets them: a subclass with its own _kernel_step (the documented
    three-argument one), or with its own hook that the step calls, starts from False and
    runs past the strided checks; one without inherits them."""
    from meshsmooth.kernels.averaging import averaging_step
    from meshsmooth.methods.laplacian import LaplacianSmoother

    class OwnStep(LaplacianSmoother):
        def _kernel_step(self, X, out, work):
            return averaging_step(X, self._topo, self.weights, self.params["lam"], out=out)

    class SameStep(LaplacianSmoother):
        pass

    from meshsmooth.methods.base import _KERNEL_PROMISES as flags

    assert set(flags) == {"kernel_bounds", "kernel_keeps_fixed", "kernel_keeps_input"}
    assert all(getattr(LaplacianSmoother, f) and getattr(SameStep, f) for f in flags)
    assert not any(getattr(OwnStep, f) for f in flags)
    # a hook the kernel step calls counts as the step itself (MutableDiffusion's _diffuse)
    from meshsmooth.methods.mutable_diffusion import MutableDiffusionSmoother

    class OwnDiffusion(MutableDiffusionSmoother):
        def _diffuse(self, X, out, work):
            return super()._diffuse(X, out, work)

    assert MutableDiffusionSmoother.kernel_keeps_input
    assert not OwnDiffusion.kernel_keeps_input and not OwnDiffusion.kernel_keeps_fixed
    n = CHECK_STRIDE + 1  # past the strided check, which takes the box on the way
    want = LaplacianSmoother(bumpy).run(bumpy.V, n)
    for cls in (OwnStep, SameStep):
        np.testing.assert_array_equal(cls(bumpy).run(bumpy.V, n), want)
