"""The automatic stop: noise estimate and discrepancy monitor (meshsmooth.autostop)."""

from __future__ import annotations

import numpy as np
import pytest

import meshsmooth as ms
from meshsmooth.autostop import DiscrepancyMonitor, estimate_noise

from conftest import grid_mesh


@pytest.mark.parametrize("sigma", [0.1, 0.2, 0.3])
def test_noise_estimate_recovers_normal_noise_on_a_plane(sigma):
    # on a plane the umbrella residual has no curvature term: the estimate is unbiased up to
    # the tilt of the noisy normals, which is second order in sigma
    plane = grid_mesh(60, 60)
    noisy = ms.add_noise(plane, sigma=sigma, seed=3)
    estimate = estimate_noise(noisy) / plane.mean_edge_length
    assert estimate == pytest.approx(sigma, rel=0.12)


def test_noise_estimate_is_zero_on_a_plane_and_ignores_a_few_outliers():
    plane = grid_mesh(30, 30)
    assert estimate_noise(plane) == pytest.approx(0.0, abs=1e-12)
    V = plane.V.copy()
    V[::97, 2] += 5.0 * plane.mean_edge_length        # ~1 % of the vertices, far out
    assert estimate_noise(plane.with_vertices(V)) < 0.05 * plane.mean_edge_length


def test_noise_estimate_scales_with_the_mesh_and_ignores_rigid_motions():
    noisy = ms.add_noise(ms.models.get("blob"), sigma=0.3, seed=2)
    s = estimate_noise(noisy)
    c, q = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -q, 0], [q, c, 0], [0, 0, 1.0]])
    moved = noisy.with_vertices(2.5 * noisy.V @ R.T + [1.0, -2.0, 3.0])
    assert estimate_noise(moved) == pytest.approx(2.5 * s, rel=1e-9)


def test_discrepancy_is_the_rms_normal_displacement():
    plane = grid_mesh(20, 20)
    monitor = DiscrepancyMonitor(plane, 1.0)
    h = plane.mean_edge_length
    # every vertex lifted by 0.3 h along the plane's normal: D = 0.3 whatever the areas
    assert monitor.displacement(plane.V + [0, 0, 0.3 * h]) == pytest.approx(0.3, rel=1e-12)
    # a tangential move is invisible to D
    assert monitor.displacement(plane.V + [0.4 * h, -0.2 * h, 0]) == pytest.approx(0, abs=1e-12)


@pytest.mark.parametrize("method", ["laplacian", "taubin", "normal-mean"])
def test_run_auto_is_run_with_the_count_it_chose(method):
    noisy = ms.add_noise(ms.models.get("blob"), sigma=0.3, seed=5)
    sm = ms.smoother(noisy, method)
    auto = sm.run(noisy.V, "auto")
    chosen = sm.auto_stop
    assert chosen.criterion in ("discrepancy", "plateau") and chosen.iterations >= 1
    np.testing.assert_array_equal(auto, sm.run(noisy.V, chosen.iterations))
    assert chosen.displacement == pytest.approx(
        DiscrepancyMonitor(noisy, sm.auto_stop_factor, fixed=sm.fixed).displacement(auto),
        rel=1e-9)
    if chosen.criterion == "plateau":
        assert chosen.displacement < chosen.target
        return
    # the stop is the iteration whose displacement is closest to the target
    monitor = DiscrepancyMonitor(noisy, sm.auto_stop_factor, fixed=sm.fixed)
    before = monitor.displacement(sm.run(noisy.V, chosen.iterations - 1))
    after = monitor.displacement(sm.run(noisy.V, chosen.iterations + 1))
    assert before < chosen.target or chosen.iterations == 1
    assert abs(chosen.displacement - chosen.target) <= abs(after - chosen.target)
    assert chosen.displacement == pytest.approx(monitor.displacement(auto), rel=1e-9)


def test_auto_stop_on_a_clean_plane_does_not_move_it():
    plane = grid_mesh(20, 20, jitter=0.3, seed=1)     # a plane: no noise, nothing to remove
    sm = ms.smoother(plane, "laplacian", fix_boundary=True)
    out = sm.run(None, "auto")
    assert sm.auto_stop.noise == pytest.approx(0.0, abs=1e-12)
    assert np.abs(out[:, 2]).max() == 0.0


