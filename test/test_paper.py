"""The paper's experiments at reduced size (`make paper` is the full run): the outputs'
structure and the qualitative claims of the baseline comparison (A) and the uncertainty
landscapes (B). The generalisation part (C) is the scenario suite, tested per scenario in
test_scenario_suite.py. No ROS.

Claims that do not hold with the current core are listed in KNOWN_MISSES (strict xfails: a
fix fails the test until the entry is removed); docs/results.md has the full figures and
a hypothesis for each.
"""

import json

import numpy as np
import pytest

from aicon_ros.experiments import compare as C
from aicon_ros.experiments import landscape as L
from aicon_ros.experiments import paper as P

TRIALS, STEPS = 6, 140  # window: steps 100-140
KNOWN_MISSES = {
    "moving_fixed_plateaus_higher": "Fixed-Strategy tracks the moving target about as well",
    "moving_parallax_diverges": "Parallax-Only lags at a steady offset (v / its gain), also "
                                "over 1200 steps",
}
A_CLAIMS = ([f"stationary_converges:{m}" for m in C.LABELS]
            + ["stationary_all_converge", "moving_aicon_low", "moving_fixed_plateaus_higher",
               "moving_parallax_diverges", "moving_ppo_no_better", "moving_rppo_closer"])
B_CLAIMS = ["ablation_no_r3_longitudinal", "ablation_no_r4_lateral", "size_sweep_continuous"]


def _ids(ids):
    return [pytest.param(i, marks=pytest.mark.xfail(reason=KNOWN_MISSES[i], strict=True))
            if i in KNOWN_MISSES else i for i in ids]


@pytest.fixture(scope="module")
def compare(tmp_path_factory):
    # through run_paper, as `make paper` runs part A (its compile levels included)
    out = tmp_path_factory.mktemp("compare")
    summaries, walls = P.run_paper(["paper", "--trials", str(TRIALS)], out=out,
                                   doc=out / "results.md", trials=TRIALS, steps=STEPS,
                                   parts=("A",))
    assert list(walls) == ["A compare"] and summaries["B"] is None
    return out, summaries["A"]


@pytest.fixture(scope="module")
def landscape():
    res = L.run_landscape(trials=2, sizes=(0.2, 1.0, 3.0), closed_loop_cases=())
    return res


def test_compare_outputs_have_the_documented_structure(compare):
    out, s = compare
    on_disk = json.loads((out / "compare.json").read_text())
    assert on_disk["claims"] == s["claims"]
    assert (out / "compare.png").stat().st_size > 10_000
    # the layout: {method: {condition: {task_error, ci99, trials}}, "claims": [...]}
    assert set(on_disk) == set(C.LABELS) | {"claims", "run"}
    assert on_disk["aicon"]["moving"]["task_error"] == s["aicon"]["moving"]["task_error"]
    assert set(C.methods(on_disk)) == set(C.LABELS)
    for m, conds in C.methods(on_disk).items():
        assert set(conds) == set(C.CONDITIONS)
        for v in conds.values():
            lo, hi = v["ci99"]
            assert lo <= v["task_error"] <= hi and v["trials"] == TRIALS
            assert ("estimate_error" in v) == (m in C.ESTIMATORS)
    assert [c["id"] for c in s["claims"]] == A_CLAIMS
    for c in s["claims"]:
        assert isinstance(c["holds"], bool) and c["evidence"] and c["claim"]
    assert s["run"]["trial_steps_per_s"] > 0 and s["run"]["trials"] == TRIALS
    doc = (out / "results.md").read_text()
    assert "## A. Composition enables the task" in doc and "## C." not in doc
    assert "compare.png)" in doc  # the figure, relative to the document


def test_compare_claims_follow_the_numbers():
    """A claim is computed from the table: worsening one number flips it."""
    base = {m: {"stationary": {"task_error": 0.05, "ci99": [0.04, 0.06], "worst_trial": 0.1}}
            for m in C.LABELS}
    ok = {c["id"]: c["holds"] for c in C.claims(base, 10.0, {"moving": {"task_error": 0.5}})}
    assert ok["stationary_all_converge"] and ok["stationary_converges:ppo"]
    base["ppo"]["stationary"]["ci99"] = [0.04, 0.6]
    bad = {c["id"]: c["holds"] for c in C.claims(base, 10.0, {"moving": {"task_error": 0.5}})}
    assert not bad["stationary_all_converge"] and not bad["stationary_converges:ppo"]
    assert not bad["moving_aicon_low"]  # no moving figures: cannot hold


@pytest.mark.parametrize("cid", _ids(A_CLAIMS))
def test_compare_claim_holds(compare, cid):
    claim = {c["id"]: c for c in compare[1]["claims"]}[cid]
    assert claim["holds"], claim


@pytest.mark.parametrize("cid", _ids(B_CLAIMS))
def test_landscape_claim_holds(landscape, cid):
    claim = {c["id"]: c for c in landscape["claims"]}[cid]
    assert claim["holds"], claim


def test_landscape_is_the_lookahead_uncertainty_and_its_gradient(landscape):
    m = landscape["maps"]["base"]
    assert m["sigma_d"].shape == (L.GRID, L.GRID) and np.all(m["sigma_d"] > 0)
    # Standing still teaches nothing: the centre of the grid is the most uncertain point.
    c = L.GRID // 2
    assert m["sigma_d"][c, c] == pytest.approx(m["sigma_d"].max())
    # The gradient agrees with finite differences of sigma_d^2 on the grid (lateral axis).
    h = m["v_lat"][1] - m["v_lat"][0]
    s2 = m["sigma_d"] ** 2
    fd = (s2[c + 3, c + 4] - s2[c + 3, c + 2]) / (2 * h)
    assert m["grad_lat"][c + 3, c + 3] == pytest.approx(fd, rel=0.2)
    s = L.summary(landscape)
    assert set(s["ablation"]) == set(L.ABLATIONS)
    assert [r for r, _ in s["size_sweep"]] == [0.2, 1.0, 3.0]


def test_results_document_lists_claims_and_hypotheses(compare, landscape):
    _, a = compare
    b = L.summary(landscape)
    doc = P.document("aicon-experiment paper --trials 6", P.versions(), {"A compare": 1.0},
                     a, b, None, "results")
    assert doc.startswith("# Results") and "`aicon-experiment paper --trials 6`" in doc
    assert "jax " in doc and "![baseline comparison](results/compare.png)" in doc
    for c in a["claims"] + b["claims"]:
        assert c["claim"].replace("|", "\\|") in doc  # escaped inside the markdown table
    for c in a["claims"]:
        if not c["holds"]:
            assert P._hypothesis_for_claim(c["id"]) in doc


def test_cli_rejects_too_few_trials_or_steps():
    from aicon_ros.experiments.cli import main

    for argv in (["compare", "--trials", "1"], ["paper", "--steps", "1"]):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2


@pytest.mark.parametrize("nees, why, expected", [
    (2.3, "5.9 % of steps outside 3 sigma (allowed 5 %)", "heavy tails"),
    (5.0, "NEES 5.00 outside [0.3, 3]", "over-confident"),
    (0.1, "NEES 0.10 outside [0.3, 3]", "under-confident"),
])
def test_scenario_hypothesis_reads_the_miss(nees, why, expected):
    """A miss on the share outside 3 sigma with the mean NEES in band is not called
    over-confidence (the mean says otherwise); a NEES outside the band is named by its side."""
    row = {"why": why, "nees": nees, "task_error": 0.1, "estimate_error": 0.1,
           "criterion": {"expect": "pass", "nees": [0.3, 3.0]}}
    assert expected in P.scenario_hypothesis(row)
