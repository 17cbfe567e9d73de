"""The paper's experiments at reduced size (`make paper` is the full run): the outputs'
structure and the claims of the baseline comparison (A), the uncertainty landscapes (B) and
the paper's Fig. 4 (F4, the base model's runs batched with A's AICON: one compiled runner); the
generalisation part (C) is the scenario suite, tested per scenario in test_scenario_suite.py.
Then the committed full-size claims (docs/results/claims.json, written by `make paper`): each
holds unless it is a known miss. No ROS.

Claims that do not hold are listed in KNOWN_MISSES (this reduced run) and FULL_SIZE_MISSES (the
committed results): strict xfails, so a fix fails the test until the entry is removed, and a
regenerated docs/results/ whose claims changed fails it until the lists say so. docs/results.md
has the full figures and a hypothesis for each miss.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from aicon_ros.experiments import compare as C
from aicon_ros.experiments import landscape as L
from aicon_ros.experiments import paper as P

TRIALS, STEPS = 6, 300  # episode seeds 0-5 (the tests'); 300 steps: A shares F4's runner
CLAIMS_JSON = Path(__file__).resolve().parents[1] / "docs" / "results" / "claims.json"
KNOWN_MISSES = {  # at this size (6 trials, seeds 0-5); the full run's are FULL_SIZE_MISSES
    "moving_rppo_matches_asymptotically": "RecurrentPPO trails the moving target at a steady "
                                          "offset (0.49 m over the last 50 steps, AICON 0.19)",
    "moving_parallax_diverges": "Parallax-Only lags at a steady offset (v / its gain)",
    "moving_parallax_estimate_diverges": "its estimate does not grow within 300 steps",
    "aicon_rebalances": "AICON hardly moves laterally while it tracks the moving target",
    "no_r3_no_lateral_reduction": "without R3 the lateral derivative is about a third of the "
                                  "full model's (the bearing's own route)",
    "fig4_base_explores_while_uncertain": "the approach's lateral share is about 0.047, the "
                                          "reading asks 0.05",
    "fig4_disturbance_raises_sigma_and_action:disturbance_actuation": "6 trials: the 99 % "
    "interval of the action's difference reaches below 0 (holds at 100)",
    "fig4_small_more_lateral_than_large": "the approach is as longitudinal for the small target",
}
FULL_SIZE_MISSES = {  # docs/results/claims.json (100 trials, seeds 100-199); results.md says why
    "moving_rppo_matches_asymptotically": "RecurrentPPO 0.49 m over the last 50 steps, AICON 0.21",
    "moving_parallax_diverges": "Parallax-Only lags at a steady offset (growth 1.10)",
    "moving_parallax_estimate_diverges": "its estimation error does not grow (growth 0.63)",
    "aicon_rebalances": "no lateral motion while tracking, uncertain or certain",
    "no_r3_no_lateral_reduction": "without R3 the lateral derivative is 35 % of the base's",
    "size_and_ablation_same_shift": "the large target's shift is not clear of 0",
    "fig4_base_explores_while_uncertain": "lateral share approaching 0.048, the reading 0.05",
    "fig4_unmodified_model_appropriate": "disturbance_drift: 5.3 % outside 3 sigma (5 % allowed)",
    "fig4_small_more_lateral_than_large": "the small target's approach is the more longitudinal",
    "fig6_e2_rotates_for_lateral_motion": "heading offset 4 deg approaching (34 deg holding)",
    "fig6_e4_keeps_target_in_view": "in view 36 % of the steps",
    "fig6_combinations": "E4+E5 keeps the target in view 34 % of the steps",
    "generalisation": "17/18: disturbance_drift misses its 3-sigma bound",
}
A_CLAIMS = ([f"stationary_converges:{m}" for m in C.PAPER_METHODS]
            + ["stationary_all_converge", "moving_aicon_low",
               "moving_rppo_matches_asymptotically", "moving_ppo_fixed_levels",
               "moving_parallax_diverges", "moving_fixed_plateaus_higher",
               "estimates_accurate", "moving_parallax_estimate_diverges", "aicon_rebalances"])
B_CLAIMS = ["arrows_increasing_uncertainty", "ablation_no_r4_lateral",
            "ablation_no_r3_longitudinal", "no_r3_no_lateral_reduction",
            "size_sweep_small_lateral_large_longitudinal", "size_resembles_ablation",
            "size_sweep_continuous"]
F4_CLAIMS = (["fig4_base_holds_d_star", "fig4_base_explores_while_uncertain",
              "fig4_unmodified_model_appropriate"]
             + [f"fig4_disturbance_raises_sigma_and_action:{d}" for d in P.DISTURBANCES]
             + ["fig4_small_more_lateral_than_large", "fig4_size_change_shifts_balance"])


def _ids(ids, misses=None):
    misses = KNOWN_MISSES if misses is None else misses
    return [pytest.param(i, marks=pytest.mark.xfail(reason=misses[i], strict=True))
            if i in misses else i for i in ids]


def _committed():
    return json.loads(CLAIMS_JSON.read_text()) if CLAIMS_JSON.exists() else []


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    # through run_paper, as `make paper` runs parts A and F4 (batching and compile levels)
    out = tmp_path_factory.mktemp("paper")
    summaries, walls = P.run_paper(["paper", "--trials", str(TRIALS)], out=out,
                                   doc=out / "results.md", trials=TRIALS, steps=STEPS,
                                   parts=("A", "F4"), first_seed=0, horizon=0)
    assert "A baselines" in walls and summaries["B"] is None and summaries["C"] is None
    return out, summaries


@pytest.fixture(scope="module")
def compare(paper_run):
    return paper_run[0], paper_run[1]["A"]


@pytest.fixture(scope="module")
def landscape():
    # five sizes: with fewer, one step between neighbours carries most of the change
    res = L.run_landscape(trials=2, sizes=(0.2, 0.5, 1.0, 2.0, 3.0), closed_loop_cases=())
    return res


def test_compare_outputs_have_the_documented_structure(compare):
    out, s = compare
    on_disk = json.loads((out / "compare.json").read_text())
    assert on_disk["claims"] == s["claims"]
    assert (out / "compare.png").stat().st_size > 10_000
    # {method: {condition: {task_error, ci99, trials}}, "claims": [...]}: both Fixed-Strategy
    # variants (the paper's, with Parallax-Only's gains, and "own gains")
    assert set(on_disk) == set(C.LABELS) | {"claims", "run"}
    assert {"fixed_strategy", "fixed_strategy_own"} <= set(on_disk)
    assert on_disk["run"]["labels"]["fixed_strategy_own"] == "Fixed-Strategy, own gains"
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
        assert isinstance(c["holds"], bool) and c["evidence"] and c["words"] and c["reading"]
        assert c["where"]
    assert s["run"]["trial_steps_per_s"] > 0 and s["run"]["trials"] == TRIALS
    doc = (out / "results.md").read_text()
    assert "## A. Composition enables the task" in doc and "## C." not in doc
    assert "compare.png)" in doc and "figure4.png)" in doc  # relative to the document
    assert "| *Fixed-Strategy, own gains* |" in doc and "| Fixed-Strategy |" in doc
    claims = json.loads((out / "claims.json").read_text())
    assert [c["id"] for c in claims] == A_CLAIMS + F4_CLAIMS
    assert all("hypothesis" in c and (c["holds"] or c["hypothesis"]) for c in claims)


def test_fixed_strategy_is_the_paper_s_parallax_only_policy_with_full_estimation():
    """The paper: Fixed-Strategy "uses full estimation (R1-R4) with the same hand-crafted
    policy as above" (Parallax-Only's); only the extra row has its own gains."""
    from aicon_ros.baselines import make
    from aicon_ros.baselines.hand import DEFAULT_POLICY, MODELS, OWN_POLICY

    assert DEFAULT_POLICY["fixed_strategy"] == DEFAULT_POLICY["parallax_only"]
    assert MODELS == {"parallax_only": "no_r4", "fixed_strategy": "base"}
    _, fs = make("fixed_strategy")
    _, po = make("parallax_only")
    _, own = make("fixed_strategy_own")
    assert all(np.array_equal(a, b) for a, b in zip(fs.policy, po.policy))
    assert float(own.policy.k_lon) == OWN_POLICY["k_lon"] != float(fs.policy.k_lon)