def test_smooth_full_output_and_the_cli_report_the_chosen_count(tmp_path):
    from meshsmooth.cli import main

    noisy = ms.add_noise(ms.models.get("blob"), sigma=0.3, seed=5)
    out, auto = ms.smooth(noisy, method="taubin", iterations="auto", full_output=True)
    assert auto.iterations >= 1
    np.testing.assert_array_equal(
        out.V, ms.smooth(noisy, method="taubin", iterations=auto.iterations).V)
    assert ms.smooth(noisy, method="taubin", iterations=3, full_output=True)[1] is None
    src, dst = tmp_path / "noisy.obj", tmp_path / "out.obj"
    ms.save(noisy, src)
    assert main(["smooth", str(src), str(dst), "--method", "taubin", "--iterations", "auto"]) == 0
    np.testing.assert_allclose(ms.load(dst).V, out.V, atol=1e-9 * noisy.bbox_diagonal)


@pytest.mark.parametrize("method,weights", [("laplacian", None), ("taubin", "inverse-distance"),
                                            ("bilaplacian", None), ("mcf", None)])
def test_auto_stop_is_close_to_tau_on_the_shared_fandisk_pair(shared_mesh, method, weights):
    from meshsmooth.metrics import Reference
    from meshsmooth.study.protocol import run_curve

    ref, noisy = shared_mesh("pairs/Fandisk0.3/original.obj"), shared_mesh("pairs/Fandisk0.3/noisy.obj")
    reference = Reference(ref)
    curve = run_curve(reference, noisy, method, weights=weights, max_iterations=200)
    sm = ms.smoother(noisy, method, weights=weights)
    En_auto = reference.E_n(noisy.with_vertices(sm.run(noisy.V, "auto")))
    assert En_auto < curve.E_n[0]
    assert En_auto <= 1.3 * curve.E_n_at_tau


def test_a_method_with_an_article_schedule_stops_at_its_default_run():
    noisy = ms.add_noise(ms.models.icosphere(2), sigma=0.3, seed=2)
    sm = ms.smoother(noisy, "l0", lam=0.2)            # lam given: only the count is chosen
    out = sm.run(noisy.V, "auto")
    assert (sm.auto_stop.criterion, sm.auto_stop.iterations) == ("schedule",
                                                                  type(sm).default_iterations)
    np.testing.assert_array_equal(out, ms.smoother(noisy, "l0").run(noisy.V, sm.auto_stop.iterations))
    assert sm.auto_stop.parameters == {} and sm.auto_stop.selection is None


@pytest.mark.parametrize("method", ["laplacian", "taubin", "sun07"])
def test_the_curves_of_compare_mark_the_iteration_run_auto_chooses(method):
    from meshsmooth.metrics import Reference
    from meshsmooth.study.protocol import run_curve

    clean = ms.models.get("cad-part")
    noisy = ms.add_noise(clean, sigma=0.3, seed=1)
    curve = run_curve(Reference(clean), noisy, method)
    # the curve is run with the default parameters: so is the automatic stop, the main
    # parameter given (not searched)
    cls = ms.methods.registry.get(method)
    spec = cls.auto_parameter
    given = {} if spec is None else {spec.name: cls.resolve_params({})[spec.name]}
    sm = ms.smoother(noisy, method, **given)
    sm.run(noisy.V, "auto")
    assert (curve.auto_iterations, curve.auto_criterion) == (sm.auto_stop.iterations,
                                                             sm.auto_stop.criterion)
    assert curve.E_n_at_auto == curve.E_n[curve.auto_iterations]


