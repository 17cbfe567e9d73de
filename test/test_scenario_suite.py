"""The scenario suite at reduced seeds: every shipped scenario with the model that covers it,
judged by the criterion its file declares (the same code as `aicon-experiment scenarios`,
which reports the full 20-seed figures). No ROS.

Scenarios listed in KNOWN_MISSES do not meet their criterion yet (issue 9; the 20-seed figures
are in README's scenario table): they run as strict xfails, so a fix fails the test until
its entry is removed.
"""

import numpy as np
import pytest

from aicon_ros.experiments import scenarios as S

SEEDS = 10  # NEES over fewer seeds is too noisy to judge (base: 0.14 at 3 seeds, 0.7 at 20)
KNOWN_MISSES: dict[str, str] = {}  # name -> reason with its 10-seed figures (none left)


@pytest.fixture(scope="module", autouse=True)
def _compile_ahead(request):
    """While this module's tests run, COMPILE_WORKERS threads compile the runners of the
    scenarios selected here, in test order: compilation is most of this module's time, and XLA
    compiles without holding the GIL (one core each). Only here, where no ROS process runs."""
    here = request.module.__name__
    names = [item.callspec.params["name"] for item in request.session.items
             if item.module.__name__ == here and hasattr(item, "callspec")
             and "name" in item.callspec.params]
    with S.prefetch([S.prepare(n) for n in dict.fromkeys(names)], SEEDS, S.COMPILE_WORKERS):
        yield


def _params():
    names = S.scenario_names()
    return [pytest.param(n, marks=pytest.mark.xfail(reason=KNOWN_MISSES[n], strict=True))
            if n in KNOWN_MISSES else n for n in names]


@pytest.mark.parametrize("name", _params())
def test_scenario_meets_its_criterion(name):
    prep = S.prepare(name)
    out, covs = S.run(prep, SEEDS)
    res = S.evaluate(prep, out, covs)
    print(f"{name} [{res['model']}]: task {res['task_error']:.3f} m, NEES {res['nees']:.2f}, "
          f"outside 3 sigma {res['frac_outside_3sigma']:.3f}, collisions {res['collisions']}, "
          f"unobservable {res['unobservable']}")
    assert not np.any(out["reset"]), "an estimator was reset"
    assert res["passed"], res["why"]


def test_suite_figures_and_criterion_hold_what_a_user_reads():
    """The judged figures are the ones defined in the module docstring, computed right."""
    prep = S.prepare("base")
    out, covs = S.run(prep, SEEDS)  # SEEDS: the compiled runner of the base case is reused
    res = S.evaluate(prep, out, covs)
    a, b = prep.scenario.criterion["window"]
    err = np.abs(out["d"][:, a:b] - prep.scenario.desired_distance)
    assert res["task_error"] == pytest.approx(err.mean())
    assert res["worst_seed"] == pytest.approx(err.mean(axis=1).max())
    z = (out["d_hat"] - out["d"])[:, a:b] / out["sigma_d"][:, a:b]
    assert res["nees"] == pytest.approx(np.mean(z**2))
    assert np.allclose(out["d"][:, 0], 20.0, atol=0.5)  # really started 20 m away
    # A result that misses the bound fails, with the reason named.
    assert S.judge(dict(res, task_error=9.0), prep.scenario.criterion)[1].startswith("task error")


def test_obstacle_safety_goal_is_what_avoids_collisions():
    """Without its safety goal the E6 model drives into the obstacles (the term matters)."""
    prep = S.prepare("e6_obstacles", w_safety=0.0)
    out, _ = S.run(prep, SEEDS)
    assert out["collided"][:, -1].any()