def test_compare_claims_follow_the_numbers():
    """A claim is computed from the table: moving one number across its reading flips it."""
    stat = {"task_error": 0.05, "ci99": [0.04, 0.06], "worst_trial": 0.1}
    base = {m: {"stationary": dict(stat)} for m in C.PAPER_METHODS}
    crit = {"moving": {"task_error": 0.5}}
    ok = {c["id"]: c["holds"] for c in C.claims(base, 10.0, crit)}
    assert ok["stationary_all_converge"] and ok["stationary_converges:ppo"]
    base["ppo"]["stationary"]["ci99"] = [0.04, 0.6]
    bad = {c["id"]: c["holds"] for c in C.claims(base, 10.0, crit)}
    assert not bad["stationary_all_converge"] and not bad["stationary_converges:ppo"]
    assert not bad["moving_aicon_low"]  # no moving figures: cannot hold

    def moving(mean, half, last=None):
        last = mean if last is None else last
        return {"task_error": mean, "ci99": [mean - half, mean + half], "growth": 1.0,
                "last": last, "last_ci99": [last - half, last + half]}

    table = {"aicon": {"moving": moving(0.2, 0.01)}, "fixed_strategy": {"moving": moving(2.0, 0.1)},
             "ppo": {"moving": moving(2.9, 0.1)}, "recurrent_ppo": {"moving": moving(0.5, 0.03,
                                                                                     0.215)}}

    def holds(t):
        return {c["id"]: c["holds"] for c in C.claims(t, 10.0, crit)}

    h = holds(table)
    # ratio 1.45 is inside [0.67, 1.5]; last 50 steps 0.215 within 10 % of AICON's 0.2
    assert h["moving_ppo_fixed_levels"] and h["moving_rppo_matches_asymptotically"]
    assert h["moving_fixed_plateaus_higher"]
    table["ppo"]["moving"] = moving(3.1, 0.1)  # ratio 1.55, intervals apart
    table["recurrent_ppo"]["moving"] = moving(0.5, 0.005, 0.23)  # 15 %, outside the band
    h = holds(table)
    assert not h["moving_ppo_fixed_levels"] and not h["moving_rppo_matches_asymptotically"]