def test_the_stop_decided_on_a_recorded_discrepancy_curve_is_the_one_of_the_run():
    # the sweep report decides the stop again on the stored D(t): it must be run_auto's
    from meshsmooth.autostop import decide
    from meshsmooth.metrics import Reference
    from meshsmooth.study.protocol import run_curve, states_at

    clean = ms.models.get("blob")
    noisy = ms.add_noise(clean, sigma=0.3, seed=2)
    for method in ("taubin", "normal-mean"):
        curve = run_curve(Reference(clean), noisy, method)
        sm = ms.smoother(noisy, method)
        sm.run(noisy.V, "auto")
        target = sm.auto_stop_factor * curve.auto_noise
        assert decide(curve.discrepancy, target, plateau=sm.auto_plateau) == (
                                                     sm.auto_stop.iterations,
                                                     sm.auto_stop.criterion)
        # D recorded along the curve is the normal displacement of the states themselves
        monitor = DiscrepancyMonitor(noisy, 1.0, fixed=sm.fixed)
        for t, V in states_at(noisy, method, [1, 4]).items():
            assert curve.discrepancy[t] == pytest.approx(monitor.displacement(V), rel=1e-9)


def test_the_plateau_needs_a_window_of_small_growth_not_one_step_back():
    from meshsmooth.autostop import decide

    # D falls back once after its first step (a normal filter's refit), then keeps growing
    D = [0.0, 0.28, 0.27, 0.29, 0.31, 0.33, 0.35]
    assert decide(D, 1.0) is None
    # a curve that stopped growing: the window's growth is below 1 % of the first step
    D = [0.0, 0.3, 0.31, 0.312, 0.3125, 0.3126, 0.3127]
    t, criterion = decide(D, 1.0)
    assert criterion == "plateau" and t == 5


def test_the_normal_change_of_a_rotation_is_the_chord_of_its_angle():
    from meshsmooth.autostop import NormalChange

    mesh = ms.models.icosphere(2)
    watch = NormalChange(mesh)
    theta = 0.3
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    # a rotation about z turns a face normal n by |n x z|-scaled chords; the RMS over the
    # sphere's faces, weighted by area, is 2 sin(θ/2) sqrt(mean(1 - n_z^2))
    n = mesh.face_normals
    a = ms.geometry.face_areas(mesh.V, mesh.F)
    expected = 2 * np.sin(theta / 2) * np.sqrt(np.sum(a * (1 - n[:, 2] ** 2)) / a.sum())
    assert watch.update(mesh.V @ R.T) == pytest.approx(expected, rel=1e-9)
    assert watch.update(mesh.V @ R.T) == 0.0           # nothing changed since
    assert watch.update(2.0 * mesh.V @ R.T + 1.0) == pytest.approx(0.0, abs=1e-12)


def test_a_first_step_far_beyond_the_noise_is_not_taken():
    # fine noise in random directions on the CAD part: one windowed-sinc application moves
    # the mesh by 1.4 times the target, and its E_n(1) exceeds the noisy input's
    noisy = ms.add_noise(ms.models.get("cad-part"), sigma=0.1, direction="random", seed=1)
    sm = ms.smoother(noisy, "windowed-sinc")
    out = sm.run(noisy.V, "auto")
    monitor = DiscrepancyMonitor(noisy, 1.0, fixed=sm.fixed)
    first = monitor.displacement(ms.smoother(noisy, "windowed-sinc").run(noisy.V, 1))
    assert first > 1.3 * sm.auto_stop.target
    assert (sm.auto_stop.iterations, sm.auto_stop.criterion) == (0, "discrepancy")
    np.testing.assert_array_equal(out, noisy.V)


def test_a_first_step_that_crosses_the_target_is_taken_in_part():
    # fine noise in random directions on the CAD part: one HC step moves the mesh 1.1-1.2
    # times the target, and its E_n(1) is about the noisy input's; the stop takes the
    # fraction target / D(1) of the step, which lands D on the target
    from meshsmooth.metrics import Reference

    clean = ms.models.get("cad-part")
    noisy = ms.add_noise(clean, sigma=0.1, direction="random", seed=1)
    sm = ms.smoother(noisy, "hc-laplacian")
    out = sm.run(noisy.V, "auto")
    auto = sm.auto_stop
    monitor = DiscrepancyMonitor(noisy, sm.auto_stop_factor, fixed=sm.fixed)
    X1 = ms.smoother(noisy, "hc-laplacian").run(noisy.V, 1)
    first = monitor.displacement(X1)
    assert auto.target <= first <= 1.3 * auto.target
    assert (auto.iterations, auto.criterion) == (1, "partial")
    assert auto.fraction == pytest.approx(auto.target / first, rel=1e-12)
    np.testing.assert_allclose(out, noisy.V + auto.fraction * (X1 - noisy.V),
                               atol=1e-12 * noisy.bbox_diagonal)
    assert monitor.displacement(out) == pytest.approx(auto.target, rel=1e-9)
    reference = Reference(clean)
    assert reference.E_n(noisy.with_vertices(out)) < reference.E_n(noisy)
    # the normal filters fit their vertices to filtered normals: never in part
    assert not ms.methods.registry.get("two-step").auto_partial_step


