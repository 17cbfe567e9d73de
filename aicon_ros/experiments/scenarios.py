"""The scenario suite: every scenario with the model that covers it, many seeds, batched
(AICON core + world in one jitted scan per model and world structure), judged by the
criterion each scenario file declares (config/scenarios/base.yaml documents its keys).

    results = run_suite(["base", "size_grow"], seeds=20)     # or None: every scenario
    results[0]["task_error"], results[0]["passed"]

Per scenario (steps of the criterion's window, default 100-300):
- task_error: mean |d - d*| over seeds and steps; worst_seed: the largest per-seed mean;
- estimate_error: mean |d_hat - d|; nees: mean of ((d_hat - d) / sigma_d)^2;
  frac_outside_3sigma: share of steps with |d_hat - d| > 3 sigma_d;
- collisions: seeds with any collision; unobservable: the direction the online diagnosis
  (aicon_ros.diagnosis, sampled once per simulated second as aicon_node does) reported first,
  with its time, in any seed;
- passed: the criterion holds (for `expect: fail`, the expected failure happened).
No ROS.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import os
import threading
import time
from dataclasses import dataclass

import numpy as np

from aicon_ros import coverage

SAMPLE_PERIOD_S = 1.0  # how often the unobservability monitor samples (aicon_node's default)
# Threads that compile (`prefetch`) or compile and run (`run_suite`) runners at once: one per
# core, as XLA's CPU compiler and one batched run each keep about one core busy.
COMPILE_WORKERS = min(4, os.cpu_count() or 1)


@dataclass
class Prepared:
    scenario: object
    model: object
    params: object


def scenario_names():
    """Every scenario file in config/scenarios (names without .yaml)."""
    from sim_node.scenario import scenario_dir

    return sorted(os.path.splitext(f)[0] for f in os.listdir(scenario_dir())
                  if f.endswith((".yaml", ".yml")))


def scenario_params(model, scenario, **overrides):
    """The model's params for a scenario: its d*, and what the scenario's sensors fix (the
    field of view for a model with a visibility estimate). Nothing else comes from the
    scenario."""
    values = {"d_desired": scenario.desired_distance}
    if "half_fov" in model.spec.params:
        values["half_fov"] = coverage.half_fov(scenario)
    values.update(overrides)
    return model.default_params(**values)


def prepare(name, model=None, allow_mismatch=False, **param_overrides) -> Prepared:
    """Load a scenario and the model that covers it (or `model`, which must cover it unless
    `allow_mismatch`)."""
    from aicon_ros import coverage
    from aicon_ros.core import load_model, model_names
    from sim_node.scenario import load_scenario, resolve_scenario_path

    sc = load_scenario(resolve_scenario_path(name))
    if model is None:
        model = coverage.model_for(sc, load_model, model_names())
    m = load_model(model)
    if not allow_mismatch:
        coverage.check_covers(m, sc)
    return Prepared(sc, m, scenario_params(m, sc, **param_overrides))


_RUNNERS: dict = {}
_COMPILED_LOCK = threading.Lock()

# Honesty blocks (name, estimator, labels, angle): the estimate against the truth, per step, as
# NEES per dimension (mean ((x_hat - x)^T P^-1 (x_hat - x)) / k) and the share of steps beyond
# the 3-sigma tail (chi^2_k at the 1-D 3-sigma probability, 0.27 %).
HONESTY_BLOCKS = (("d", "target", ("d",)), ("theta", "target", ("theta",)),
                  ("target_vel", "target", ("vx", "vy")), ("radius", "target", ("r",)),
                  ("robot_vel", "robot", ("vx", "vy", "wz")))
CHI2_3SIGMA = {1: 9.0, 2: 11.829, 3: 14.156}


def _runner(model, steps, sample_every, per_trial=False):
    """Jitted f(keys, params, world_params) -> per-step records (seeds first). `per_trial`:
    params and world params carry one entry per trial (a leading axis like keys) instead of
    one for all."""
    key = (id(model), steps, sample_every, per_trial)
    with _COMPILED_LOCK:  # one jit object per key, also when prefetch threads ask at once
        if key not in _RUNNERS:
            _RUNNERS[key] = _make_runner(model, steps, sample_every, per_trial)
        return _RUNNERS[key]


def _truth_blocks(tr, ws):
    """The true value of every honesty block (robot velocity over ground, in its body frame:
    what R3/R4 need, a current included)."""
    import jax.numpy as jnp

    yaw = tr["robot_pose"][2]
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    drift_body = jnp.stack([c * ws.drift[0] + s * ws.drift[1], -s * ws.drift[0] + c * ws.drift[1]])
    robot = tr["robot_vel_body"] + jnp.concatenate([drift_body, jnp.zeros(1)])
    return {"d": tr["target_distance"][None], "theta": tr["target_theta"][None],
            "target_vel": tr["target_vel_body"], "radius": tr["target_radius"][None],
            "robot_vel": robot}


def _honesty(model, st, truth):
    """Per block: (NEES per dimension, beyond the 3-sigma tail) of the posterior against the
    truth."""
    import jax.numpy as jnp

    from aicon_ros.core.gaussian import wrap_angle

    out = {}
    for name, est, labels in HONESTY_BLOCKS:
        s0 = model.slices[est][0]
        idx = [s0 + model.labels[est].index(lab) for lab in labels]
        err = st.mean[np.asarray(idx)] - truth[name]
        if name == "theta":
            err = wrap_angle(err)
        p = st.cov[np.ix_(idx, idx)]
        q = jnp.sum(err * jnp.linalg.solve(p, err))
        k = len(idx)
        out[f"nees_{name}"] = q / k
        out[f"out_{name}"] = q > CHI2_3SIGMA[k]
    return out


def _make_runner(model, steps, sample_every, per_trial=False):
    import jax
    import jax.numpy as jnp

    from aicon_ros import core
    from sim_node import world as W

    d_index = model.slices["target"][0] + model.labels["target"].index("d")
    r0 = model.slices["robot"][0]
    n_blocks = -(-steps // sample_every)
    axis = 0 if per_trial else None

    def episodes(keys, params, wp):
        # vmap inside the scan, not around it: batching a traced scan body traces the step a
        # second time (JAX's scan batching rule), which doubled the trace time
        ws = jax.vmap(W.init_world, (0, axis))(keys, wp)
        meas, mask = jax.vmap(W.observe, (0, axis))(ws, wp)

        def tick(ws, st, meas, mask, params, wp):
            tr = W.truth(ws)
            st, action, info = model.step_fn(st, meas, mask, params)
            out = {
                "d": tr["target_distance"],
                "d_hat": st.mean[d_index],
                "sigma_d": jnp.sqrt(jnp.maximum(st.cov[d_index, d_index], 0.0)),
                "action": action,
                "pose": tr["robot_pose"],
                "target": tr["target_pos"],
                "radius": tr["target_radius"],
                "obstacles": tr["obstacle_pos"],
                "collided": jnp.any(ws.ever_collided),
                "inflated": jnp.any(info["inflation"] > 0.0),
                "applied": info["applied"],
                # the robot's speed as the network believes it (what aicon_node knows)
                "speed": jnp.linalg.norm(st.mean[r0:r0 + 2]),
                "reset": jnp.any(info["reset"]),
                "information": info["information"],
                **_honesty(model, st, _truth_blocks(tr, ws)),
            }
            ws, meas, mask = W.world_step(ws, action, wp)
            return (ws, st, meas, mask), out

        batched_tick = jax.vmap(tick, (0, 0, 0, 0, axis, axis))

        def body(carry, _):
            return batched_tick(*carry, params, wp)

        def block(carry, _):
            carry, out = jax.lax.scan(body, carry, None, length=sample_every)
            information = jnp.sum(out.pop("information"), axis=0)
            return carry, (out, jnp.stack([carry[1].cov, information], axis=1))

        if per_trial:
            st0 = jax.vmap(model.init_state)(params)
        else:
            st0 = jax.vmap(lambda _: model.init_state(params))(keys)
        _, (out, covs) = jax.lax.scan(block, (ws, st0, meas, mask), None, length=n_blocks)
        # (blocks, ticks, seeds, ...) -> (seeds, steps, ...); covs (seeds, blocks, 2, n, n)
        out = jax.tree.map(lambda x: jnp.moveaxis(
            x.reshape((n_blocks * sample_every,) + x.shape[2:])[:steps], 0, 1), out)
        return out, jnp.moveaxis(covs, 0, 1)

    return core.jit(episodes, batched=True)


_COMPILED: dict = {}

# LLVM without its optimisation passes: a runner compiles in 40-50 % of the time and runs 3-4x
# slower (base: 11.2 s -> 4.6 s, run of 100 x 300 steps 0.84 s -> 2.8 s; results equal to
# 1e-12). It pays where compilation dominates: a runner that runs little. `quick_for` decides.
QUICK_COMPILE = {"xla_backend_optimization_level": 0}
# The run work up to which a runner compiles quick: summed over its runs, trial-steps / 30,000
# x look-ahead horizon x compile_cost (so a run of 100 seeds x 300 steps of base is 63).
# Measured with 100 seeds x 300 steps (default -> quick, compile + runs): e2_diffdrive (work
# 63) 13.2 -> 8.6 s, e4_fov (400) 19.5 -> 18.6 s, e6_obstacles (456) 28.7 -> 35 s, base in
# `make paper` (14 runs, 882) 23 -> 44 s, e1_accel (1260) 24 -> 43 s.
QUICK_MAX_WORK = 300


def quick_for(uses):
    """compiler_options for `run`, `prefetch` and `run_suite`: a function (prep, steps) ->
    options giving QUICK_COMPILE to the runners whose work over `uses` is at most
    QUICK_MAX_WORK, and the default to the rest (and to runners not in `uses`). `uses`: one
    (prep, steps, seeds) per intended run (steps None: the scenario's own)."""
    work: dict = {}
    for prep, steps, seeds in uses:
        key = _runner_key(prep, steps)
        trial_steps = seeds * key[1]
        work[key] = work.get(key, 0.0) + (trial_steps / 30_000 * int(prep.model.spec.horizon)
                                          * compile_cost(prep))
    quick = {key for key, w in work.items() if w <= QUICK_MAX_WORK}

    def options(prep, steps=None):
        return dict(QUICK_COMPILE) if _runner_key(prep, steps) in quick else None

    return options


def _options(compiler_options, prep, steps=None):
    """A dict (or None) as is; a function of the prep (`quick_for`) called."""
    if callable(compiler_options):
        return compiler_options(prep, steps)
    return compiler_options


def _runner_key(prep: Prepared, steps=None):
    """What decides which runner a scenario uses: its model, episode length and tick."""
    return (id(prep.model), int(steps or prep.scenario.episode_steps),
            float(prep.scenario.params.dt))


def runner_and_args(prep: Prepared, seeds=20, steps=None, first_seed=0):
    """(jitted runner, its arguments) for `seeds` episodes of `prep`: the scenario's own
    episode length unless `steps`; the PRNG keys are 1000 * the scenario's seed + first_seed
    + 0..seeds-1 (the tests use first_seed 0; an out-of-sample report another range)."""
    import jax

    sc = prep.scenario
    steps = int(steps or sc.episode_steps)
    every = max(1, int(round(SAMPLE_PERIOD_S / float(sc.params.dt))))
    keys = jax.vmap(jax.random.PRNGKey)(np.arange(seeds) + 1000 * sc.seed + int(first_seed))
    return _runner(prep.model, steps, every), (keys, prep.params, sc.params)


def compiled(prep: Prepared, seeds=20, steps=None, compiler_options=None, first_seed=0):
    """(executable, args) of `run`: the runner lowered and compiled for these argument types,
    once per process (thread-safe: a second caller waits for the first one's compile, so
    `run_suite` can compile the next models in worker threads while one runs)."""
    import jax

    fn, args = runner_and_args(prep, seeds, steps, first_seed)
    options = dict(_options(compiler_options, prep, steps) or {})
    signature = (id(fn), jax.tree.structure(args),
                 tuple(str(jax.typeof(x)) for x in jax.tree.leaves(args)),
                 tuple(sorted(options.items())))
    with _COMPILED_LOCK:
        future, owner = _COMPILED.get(signature), False
        if future is None:
            future = _COMPILED[signature] = concurrent.futures.Future()
            owner = True
    if owner:
        try:
            future.set_result(fn.lower(*args).compile(options or None))
        except BaseException as exc:  # the waiters get it too; a later call retries
            with _COMPILED_LOCK:
                del _COMPILED[signature]
            future.set_exception(exc)
            raise
    return future.result(), args


def run(prep: Prepared, seeds=20, steps=None, compiler_options=None, first_seed=0):
    """Records of `seeds` episodes (numpy): per-step arrays (seeds, steps, ...) and, once per
    SAMPLE_PERIOD_S, the joint covariance and the measurements' information summed over the
    period (seeds, samples, 2, n, n)."""
    import jax

    exe, args = compiled(prep, seeds, steps, compiler_options, first_seed)
    out, covs = exe(*args)
    out = jax.tree.map(np.asarray, out)
    return out, np.asarray(covs)


def first_unobservable(model, out, covs, every, dt):
    """The first direction the online monitor reports in any seed: (time s, description) or
    None. Sampled every `every` ticks, as aicon_node samples once per diagnostics period, with
    the information summed and the robot's mean speed over each period."""
    from aicon_ros.diagnosis import MIN_SPEED, UnobservableMonitor

    speed = out["speed"]
    first = None
    for seed, seed_covs in enumerate(covs):
        mon = UnobservableMonitor(model.state_labels)
        for k, cov in enumerate(seed_covs):
            period = slice(k * every, (k + 1) * every)
            d = mon.sample(cov[0], cov[1], float(speed[seed, period].mean()) > MIN_SPEED)
            if d is not None:
                t = (k + 1) * every * dt
                if first is None or t < first[0]:
                    first = (t, d.describe())
                break
    return first


def evaluate(prep: Prepared, out, covs, wall_s=float("nan")) -> dict:
    """The suite's figures for one scenario and whether its criterion holds."""
    sc, crit = prep.scenario, prep.scenario.criterion
    a, b = crit["window"]
    d, d_hat, sig = out["d"][:, a:b], out["d_hat"][:, a:b], out["sigma_d"][:, a:b]
    err = np.abs(d - sc.desired_distance)
    est = d_hat - d
    z2 = (est / np.maximum(sig, 1e-12)) ** 2
    every = max(1, int(round(SAMPLE_PERIOD_S / float(sc.params.dt))))
    unobs = first_unobservable(prep.model, out, covs, every, float(sc.params.dt))
    res = {
        "scenario": sc.name,
        "model": prep.model.name,
        "seeds": int(d.shape[0]),
        "task_error": float(err.mean()),
        "worst_seed": float(err.mean(axis=1).max()),
        "estimate_error": float(np.abs(est).mean()),
        "nees": float(z2.mean()),
        "frac_outside_3sigma": float((z2 > 9.0).mean()),
        "collisions": int(out["collided"][:, -1].sum()),
        "unobservable": None if unobs is None else {"t": unobs[0], "direction": unobs[1]},
        "mean_speed": float(np.linalg.norm(out["action"][:, a:b, :2], axis=-1).mean()),
        "honesty": {name: {"nees": float(out[f"nees_{name}"][:, a:b].mean()),
                           "outside_3sigma": float(out[f"out_{name}"][:, a:b].mean())}
                    for name, _, _ in HONESTY_BLOCKS},
        "criterion": crit,
        "wall_s": wall_s,
    }
    if "d_safety" in prep.model.spec.params:  # the margin the trajectory grid draws
        res["d_safety"] = float(prep.params["d_safety"])
    res["passed"], res["why"] = judge(res, crit)
    return res


def judge(res, crit):
    """(passed, reason): does a result meet its scenario's criterion?"""
    why = []
    if crit["expect"] == "fail":
        if res["task_error"] <= crit["task_error"]:
            why.append(f"expected failure, but task error {res['task_error']:.3f} m "
                       f"<= {crit['task_error']:g} m")
        if crit["unobservable"] and res["unobservable"] is None:
            why.append("expected an unobservability report, got none")
        return not why, "; ".join(why) or "fails as expected"
    if res["task_error"] > crit["task_error"]:
        why.append(f"task error {res['task_error']:.3f} m > {crit['task_error']:g} m")
    if crit.get("worst_seed") is not None and res["worst_seed"] > crit["worst_seed"]:
        why.append(f"worst seed {res['worst_seed']:.3f} m > {crit['worst_seed']:g} m")
    if res["collisions"] > crit["collisions"]:
        why.append(f"{res['collisions']} seeds collided (allowed {crit['collisions']})")
    lo, hi = crit["nees"]
    if not lo <= res["nees"] <= hi:
        why.append(f"NEES {res['nees']:.2f} outside [{lo:g}, {hi:g}]")
    if res["frac_outside_3sigma"] > crit["outside_3sigma"]:
        why.append(f"{100 * res['frac_outside_3sigma']:.1f} % of steps outside 3 sigma "
                   f"(allowed {100 * crit['outside_3sigma']:g} %)")
    for name in crit.get("honest", ()):
        if name == "d" or name not in res.get("honesty", {}):
            continue  # d: the two checks above
        h = res["honesty"][name]
        if not lo <= h["nees"] <= hi:
            why.append(f"NEES of {name} {h['nees']:.2f} outside [{lo:g}, {hi:g}]")
        if h["outside_3sigma"] > crit["outside_3sigma"]:
            why.append(f"{100 * h['outside_3sigma']:.1f} % of steps with {name} outside "
                       f"3 sigma (allowed {100 * crit['outside_3sigma']:g} %)")
    if res["unobservable"] is not None:
        why.append(f"unobservable direction reported: {res['unobservable']['direction']}")
    return not why, "; ".join(why) or "ok"


def compile_cost(prep: Prepared):
    """Relative cost of compiling a scenario's runner, for ordering compiles: measurement rows
    of all interconnections times joint states (the size of the update Jacobians; the XLA
    program grows with both). Compiled one beside another: base (7 x 9) ~14 s, e4_fov (8 x 10)
    ~25 s, e6_obstacles (19 x 24) ~28 s, e2_e6 (19 x 24) ~35 s."""
    m = prep.model
    rows = sum(m.channels[ch] for ic in m.spec.interconnections for ch in ic.channels)
    return rows * m.n_state


@contextlib.contextmanager
def prefetch(preps, seeds, workers=1, compiler_options=None, steps=None, biggest_first=False):
    """Within the block, `workers` threads compile the runners of `preps` (each distinct one
    once, in order, or by `compile_cost` descending with biggest_first) for `run(prep, seeds,
    steps, compiler_options)` while the caller runs the earlier ones: XLA compiles without
    holding the GIL, and most of a cold suite's time is compilation. Biggest first packs the
    compiles onto the cores better when the caller does not need them in order (the longest
    last would run alone). workers=0: nothing in advance."""
    pool = None
    if workers > 0:
        pool = concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="compile")
        seen, distinct = set(), []
        for prep in preps:
            key = _runner_key(prep, steps)
            if key not in seen:
                seen.add(key)
                distinct.append(prep)
        if biggest_first:  # stable: equal costs keep their order
            distinct.sort(key=compile_cost, reverse=True)
        for prep in distinct:
            pool.submit(compiled, prep, seeds, steps, compiler_options)
    try:
        yield
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def run_suite(names=None, seeds=20, model=None, allow_mismatch=False, progress=None,
              keep_records=False, workers=0, compiler_options=None, first_seed=0):
    """Run scenarios (None: every file in config/scenarios). Returns the list of result dicts
    in the order of `names` (with "records" if keep_records).

    workers = 0: one after the other, `progress(i, n, name)` called before each. workers > 0:
    that many threads compile and run scenarios at once (XLA compiles and executes without the
    GIL; one batched run keeps one core busy), the first scenario of each model first
    (biggest `compile_cost` first);
    `progress(i, n, name)` is called as each finishes."""
    names = list(names or scenario_names())
    preps = [prepare(name, model=model, allow_mismatch=allow_mismatch) for name in names]

    def one(i):
        t0 = time.perf_counter()
        out, covs = run(preps[i], seeds, compiler_options=compiler_options,
                        first_seed=first_seed)
        res = evaluate(preps[i], out, covs, wall_s=time.perf_counter() - t0)
        if keep_records:
            res["records"] = out
        return res

    if workers <= 0:
        results = []
        for i, name in enumerate(names):
            if progress is not None:
                progress(i, len(names), name)
            results.append(one(i))
        return results
    firsts, rest, seen = [], [], set()
    for i, prep in enumerate(preps):
        key = _runner_key(prep)
        (rest if key in seen else firsts).append(i)
        seen.add(key)
    firsts.sort(key=lambda i: compile_cost(preps[i]), reverse=True)  # biggest compile first
    results = [None] * len(names)
    with concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="suite") as pool:
        futures = {pool.submit(one, i): i for i in firsts + rest}
        for done in concurrent.futures.as_completed(futures):
            i = futures[done]
            results[i] = done.result()
            if progress is not None:
                progress(i, len(names), names[i])
    return results
