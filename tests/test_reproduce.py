"""The checks of the paper's findings, on constructed results whose answers are known."""

import numpy as np
import pytest

from meshsmooth import models
from meshsmooth.study.compare import Comparison
from meshsmooth.study.protocol import CurveResult
from meshsmooth.study.reproduce import evaluate_claims, steady_state_iterations

ALL = [("laplacian", "uniform"), ("taubin", "uniform"), ("taubin", "inverse-distance"),
       ("taubin", "cotangent"), ("bilaplacian", "uniform"), ("mcf", "cotangent"),
       ("normal-mean", None)]


def _result(method, weights, low_v, low_n, *, at=5, late_n=None, spi=0.01):
    """A result whose curves dip to ``low_v``/``low_n`` at t = ``at`` (so τ = at)."""
    t = np.arange(6 * at + 1, dtype=float)
    E_v = 1.0 + (low_v - 1.0) * np.exp(-((t - at) / at) ** 2) * (t <= at) + (t > at) * (
        low_v + 1e-3 * (t - at))
    E_n = 1.0 + (low_n - 1.0) * np.exp(-((t - at) / at) ** 2) * (t <= at) + (t > at) * (
        low_n + (late_n if late_n is not None else 1e-3) * (t - at) / (4 * at))
    return CurveResult.from_curves(method, weights, {}, E_v, E_n, spi)


def _comparison(values):
    """``values``: (method, weights) -> (E_v min, E_n min, E_n rise to 5τ, s/it)."""
    results = [_result(m, w, *values[(m, w)][:2], late_n=values[(m, w)][2],
                       spi=values[(m, w)][3]) for m, w in ALL]
    return Comparison(None, None, results)


def _paper_like():
    sharp = {("laplacian", "uniform"): (0.5, 0.5, 0.3, 1e-4),
             ("taubin", "uniform"): (0.45, 0.45, 0.2, 2e-4),
             ("taubin", "inverse-distance"): (0.3, 0.3, 0.1, 3e-4),
             ("taubin", "cotangent"): (0.4, 0.4, 0.1, 4e-4),
             ("bilaplacian", "uniform"): (0.35, 0.35, 0.15, 2e-4),
             ("mcf", "cotangent"): (0.6, 0.6, 0.4, 1e-4),
             ("normal-mean", None): (0.32, 0.2, 0.01, 1e-1)}
    sphere = dict(sharp)
    sphere[("mcf", "cotangent")] = (0.1, 0.1, 0.1, 1e-4)
    bunny = dict(sharp)
    bunny[("taubin", "cotangent")] = (0.2, 0.1, 0.1, 4e-4)
    return {"sphere": (None, _comparison(sphere)), "sharp": (None, _comparison(sharp)),
            "bunny": (None, _comparison(bunny))}


def test_every_claim_holds_on_results_shaped_like_the_paper():
    claims = evaluate_claims(_paper_like(), steady_state=40)
    assert [c["id"] for c in claims] == [1, 2, 3, 4, 5, 6]
    assert all(c["holds"] for c in claims), [c for c in claims if not c["holds"]]
    assert all(set(c) == {"id", "claim", "holds", "evidence"} for c in claims)


def test_each_claim_fails_when_its_finding_is_contradicted():
    runs = _paper_like()
    # 1: MCF no longer lowest on the sphere
    sphere = runs["sphere"][1]
    sphere.results[0] = _result("laplacian", "uniform", 0.05, 0.05)
    # 3: Laplacian lowest E_n at 5τ on the sharp model (E_n rises less than normal-mean)
    sharp = runs["sharp"][1]
    sharp.results[6] = _result("normal-mean", None, 0.32, 0.2, late_n=0.5, spi=1e-1)
    # 4: bilaplacian best on the bunny
    bunny = runs["bunny"][1]
    bunny.results[4] = _result("bilaplacian", "uniform", 0.05, 0.05)
    claims = {c["id"]: c["holds"] for c in evaluate_claims(runs, steady_state=80)}
    assert claims == {1: False, 2: True, 3: False, 4: False, 5: False, 6: True}


def test_speed_claim_reads_wall_time_to_tau():
    runs = _paper_like()
    for name in ("sharp", "bunny"):
        # MCF now ten times slower per iteration than normal-mean: claim 6 cannot hold
        r = runs[name][1].results
        r[5] = _result("mcf", "cotangent", 0.6, 0.6, spi=1.0)
    (c6,) = [c for c in evaluate_claims(runs, steady_state=40) if c["id"] == 6]
    assert not c6["holds"] and "wall time to τ" in c6["evidence"]