def test_a_short_automatic_run_keeps_the_input_numbering_and_a_long_one_is_renumbered():
    # renumbering changes no bit of a result: each automatic run equals the fixed run of
    # its length on a fresh smoother, whichever numbering either ran on
    from meshsmooth.methods.laplacian import renumbering_pays

    noisy = ms.add_noise(ms.models.get("cad-part"), sigma=0.3, seed=1)
    renumbered = {}
    for method, weights in [("laplacian", "uniform"), ("taubin", "cotangent")]:
        sm = ms.smoother(noisy, method, weights=weights)
        auto = sm.run(noisy.V, "auto")
        n = sm.auto_stop.iterations
        renumbered[method] = not sm._topo.identity
        # renumbered after an iteration t once renumbering pays for t, the stop seen at
        # iteration n (or n + 1 when it falls back one)
        pays = [renumbering_pays(weights, t, passes=sm.passes_per_iteration)
                for t in (n - 1, n)]
        if pays[0]:
            assert renumbered[method]
        elif not pays[1]:
            assert not renumbered[method]
        np.testing.assert_array_equal(auto, ms.smoother(noisy, method, weights=weights)
                                      .run(noisy.V, n))
        # and a smoother already renumbered (by a series of steps) runs it alike
        stepped = ms.smoother(noisy, method, weights=weights)
        stepped.step(noisy.V)
        assert not stepped._topo.identity
        np.testing.assert_array_equal(stepped.run(noisy.V, "auto"), auto)
    # both paths were taken
    assert renumbered == {"laplacian": False, "taubin": True}


def test_an_automatic_run_keeps_a_numbering_an_earlier_call_chose():
    # a live iterate() generator works in the numbering its smoother had when it started:
    # an automatic run on the same smoother must not renumber under it
    # (a Laplacian flow with cotangent weights: one pass per iteration, so that a first
    # call of 3 iterations still keeps the input numbering; small steps, so that the
    # automatic run goes on for longer)
    noisy = ms.add_noise(ms.models.get("cad-part"), sigma=0.3, seed=1)
    sm = ms.smoother(noisy, "laplacian", weights="cotangent", lam=0.2)
    states = sm.iterate(noisy.V, 3)
    first = next(states)
    assert sm._topo.identity  # a short first call: the input numbering
    sm.run(noisy.V, "auto")
    from meshsmooth.methods.laplacian import renumbering_pays

    # long enough that a fresh smoother would have renumbered
    assert renumbering_pays("cotangent", sm.auto_stop.iterations - 1, passes=1)
    assert sm._topo.identity
    rest = list(states)
    fresh = list(ms.smoother(noisy, "laplacian", weights="cotangent", lam=0.2)
                 .iterate(noisy.V, 3))
    np.testing.assert_array_equal(first, fresh[0])
    for a, b in zip(rest, fresh[1:]):
        np.testing.assert_array_equal(a, b)


def test_an_automatic_run_leaves_the_callers_array_as_it_was_and_names_a_bad_vertex():
    noisy = ms.add_noise(ms.models.get("blob"), sigma=0.3, seed=2)
    V = np.array(noisy.V)
    before = V.copy()
    # the input numbering, a renumbered one (simple: built with the smoother), a search
    for method in ("laplacian", "simple", "bilateral-vertex"):
        sm = ms.smoother(noisy, method)
        X = sm.run(V, "auto")
        assert V.flags.writeable and X.flags.writeable and not np.shares_memory(X, V)
        np.testing.assert_array_equal(V, before)
    # checked before the monitor reads it: on the kernel path in either numbering, on the
    # numpy path (guided-normal), in a parameter search (bilateral-vertex)
    V[7, 1] = np.nan
    V[40, 2] = np.inf
    for method in ("laplacian", "simple", "guided-normal", "bilateral-vertex"):
        with pytest.raises(ms.errors.MeshValidationError, match="vertex 7 has a non-finite"):
            ms.smoother(noisy, method).run(V, "auto")