@pytest.mark.parametrize("cid", _ids(A_CLAIMS))
def test_compare_claim_holds(compare, cid):
    claim = {c["id"]: c for c in compare[1]["claims"]}[cid]
    assert claim["holds"], claim


@pytest.mark.parametrize("cid", _ids(B_CLAIMS))
def test_landscape_claim_holds(landscape, cid):
    claim = {c["id"]: c for c in landscape["claims"]}[cid]
    assert claim["holds"], claim


@pytest.mark.parametrize("cid", _ids(F4_CLAIMS))
def test_figure4_claim_holds(paper_run, cid):
    claim = {c["id"]: c for c in paper_run[1]["F4"]["claims"]}[cid]
    assert claim["holds"], claim


def test_figure4_rows_hold_every_measure(paper_run):
    out, s = paper_run
    rows = s["F4"]["conditions"]
    assert list(rows) == list(P.FIG4) and (out / "figure4.png").stat().st_size > 20_000
    for name, r in rows.items():
        for key in ("lateral_approach", "lateral_hold", "sigma_approach", "sigma_hold"):
            mean, (lo, hi), n = r[key]
            assert n == TRIALS and lo <= mean <= hi, (name, key)
        assert ("sigma_window" in r) == (name in P.DISTURBANCES)
    assert rows["disturbance_drift"]["windows_s"] == [[4.0, 12.0]]
    assert rows["disturbance_actuation"]["windows_s"] == [[0.0, None]]  # acts throughout


@pytest.mark.parametrize("cid", _ids([c["id"] for c in _committed()], FULL_SIZE_MISSES))
def test_committed_full_size_claim_holds(cid):
    """docs/results/claims.json, as `make paper` wrote it: a claim that flips there (a
    regenerated result) fails here until FULL_SIZE_MISSES says so."""
    claim = {c["id"]: c for c in _committed()}[cid]
    assert claim["holds"], claim


def test_committed_claims_cover_every_part():
    claims = _committed()
    assert claims, f"{CLAIMS_JSON} missing: run make paper"
    ids = [c["id"] for c in claims]
    assert len(ids) == len(set(ids))
    for prefix in ("stationary_converges", "arrows_increasing_uncertainty", "fig4_", "fig6_",
                   "generalisation"):
        assert any(i.startswith(prefix) for i in ids), prefix
    assert set(FULL_SIZE_MISSES) <= set(ids)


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
    assert [r for r, _ in s["size_sweep"]] == [0.2, 0.5, 1.0, 2.0, 3.0]


def test_results_document_lists_claims_and_hypotheses(paper_run, landscape):
    _, sums = paper_run
    b = L.summary(landscape)
    doc = P.document("aicon-experiment paper --trials 6", P.versions(), {"A compare": 1.0},
                     {"A": sums["A"], "B": b, "F4": sums["F4"]}, "results")
    assert doc.startswith("# Results") and "`aicon-experiment paper --trials 6`" in doc
    assert "jax " in doc and "![baseline comparison](results/compare.png)" in doc
    assert "## Claims, sentence by sentence" in doc and "## Fig. 4 reproduced" in doc
    every = sums["A"]["claims"] + b["claims"] + sums["F4"]["claims"]
    for c in every:
        assert c["words"].replace("|", "\\|") in doc  # escaped inside the markdown table
        assert c["reading"].replace("|", "\\|") in doc
    for c in every:
        if not c["holds"]:
            assert P._hypothesis_for_claim(c["id"], sums) in doc
    for _where, text, _ in P.NOT_MEASURED:  # sentences without a result are listed, not lost
        assert text in doc


def test_cli_rejects_too_few_trials_or_steps():
    from aicon_ros.experiments.cli import main

    for argv in (["compare", "--trials", "1"], ["paper", "--steps", "1"],
                 ["paper", "--parts", "X"], ["paper", "--worlds-per-family", "0"]):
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