def test_steady_state_is_the_first_iteration_below_the_threshold():
    from meshsmooth import smooth

    mesh = models.icosphere(2)
    h = mesh.mean_edge_length
    # mean vertex move of each Laplacian iteration, measured independently
    states = [mesh.V] + [smooth(mesh, method="laplacian", iterations=t).V for t in range(1, 9)]
    moves = [np.linalg.norm(b - a, axis=1).mean() / h for a, b in zip(states, states[1:])]
    assert all(x > y for x, y in zip(moves, moves[1:]))  # the flow slows down
    threshold = 0.5 * (moves[3] + moves[4])  # between the 4th and the 5th move
    assert steady_state_iterations(mesh, method="laplacian", rtol=threshold) == 5
    assert steady_state_iterations(mesh, method="laplacian", max_iterations=3,
                                   rtol=threshold) is None


def test_claim_1_reports_the_volume_preserving_flow_beside_the_plain_one():
    runs = _paper_like()
    sphere = runs["sphere"][1]
    # the plain flow shrinks the sphere: its minimum of E_v is no longer the lowest ...
    sphere.results[5] = _result("mcf", "cotangent", 0.9, 0.1)
    # ... while the volume-preserving one, run as an extra variant, is lowest in both
    kept = _result("mcf", "cotangent", 0.05, 0.08)
    kept.params = {"preserve_volume": True}
    sphere.results.append(kept)
    (c1,) = [c for c in evaluate_claims(runs, steady_state=40) if c["id"] == 1]
    assert not c1["holds"]
    assert "With volume preservation" in c1["evidence"] and "the finding holds" in c1["evidence"]
    # the extra variant never stands in for the plain flow in the other claims
    assert "min E_v 0.05" in c1["evidence"] and "mcf (cotangent) 0.9" in c1["evidence"]
    kept.E_v = [x + 10.0 for x in kept.E_v]  # now worse than everyone by E_v
    (c1,) = [c for c in evaluate_claims(runs, steady_state=40) if c["id"] == 1]
    assert "does not hold either" in c1["evidence"]


def test_variant_labels_name_weights_and_given_parameters():
    from meshsmooth.study.protocol import variant_label

    assert variant_label("normal-mean") == "normal-mean"
    assert variant_label("taubin", "cotangent") == "taubin (cotangent)"
    assert (variant_label("mcf", "cotangent", {"preserve_volume": True, "dt": 0.5})
            == "mcf (cotangent) [preserve_volume, dt=0.5]")


def test_speed_claim_needs_a_strict_ordering():
    # equal wall times (every run stopped at once, say) are no evidence of an ordering, even
    # when the methods happen to be listed in the paper's order
    runs = _paper_like()
    for name in ("sharp", "bunny"):
        for r in runs[name][1].results:
            r.seconds_per_iteration = 0.0
    (c6,) = [c for c in evaluate_claims(runs, steady_state=40) if c["id"] == 6]
    assert not c6["holds"]


def test_compare_refuses_fewer_than_one_iteration():
    from meshsmooth.methods.base import ParameterError
    from meshsmooth.study.compare import compare

    mesh = models.get("sphere")
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ParameterError, match="max_iterations must be a whole number >= 1"):
            compare(mesh, mesh, variants=[("laplacian", "uniform")], max_iterations=bad)


def test_reproduction_end_to_end_writes_claims_read_from_its_own_results(tmp_path):
    import json

    from meshsmooth.study.reproduce import write_reproduction

    out = write_reproduction(tmp_path / "rep", max_iterations=6, figures=False)
    claims = json.loads((tmp_path / "rep" / "claims.json").read_text())
    assert claims == out["claims"] and [c["id"] for c in claims] == [1, 2, 3, 4, 5, 6]
    sharp = json.loads((tmp_path / "rep" / "sharp" / "results.json").read_text())["results"]
    # claim 3's evidence lists E_n(5τ) of the sharp experiment's five paper methods, lowest first
    by_label = {r["label"]: r["E_n_at_5tau"] for r in sharp}
    paper = ["laplacian (uniform)", "mcf (cotangent)", "taubin (inverse-distance)",
             "bilaplacian (uniform)", "normal-mean"]
    want = ", ".join(f"{lbl} {by_label[lbl]:.4g}" for lbl in sorted(paper, key=by_label.get))
    (c3,) = [c for c in claims if c["id"] == 3]
    assert c3["evidence"] == f"E_n(5τ): {want}"
    assert c3["holds"] == (min(paper, key=by_label.get) == "normal-mean")
    # the sphere experiment ran the volume-preserving flow besides the plain one
    sphere = json.loads((tmp_path / "rep" / "sphere" / "results.json").read_text())["results"]
    assert [r["params"]["preserve_volume"] for r in sphere if r["method"] == "mcf"] == [False, True]