@pytest.mark.parametrize("method", ["laplacian", "taubin"])
def test_a_sampled_stop_follows_the_run_into_its_renumbering(shared_mesh, method, monkeypatch):
    """A mesh above the sampling threshold (lowered here to the bunny's size): the stop
    measures D at the sampled vertices, through the run's renumbering (Taubin's run goes on
    past the renumbering threshold), and what it reports is D of the returned positions as
    a fresh sampled monitor measures it; the count is close to the one of every vertex."""
    from meshsmooth import autostop

    m = shared_mesh("stanford-bunny.obj")
    noisy = ms.add_noise(ms.Mesh(np.asarray(m.V), np.asarray(m.F)), sigma=0.3, seed=3)
    full = ms.smoother(noisy, method)
    full.run(noisy.V, "auto")
    monkeypatch.setattr(autostop, "SAMPLE_SIZE", 4000)
    monkeypatch.setattr(autostop, "SAMPLED_ABOVE", 10000)
    sm = ms.smoother(noisy, method)
    out = sm.run(noisy.V, "auto")
    chosen = sm.auto_stop
    monitor = DiscrepancyMonitor(noisy, sm.auto_stop_factor, fixed=sm.fixed)
    assert len(monitor.rows) == 4000
    assert chosen.displacement == pytest.approx(monitor.displacement(out), rel=1e-9)
    np.testing.assert_array_equal(out, sm.run(noisy.V, chosen.iterations))
    if method == "taubin":
        assert chosen.iterations >= 12 and not sm._topo.identity  # renumbered on the way
    assert abs(chosen.iterations - full.auto_stop.iterations) <= 1
    assert chosen.noise == pytest.approx(full.auto_stop.noise, rel=0.05)


def test_the_sample_is_taken_among_the_vertices_that_move(shared_mesh, monkeypatch):
    """A mesh above the threshold whose free vertices are few is measured at every vertex;
    one with enough is sampled among its free vertices only, and D of those moved along
    their normals by c is c (the fixed ones weigh nothing)."""
    from meshsmooth import autostop
    from meshsmooth.autostop import _vertex_frame

    m = shared_mesh("stanford-bunny.obj")
    mesh = ms.Mesh(np.asarray(m.V), np.asarray(m.F))
    monkeypatch.setattr(autostop, "SAMPLE_SIZE", 2000)
    monkeypatch.setattr(autostop, "SAMPLED_ABOVE", 10000)
    order = np.argsort(mesh.V[:, 1], kind="stable")  # a band of the bunny moves, the rest not
    few = np.ones(mesh.n_vertices, dtype=bool)
    few[order[:5000]] = False
    assert DiscrepancyMonitor(mesh, 1.0, fixed=few).rows is None
    half = np.ones(mesh.n_vertices, dtype=bool)
    half[order[:20000]] = False
    monitor = DiscrepancyMonitor(mesh, 1.0, fixed=half)
    rows = monitor.rows
    assert len(rows) == 2000 and not half[rows].any()
    assert np.all(np.diff(rows) > 0)
    normals = _vertex_frame(mesh.V, mesh.F)[0]
    c = 0.2 * monitor.scale
    moved = mesh.V + c * np.where(half[:, None], 0.0, normals)
    assert monitor.displacement(moved) == pytest.approx(0.2, rel=1e-12)
    assert monitor.displacement(mesh.V + c * np.where(half[:, None], normals, 0.0)) == 0.0


@pytest.mark.parametrize("sample", [0, -3, 2.5, "all", True])
def test_a_bad_sample_size_is_refused(sample):
    with pytest.raises(ValueError, match="sample must be"):
        DiscrepancyMonitor(ms.models.get("blob"), 1.0, sample=sample)