def test_set_overrides_a_model_parameter_and_the_results_say_so(tmp_path, capsys):
    """`aicon-experiment scenarios --set` is what a parameter sweep over the suite runs."""
    import json

    from aicon_ros.experiments.cli import main

    off = ["--cache-dir", ""]  # the in-process tests leave JAX's cache settings alone
    assert main(["scenarios", "base", "--seeds", str(SEEDS), "--out", str(tmp_path / "a")]
                + off) == 0
    code = main(["scenarios", "base", "--seeds", str(SEEDS), "--out", str(tmp_path / "b"),
                 "--set", "leak=0.5", "--set", "gain=[1, 1, 0.5]"] + off)
    a = json.loads((tmp_path / "a" / "scenarios.json").read_text())[0]
    b = json.loads((tmp_path / "b" / "scenarios.json").read_text())[0]
    assert code in (0, 1)  # a weak controller may miss; the run itself must work
    assert a["overrides"] == {}
    assert b["overrides"] == {"leak": 0.5, "gain": [1, 1, 0.5]}
    assert b["task_error"] != pytest.approx(a["task_error"], rel=1e-3)  # it took effect
    assert "`leak=0.5`" in (tmp_path / "b" / "scenarios.md").read_text()
    capsys.readouterr()
    for bad, message in [("leak", "expected KEY=VALUE"), ("no_such_key=1", "no model has"),
                         ("leak=fast", "number"), ("gain=[1, 2]", "shape")]:
        assert main(["scenarios", "base", "--seeds", str(SEEDS), "--out", str(tmp_path / "c"),
                     "--set", bad] + off) == 2
        assert message in capsys.readouterr().err


def test_prefetch_threads_share_one_compile_per_runner():
    """Scenarios that share a runner (same model and episode length) get one executable,
    however many prefetch threads and callers ask for it at once."""
    import threading

    preps = [S.prepare("base"), S.prepare("small_target"), S.prepare("size_grow")]
    seeds = 3  # a batch size no other test compiles: the compile really happens here
    got = []
    with S.prefetch(preps, seeds, workers=2):
        callers = [threading.Thread(target=lambda p=p: got.append(S.compiled(p, seeds)[0]))
                   for p in preps]
        for t in callers:
            t.start()
        for t in callers:
            t.join()
    assert len(got) == 3 and all(exe is got[0] for exe in got)
    out, _ = S.run(preps[1], seeds)
    assert out["d"].shape == (seeds, preps[1].scenario.episode_steps)


def test_compile_cost_puts_the_obstacle_models_first():
    """Biggest-first prefetch (make paper, the suite command) relies on compile_cost ranking
    the runners as their measured compile times do: E6 models, then E4, then base."""
    cost = {n: S.compile_cost(S.prepare(n)) for n in ("base", "e4_fov", "e6_obstacles", "e2_e6")}
    assert min(cost["e6_obstacles"], cost["e2_e6"]) > cost["e4_fov"] > cost["base"]


def test_quick_compile_goes_to_the_runners_that_run_little():
    """make paper compiles without LLVM optimisation only where compilation outweighs the run:
    a cheap runner used once, not the base runner that a dozen scenarios run, nor the
    obstacle or 20-step look-ahead models, nor a runner it was not told about."""
    base, e2, e6, e1 = (S.prepare(n) for n in ("base", "e2_diffdrive", "e6_obstacles",
                                                "e1_accel"))
    small = S.prepare("small_target")  # the base model's runner too
    options = S.quick_for([(base, None, 100)] * 12 + [(small, None, 100), (e2, None, 100),
                                                      (e6, None, 100), (e1, None, 100)])
    assert options(e2) == S.QUICK_COMPILE
    assert options(base) is None and options(small) is None
    assert options(e6) is None and options(e1) is None
    assert options(S.prepare("e4_fov")) is None
    # fewer seeds, shorter runs: compilation dominates, the obstacle model compiles quick; the
    # runner's key includes the episode length
    few = S.quick_for([(e6, None, 20), (base, 50, 100)])
    assert few(e6) == S.QUICK_COMPILE
    assert few(base, 50) == S.QUICK_COMPILE and few(base) is None