def test_sample_rows_are_distinct_evenly_spaced_and_only_above_the_threshold():
    from meshsmooth.autostop import sample_rows

    assert sample_rows(1000, 1000, above=0) is None      # as many as there are: every one
    assert sample_rows(5000, 100, above=5000) is None
    for n, size in ((1001, 1000), (10**6 + 7, 16384), (70000, 3)):
        rows = sample_rows(n, size, above=0)
        assert len(rows) == size and rows[0] == 0 and rows[-1] < n
        gaps = np.diff(rows)
        assert gaps.min() >= 1 and gaps.max() - gaps.min() <= 1  # evenly spaced


def test_a_sampled_stop_on_a_smoother_numbered_before_it_starts_renumbered(monkeypatch):
    """A smoother that an earlier long call renumbered starts its automatic run in that
    numbering: the sampled monitor follows it from the first iteration (its rows mapped
    through the renumbering), and the stop, its D and the positions are those of a fresh
    smoother that runs in the input numbering, bit for bit (a sampled D sums in the
    sample's order, whatever the numbering)."""
    from meshsmooth import autostop

    monkeypatch.setattr(autostop, "SAMPLE_SIZE", 300)
    monkeypatch.setattr(autostop, "SAMPLED_ABOVE", 500)
    noisy = ms.add_noise(ms.models.get("blob"), sigma=0.3, seed=6)
    assert noisy.n_vertices > 500
    numbered = ms.smoother(noisy, "laplacian")
    numbered.run(noisy.V, 500)  # a long first call: reverse Cuthill-McKee
    assert not numbered._topo.identity
    fresh = ms.smoother(noisy, "laplacian")
    ours, theirs = numbered.run(noisy.V, "auto"), fresh.run(noisy.V, "auto")
    assert not numbered._topo.identity and fresh._topo.identity
    assert len(DiscrepancyMonitor(noisy, 1.0).rows) == 300
    assert numbered.auto_stop == fresh.auto_stop
    np.testing.assert_array_equal(ours, theirs)


def test_the_stop_sample_is_kept_on_the_topology_and_gives_a_fresh_meshs_monitor(monkeypatch):
    """The position-free part of the set-up (sample, faces at it, degrees, boundary) is
    built once per topology and fixed vertices: a second monitor gets the same object, and
    its noise, normals and D are those of a monitor on a new Mesh, bit for bit; other fixed
    vertices give another sample, again that of a new Mesh."""
    from meshsmooth import autostop
    from meshsmooth.autostop import stop_sample

    monkeypatch.setattr(autostop, "SAMPLE_SIZE", 300)
    monkeypatch.setattr(autostop, "SAMPLED_ABOVE", 500)
    noisy = ms.add_noise(ms.models.get("blob"), sigma=0.3, seed=7)
    moved = ms.smoother(noisy, "laplacian").run(noisy.V, 3)
    fixed = np.zeros(noisy.n_vertices, dtype=bool)
    fixed[::7] = True
    for mask in (None, fixed, ~fixed):
        kept = stop_sample(noisy, mask)
        assert stop_sample(noisy, None if mask is None else mask.copy()) is kept
        first, again = (DiscrepancyMonitor(noisy, 1.0, fixed=mask) for _ in range(2))
        new = DiscrepancyMonitor(ms.Mesh(noisy.V, noisy.F), 1.0, fixed=mask)
        if mask is not None and mask.sum() > noisy.n_vertices // 2:
            assert first.rows is None  # too few vertices move: every vertex counts
        else:
            assert len(first.rows) == 300
            assert mask is None or not mask[first.rows].any()
        for m in (again, new):
            np.testing.assert_array_equal(m.rows, first.rows)
            assert (m.noise, m.scale, m.target) == (first.noise, first.scale, first.target)
            np.testing.assert_array_equal(m._n, first._n)
            assert m.displacement(moved) == first.displacement(moved)
    # runs that alternate between keys (a sampled stop and one at every vertex, as the
    # benchmark's do) keep each other's samples
    kept = [stop_sample(noisy, mask) for mask in (None, fixed)]
    assert stop_sample(noisy, None, sample=None).rows is None
    assert all(stop_sample(noisy, mask) is k for mask, k in zip((None, fixed), kept))
