"""The compiled network: tracing, masks, robustness, action gradient, look-ahead, configs."""

import numpy as np
import pytest

import aicon_ros.core  # noqa: F401 - float64
import jax
import jax.numpy as jnp
from aicon_ros.core import ekf, load_model, load_spec
from aicon_ros.core.models import spec_from_dict, load_raw
from aicon_ros.core import CompiledModel, NetworkState

CHANNELS = ["vel", "target/theta", "target/phi", "target/theta_dot", "target/phi_dot"]


def geometry_measurements(theta, d, robot_v, radius=1.0):
    """Exact noise-free channels for a static target at (theta, d), robot velocity [vx, vy, w]."""
    vx, vy, w = robot_v
    v_lat = -np.sin(theta) * vx + np.cos(theta) * vy
    v_lon = np.cos(theta) * vx + np.sin(theta) * vy
    eta = radius / d
    f64 = np.float64  # strong dtype: Python floats would give weak-typed arrays (a retrace)
    return {
        "vel": jnp.asarray(robot_v, dtype=f64),
        "target/theta": jnp.asarray(theta, dtype=f64),
        "target/phi": jnp.asarray(2 * np.arcsin(eta), dtype=f64),
        "target/theta_dot": jnp.asarray(-v_lat / d - w, dtype=f64),
        "target/phi_dot": jnp.asarray(2 * eta / np.sqrt(1 - eta**2) * v_lon / d, dtype=f64),
    }


ALL_VALID = {k: jnp.asarray(True) for k in CHANNELS}


@pytest.fixture(scope="module")
def base():
    return load_model("base")


@pytest.fixture(scope="module")
def moving_state(base):
    """A posterior after a few ticks of the filter while moving diagonally."""
    params = base.default_params()
    state = base.init_state(params)._replace(action=jnp.array([2.0, 3.0, 0.1]))
    for k in range(5):
        meas = geometry_measurements(0.4 - 0.01 * k, 14.0 - 0.1 * k, [2.0, 3.0, 0.1])
        state, _, obs, info = base.filter(state, meas, ALL_VALID, params)
    return state, obs, info["applied"], params


def test_step_traces_once_over_100_steps_with_changing_inputs_masks_and_params(base):
    params = base.default_params()
    state = base.init_state(params)
    rng = np.random.default_rng(0)
    before = base.trace_count
    for k in range(100):
        meas = geometry_measurements(
            rng.uniform(-3, 3), rng.uniform(5, 25), rng.normal(size=3).tolist()
        )
        mask = {ch: jnp.asarray(bool(rng.random() < 0.8)) for ch in CHANNELS}
        p = base.default_params(d_desired=8.0 + k % 5, leak=0.85 + 0.01 * (k % 3))
        state, action, info = base.step(state, meas, mask, p)
    jax.block_until_ready(action)
    assert base.trace_count - before <= 1
    assert np.all(np.isfinite(action))


def test_masked_channel_skips_its_interconnection(base):
    params = base.default_params()
    state = base.init_state(params)
    # the robot moves as commanded (a velocity far from the command is an outlier at first)
    state = NetworkState(mean=state.mean, cov=state.cov, action=jnp.array([1.0, 2.0, 0.0]),
                         adapt=state.adapt, blocks=base.blocks)
    meas = geometry_measurements(0.3, 12.0, [1.0, 2.0, 0.0])
    mask = dict(ALL_VALID, **{"target/theta_dot": jnp.asarray(False)})
    post, pred, _, info = base.filter(state, meas, mask, params)
    applied = info["applied"]
    names = base.interconnection_names
    assert not bool(applied[names.index("R3")])
    assert all(bool(applied[names.index(n)]) for n in ("vel", "theta", "phi", "R4"))
    assert not np.any(info["reset"])
    nothing = {k: jnp.asarray(False) for k in CHANNELS}
    post, pred, _, info = base.filter(state, meas, nothing, params)
    assert not np.any(info["applied"])
    np.testing.assert_array_equal(post.cov, pred.cov)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e9])
def test_non_finite_or_huge_measurements_are_masked(base, bad):
    params = base.default_params()
    state = base.init_state(params)
    meas = geometry_measurements(0.3, 12.0, [1.0, 2.0, 0.0])
    for ch in CHANNELS:
        broken = dict(meas, **{ch: jnp.full(jnp.shape(meas[ch]), bad, dtype=np.float64)})
        new, action, info = base.step(state, broken, ALL_VALID, params)
        idx = [i for i, ic in enumerate(base.spec.interconnections) if ch in ic.channels]
        assert not np.any(np.asarray(info["applied"])[idx]), ch
        assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(new))
        assert np.all(np.isfinite(action))


def test_non_finite_state_resets_to_prior_with_flag(base):
    params = base.default_params()
    state = base.init_state(params)
    d = base.slices["target"][0] + base.labels["target"].index("d")
    bad = state._replace(mean=state.mean.at[d].set(jnp.nan))
    meas = geometry_measurements(0.3, 12.0, [1.0, 2.0, 0.0])
    new, action, info = base.step(bad, meas, ALL_VALID, params)
    reset = dict(zip(base.estimator_names, np.asarray(info["reset"])))
    assert reset["target"] and not reset["robot"]
    # Reset before the update: the target restarts from its prior with this tick's data.
    fresh, _, _ = base.step(state, meas, ALL_VALID, params)
    np.testing.assert_allclose(new.beliefs["target"].mean, fresh.beliefs["target"].mean)
    assert np.all(np.isfinite(action))


def test_ten_thousand_random_steps_keep_covariances_spd(base):
    """Random geometry, random masks, 10 % garbage values; every covariance stays symmetric PD."""
    params = base.default_params()
    n_steps = 10_000

    def draw(key):
        ks = jax.random.split(key, 8)
        theta = jax.random.uniform(ks[0], (), minval=-np.pi, maxval=np.pi)
        d = jax.random.uniform(ks[1], (), minval=1.5, maxval=40.0)
        v = jax.random.normal(ks[2], (3,)) * 3.0
        meas = {
            "vel": v,
            "target/theta": theta,
            "target/phi": 2 * jnp.arcsin(1.0 / d),
            "target/theta_dot": jax.random.normal(ks[3], ()),
            "target/phi_dot": jax.random.normal(ks[4], ()) * 0.1,
        }
        garbage = jax.random.choice(ks[5], jnp.array([jnp.nan, jnp.inf, -1e12, 0.0]), (5,))
        bad = jax.random.uniform(ks[6], (5,)) < 0.1
        meas = {ch: jnp.where(bad[i], garbage[i], z) for i, (ch, z) in enumerate(meas.items())}
        mask = dict(zip(CHANNELS, jax.random.uniform(ks[7], (5,)) < 0.85))
        return meas, mask

    def body(state, key):
        meas, mask = draw(key)
        state, action, info = base.step_fn(state, meas, mask, params)
        checks = [jnp.max(jnp.abs(state.cov - state.cov.T)),
                  -jnp.min(jnp.linalg.eigvalsh(state.cov))]
        finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(state)]))
        return state, (jnp.stack(checks), finite, jnp.any(info["reset"]), action)

    keys = jax.random.split(jax.random.PRNGKey(0), n_steps)
    run = aicon_ros.core.jit(lambda s: jax.lax.scan(body, s, keys))
    _, (checks, finite, resets, actions) = run(base.init_state(params))
    checks = np.asarray(checks)
    assert np.all(np.asarray(finite))
    assert checks[:, 0::2].max() == 0.0  # exactly symmetric
    assert checks[:, 1::2].max() < 0.0  # every eigenvalue > 0
    assert np.all(np.isfinite(np.asarray(actions)))
    speed = np.linalg.norm(np.asarray(actions)[:, :2], axis=1)
    assert speed.max() <= 8.0 + 1e-9 and np.abs(np.asarray(actions)[:, 2]).max() <= 3.0 + 1e-9


def test_action_gradient_matches_central_finite_differences(base, moving_state):
    state, zs, applied, params = moving_state
    beliefs = state
    a0 = state.action
    (_, _), grad = base.goal_and_gradient(a0, beliefs, zs, applied, params)
    reverse = base.action_gradient(a0, beliefs, zs, applied, params)
    h = 1e-5
    fd = []
    for i in range(3):
        e = jnp.zeros(3).at[i].set(h)
        gp = base.lookahead_goal(a0 + e, beliefs, zs, applied, params)[0]
        gm = base.lookahead_goal(a0 - e, beliefs, zs, applied, params)[0]
        fd.append((gp - gm) / (2 * h))
    fd = np.asarray(fd)
    assert np.abs(fd).max() > 1e-3  # a meaningful gradient
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(reverse, grad, rtol=1e-10, atol=1e-12)


def test_batched_runners_trace_the_same_step(base, moving_state):
    """A function jitted with `batched=True` (the suite, compare, bench) traces matrix products
    as dots and the action gradient in reverse mode: vmapped over trials, its steps equal the
    single step's (forward mode) to rounding, over 20 closed-loop ticks."""
    from aicon_ros import core

    state, _, _, params = moving_state
    seq = [geometry_measurements(0.35 - 0.01 * k, 13.5 - 0.1 * k, [2.0, 3.0, 0.1])
           for k in range(20)]
    seq = {ch: jnp.stack([m[ch] for m in seq]) for ch in seq[0]}

    def ticks(st, offset):
        def tick(st, meas):
            meas = {ch: z + offset for ch, z in meas.items()}
            st, action, _ = base.step_fn(st, meas, ALL_VALID, params)
            return st, action

        st, actions = jax.lax.scan(tick, st, seq)
        return st.mean, actions

    offsets = jnp.asarray([0.0, 1e-3, -2e-3, 3e-3])
    batched = core.jit(jax.vmap(ticks, (None, 0)), batched=True)(state, offsets)
    single = core.jit(ticks)
    for i, offset in enumerate(offsets):
        mean, actions = single(state, offset)
        assert np.abs(np.asarray(actions)).max() > 0.1  # the commands move
        np.testing.assert_allclose(batched[0][i], mean, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(batched[1][i], actions, rtol=1e-9, atol=1e-9)


def test_lookahead_equals_feeding_expected_measurements(base, moving_state):
    """Skipping the mean correction == feeding each interconnection the measurement it expects
    (one Newton step gives it exactly for our affine-in-z constraints)."""
    state, obs, applied, params = moving_state
    a = jnp.array([1.0, -2.0, 0.3])
    pm, pc = base._predict(state.mean, state.cov, a, params)
    _, fast, *_ = base._update(pm, pc, obs, applied, params, innovation=False)
    mean, cov = pm, pc
    for k, ic in enumerate(base.spec.interconnections):
        idx, sizes = base._ic_index[k]
        parts = np.split(np.asarray(idx), np.cumsum(sizes)[:-1])
        res, _, g = ekf.linearize_constraint(
            ic.constraint, tuple(mean[i] for i in parts), obs.z[k], params
        )
        z_exp = obs.z[k] - jnp.linalg.solve(g, res)
        mean2, cov, ok, nis, _, _ = ekf.update(mean, cov, base._ic_index[k], ic.constraint, params,
                                            z_exp, obs.std[k], True, params["cov_floor"])
        assert bool(ok) and float(nis) < 1e-12
        np.testing.assert_allclose(mean2, mean, atol=1e-12)
    np.testing.assert_allclose(fast, cov, rtol=1e-9, atol=1e-14)
    d = base.slices["target"][0] + 1
    assert float(fast[d, d]) < float(pc[d, d])


def test_contributions_flag_gives_same_action_and_leave_one_out_rows(base):
    params = base.default_params()
    state = base.init_state(params)._replace(action=jnp.array([1.0, 3.0, 0.0]))
    meas = geometry_measurements(0.0, 12.0, [1.0, 3.0, 0.0])
    mask = dict(ALL_VALID, **{"target/phi_dot": jnp.asarray(False)})
    s1, a1, i1 = base.step(state, meas, mask, params)
    s2, a2, i2 = base.step_with_contributions(state, meas, mask, params)
    np.testing.assert_allclose(a1, a2, rtol=1e-12)
    assert "contributions" not in i1
    c = np.asarray(i2["contributions"])
    names = base.interconnection_names
    assert c.shape == (len(names), 3)
    np.testing.assert_allclose(c[names.index("R4")], 0.0, atol=1e-12)  # not applied: none
    assert np.abs(c[names.index("R3")]).max() > 1e-6
    # Leave-one-out by hand for R3.
    post, _, zs, info = base.filter(state, meas, mask, params)
    drop = info["applied"].at[names.index("R3")].set(False)
    g_drop = base.action_gradient(state.action, post, zs, drop, params)
    np.testing.assert_allclose(
        c[names.index("R3")], i2["action_gradient"] - g_drop, rtol=1e-8, atol=1e-12
    )


def test_goal_terms_sum_to_goal_and_exact_expectation(base, moving_state):
    state, zs, applied, params = moving_state
    goal, terms = base.lookahead_goal(state.action, state, zs, applied, params)
    assert set(terms) == set(base.goal_names)
    np.testing.assert_allclose(sum(terms.values()), goal, rtol=1e-12)
    p = base.default_params(w_distance_error=1.0, w_distance_variance=1.0, w_distance_std=0.0)
    goal, _ = base.lookahead_goal(state.action, state, zs, applied, p)
    pm, pc = base._predict(state.mean, state.cov, state.action, p)
    mean, cov, *_ = base._update(pm, pc, zs, applied, p, innovation=False)
    post = base.marginals(mean, cov)
    mu, var = post["target"].mean[1], post["target"].cov[1, 1]
    np.testing.assert_allclose(goal, (mu - p["d_desired"]) ** 2 + var, rtol=1e-12)


def test_ablation_models_are_configuration_changes():
    names = {m: load_model(m).interconnection_names for m in ("base", "no_r3", "no_r4")}
    assert names["base"] == ("vel", "theta", "phi", "R3", "R4")
    assert names["no_r3"] == ("vel", "theta", "phi", "R4")
    assert names["no_r4"] == ("vel", "theta", "phi", "R3")
    assert "target/theta_dot" not in load_model("no_r3").channels


def test_invalid_configuration_and_params_raise_clear_errors(base):
    with pytest.raises(ValueError, match="unknown parameter"):
        base.default_params(not_a_param=1.0)
    with pytest.raises(ValueError, match="shape"):
        base.default_params(gain=[1.0, 2.0])
    with pytest.raises(ValueError, match="must be > 0"):
        base.default_params(dt=0.0)
    with pytest.raises(ValueError, match="not finite"):
        base.default_params(d_desired=np.nan)
    raw = load_raw("base")
    broken = dict(
        raw, interconnections=[dict(raw["interconnections"][0], constraint="direct.nope")]
    )
    with pytest.raises(ValueError, match="cannot resolve"):
        spec_from_dict(broken)
    order = dict(raw, estimators=list(reversed(raw["estimators"])))
    with pytest.raises(ValueError, match="listed before"):
        CompiledModel(spec_from_dict(order))
    params = base.default_params()
    meas = geometry_measurements(0.3, 12.0, [1.0, 2.0, 0.0])
    with pytest.raises(ValueError, match="missing"):
        base.step(
            base.init_state(params),
            {k: v for k, v in meas.items() if k != "vel"},
            ALL_VALID,
            params,
        )
    with pytest.raises(ValueError, match="size"):
        base.step(base.init_state(params), dict(meas, vel=jnp.zeros(2)), ALL_VALID, params)
    assert load_spec("no_r4").params == load_spec("base").params


def _levels_at_rest(model, name, channel, offset, std, ticks):
    """Interconnection `name`'s adaptation level after each of `ticks` filter steps at rest in
    front of a static target, `channel` fed its exact value plus offset(k) and reported with
    noise `std`."""
    params = model.default_params()
    state = model.init_state(params)
    k_ic = model.interconnection_names.index(name)
    levels = []
    for k in range(ticks):
        meas = geometry_measurements(0.0, 10.0, [0.0, 0.0, 0.0])
        meas[channel] = meas[channel] + jnp.float64(offset(k))
        meas[channel + ":var"] = jnp.asarray(std**2, dtype=np.float64)
        mask = dict(ALL_VALID, **{channel + ":var": jnp.asarray(True)})
        state, _, _, info = model.filter(state, meas, mask, params)
        levels.append(float(info["noise_level"][k_ic]))
    return np.asarray(levels), params


def _bearing_noise_levels(base, theta_of_tick, ticks=150):
    """The bearing's noise level at rest (the exact bearing is 0), fed theta_of_tick(k) and
    reported with std 0.02."""
    return _levels_at_rest(base, "theta", "target/theta", theta_of_tick, 0.02, ticks)[0]


def test_noise_larger_than_reported_raises_the_noise_level_a_jump_does_not(base):
    """Departure from the paper (design.md "Core", noise adaptation): a sensor five times
    noisier than it reports makes its variance multiple grow towards 25; a bearing that jumps
    once and stays (same-sign innovations: a broken assumption, not noise) leaves it near 1."""
    rng = np.random.default_rng(0)
    noise = 5 * 0.02 * rng.standard_normal(400)
    noisy = _bearing_noise_levels(base, lambda k: noise[k])
    assert np.exp(noisy[-50:].mean()) > 8.0, np.exp(noisy[-50:])
    assert np.exp(noisy[-50:].mean()) < 100.0 + 1e-9
    jump = _bearing_noise_levels(base, lambda k: 0.0 if k < 20 else 0.3)
    assert np.exp(jump[-50:].max()) < 2.0, np.exp(jump[-50:])
    quiet = _bearing_noise_levels(base, lambda k: 0.02 * noise[k] / 0.1, ticks=60)
    assert np.all(quiet == 0.0) or np.exp(quiet.max()) < 1.5


def _phi_dot_floor_levels(model, phi_dot_noise, ticks):
    """R4's matched-floor level at rest, phi_dot fed its exact value plus phi_dot_noise(k)
    and reported with std 1e-5 (a sensor whose own noise is far below the floor, as the
    world's relative noise at rest)."""
    return _levels_at_rest(model, "R4", "target/phi_dot", phi_dot_noise, 1e-5, ticks)


@pytest.fixture(scope="module")
def matched_r4():
    """base with R4's floor matched (`match_floor: true`, opt-in: no shipped model uses it)."""
    raw = load_raw("base")
    return CompiledModel(spec_from_dict(dict(raw, interconnections=[
        dict(i, match_floor=True) if i["name"] == "R4" else i for i in raw["interconnections"]])))


def test_a_matched_floor_falls_where_the_constraint_holds_and_rises_back_to_its_bound(
        base, matched_r4):
    """Departure from the paper (design.md "Core", matched floor): R4's model-error floor
    (`match_floor`) is matched to its innovations. With exact phi_dot the innovations are far
    smaller than the configured floor predicts, and its variance falls to `floor_level_min`
    of it; phi_dot noise three times the floor raises it at once, never beyond the configured
    value (the floor is the model error's upper bound); a broken assumption restarts it at the
    bound. Where the noise persists the jump rules take it for manoeuvres and the level falls
    again: not asserted either way."""
    assert not any(i.match_floor for i in base.spec.interconnections)
    assert [i.name for i in matched_r4.spec.interconnections if i.match_floor] == ["R4"]
    fixed, _ = _phi_dot_floor_levels(base, lambda k: 0.0, 150)
    assert np.all(fixed == 0.0)  # without the option R4's own level never moves
    quiet, params = _phi_dot_floor_levels(matched_r4, lambda k: 0.0, 300)
    lowest = np.log(float(params["floor_level_min"]))
    assert quiet[0] <= 0.0 and quiet[-1] == pytest.approx(lowest)
    rng = np.random.default_rng(1)
    noise = 3.0 * float(params["floor_phi_dot"]) * rng.standard_normal(400)
    loud, _ = _phi_dot_floor_levels(matched_r4, lambda k: 0.0 if k < 300 else noise[k], 400)
    assert loud[299] == pytest.approx(lowest)
    assert loud[300:330].max() > lowest + 1.5 and loud.max() <= 0.0
    # a break (phi_dot steps far beyond the jump gate) restarts the match at the bound
    step, _ = _phi_dot_floor_levels(matched_r4, lambda k: 0.0 if k < 300 else 0.05, 301)
    assert step[299] == pytest.approx(lowest) and step[300] == 0.0
    raw = load_raw("base")
    bad = dict(raw, interconnections=[dict(i, match_floor=True) if i["name"] == "theta" else i
                                      for i in raw["interconnections"]])
    with pytest.raises(ValueError, match="match_floor"):
        CompiledModel(spec_from_dict(bad))


def test_break_nis_is_a_static_filter_option_validated_on_load():
    """`filter: break_nis` (design.md "Break size"): absent in base (the gate's rule); a
    positive number reaches ekf.update; anything else is refused naming the key."""
    raw = load_raw("base")
    assert CompiledModel(spec_from_dict(raw)).spec.break_nis is None
    one = spec_from_dict(dict(raw, filter=dict(raw["filter"], break_nis=1)))
    assert one.break_nis == 1.0
    for bad in (0, -1.0, "one", True):
        with pytest.raises(ValueError, match="break_nis"):
            spec_from_dict(dict(raw, filter=dict(raw["filter"], break_nis=bad)))


def test_covariance_at_is_a_static_filter_option_validated_on_load():
    """`filter: covariance_at` (design.md "Iterated EKF with a line search"): "last" unless
    given (base); the lagged robots' models take "prior"; anything else is refused naming the
    key and the choices."""
    raw = load_raw("base")
    assert spec_from_dict(raw).covariance_at == "last"
    for name in ("e4_fov_lagged", "e2_diffdrive_lagged"):
        lagged = spec_from_dict(load_raw(name))
        assert (lagged.covariance_at, lagged.iterations) == ("prior", 2)
    for bad in ("mode", 1, None):
        with pytest.raises(ValueError, match="covariance_at.*last, prior"):
            spec_from_dict(dict(raw, filter=dict(raw["filter"], covariance_at=bad)))


def test_rate_channels_share_their_sensors_noise_level_beyond_a_dead_zone(base):
    """Departure from the paper (design.md "Core"): R3 and R4 (`noise_like: theta` / `phi`)
    use the bearing's and the visual angle's adapted noise level, less
    `shared_noise_deadzone`: a camera far noisier than it reports makes its rates noisier
    too, the level's ordinary wander on a clean sensor leaves the rates as reported."""
    params = base.default_params()
    names = base.interconnection_names
    n_e, n_i = len(base.estimator_names), len(names)
    dz = float(params["shared_noise_deadzone"])
    meas = geometry_measurements(0.0, 10.0, [0.0, 0.0, 0.0])

    def stds(theta_level, phi_level):
        state = base.init_state(params)
        adapt = np.asarray(state.adapt).copy()
        adapt[n_e + n_i + names.index("theta")] = theta_level
        adapt[n_e + n_i + names.index("phi")] = phi_level
        state = NetworkState(mean=state.mean, cov=state.cov, action=state.action,
                             adapt=jnp.asarray(adapt), blocks=base.blocks)
        _, _, obs, _ = base.filter_fn(state, meas, ALL_VALID, params)
        return {n: float(obs.std[k][0]) for k, n in enumerate(names)}

    clean, quiet, loud = stds(0.0, 0.0), stds(0.5 * dz, 0.5 * dz), stds(dz + 2.0, dz + 1.0)
    assert quiet["R3"] == pytest.approx(clean["R3"]) and quiet["R4"] == pytest.approx(clean["R4"])
    assert quiet["theta"] == pytest.approx(clean["theta"] * np.exp(0.25 * dz))
    assert loud["R3"] == pytest.approx(clean["R3"] * np.exp(1.0))
    assert loud["R4"] == pytest.approx(clean["R4"] * np.exp(0.5))
    assert loud["vel"] == pytest.approx(clean["vel"])
    raw = load_raw("base")
    bad = dict(raw, interconnections=[dict(i, noise_like="vel") if i["name"] == "R3" else i
                                      for i in raw["interconnections"]])
    with pytest.raises(ValueError, match="noise_like"):
        CompiledModel(spec_from_dict(bad))


def test_lookahead_horizon_holds_the_action_for_n_steps(base, moving_state):
    """action.horizon N: the goal after N predict + expected-measurement steps with the same
    action (E1 uses 20); every other model keeps the paper's one step."""
    import dataclasses

    assert base.spec.horizon == 1 and load_spec("e1_accel").horizon == 20
    assert load_spec("e1_accel_no_vel").horizon == load_spec("e1_accel").horizon
    state, obs, applied, params = moving_state
    a = jnp.array([1.0, -2.0, 0.3])
    three = CompiledModel(dataclasses.replace(base.spec, horizon=3))
    goal, _ = three._lookahead_goal(a, state, obs, applied, params)
    mean, cov = state.mean, state.cov
    for _ in range(3):
        mean, cov = base._predict(mean, cov, a, params)
        mean, cov, *_ = base._update(mean, cov, obs, applied, params, innovation=False)
    expected = sum(base._goal_terms(base.marginals(mean, cov), params).values())
    np.testing.assert_allclose(float(goal), float(expected), rtol=1e-10)
    one, _ = base._lookahead_goal(a, state, obs, applied, params)
    assert abs(float(one) - float(goal)) > 1e-6
    with pytest.raises(ValueError, match="horizon"):
        CompiledModel(dataclasses.replace(base.spec, horizon=0))


def test_step_compiled_at_llvm_o3_equals_the_tests_o0(base, moving_state):
    """The tests compile at -O0 (rosenv.TEST_XLA_FLAGS); users' nodes at XLA's default -O3.
    Twenty closed-loop steps of both must agree to 1e-9 (not bit for bit: LLVM fuses
    multiply-adds differently, ~1e-11 relative)."""
    state, _, _, params = moving_state
    meas = geometry_measurements(0.35, 13.5, [2.0, 3.0, 0.1])
    lowered = base.step.lower(state, meas, ALL_VALID, params)
    runs = []
    for level in (0, 3):
        step = lowered.compile({"xla_backend_optimization_level": level})
        st, actions = state, []
        for k in range(20):
            st, action, _ = step(st, geometry_measurements(0.35 - 0.01 * k, 13.5 - 0.1 * k,
                                                           [2.0, 3.0, 0.1]), ALL_VALID, params)
            actions.append(np.asarray(action))
        runs.append((np.asarray(st.mean), np.asarray(st.cov), np.array(actions)))
    for a, b in zip(*runs):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


def test_foreach_interconnections_run_as_one_scan_with_the_same_result(tmp_path):
    """Interconnections that `foreach` generates over consecutive obstacles are applied as one
    lax.scan (traced and compiled once per run, groups.update_groups): the step's state,
    action and diagnostics equal those of one update after the other."""
    import jax.flatten_util

    from aicon_ros.core import compile_model

    from aicon_ros.core.models import _find

    raw = tmp_path / "two_obstacles.yaml"  # E6 with two obstacles: small, quick to compile
    raw.write_text(open(_find("e6_obstacles")).read().replace("[0, 1, 2]", "[0, 1]"))
    spec = load_spec(str(raw))
    grouped, single = compile_model(spec), compile_model(spec, group_updates=False)
    # theta, phi, R3, R4 over obstacle0 and obstacle1 (the first five are base's)
    assert [g[:2] for g in grouped._groups] == [(5, 2), (7, 2), (9, 2), (11, 2)]
    assert single._groups == [] and load_model("base")._groups == []
    params = grouped.default_params()
    rng = np.random.default_rng(3)
    meas, _ = grouped.empty_measurements()
    mask = {ch: jnp.asarray(True) for ch in meas}
    states = [grouped.init_state(params)._replace(action=jnp.array([2.0, -1.0, 0.2]))] * 2
    for k in range(6):
        z = {ch: jnp.asarray(rng.uniform(0.05, 0.3) if ch.endswith("phi")
                             else rng.uniform(-0.5, 0.5) if ch.endswith("theta")
                             else rng.normal(scale=0.02), dtype=np.float64)
             for ch in meas if ch != "vel"}
        z["vel"] = jnp.asarray([2.0, -1.0, 0.2]) + 0.01 * k
        outs = [m.step(s, z, mask, params) for m, s in zip((grouped, single), states)]
        flat = [jax.flatten_util.ravel_pytree(jax.tree.map(np.asarray, o))[0] for o in outs]
        np.testing.assert_allclose(flat[0], flat[1], rtol=1e-9, atol=1e-12)
        states = [o[0] for o in outs]
    assert float(np.max(np.abs(np.asarray(states[0].cov)[9:14, 14:19]))) > 0.0  # coupled


def test_update_runs_group_only_identical_interconnections():
    """A run stops where the constraint, the manoeuvre scale or the estimator order differs."""
    import dataclasses

    from aicon_ros.core.groups import update_groups

    spec = load_spec("e6_obstacles")
    m = CompiledModel(spec)
    assert [g[:2] for g in m._groups] == [(5, 3), (8, 3), (11, 3), (14, 3)]
    est = list(spec.estimators)
    est[3] = dataclasses.replace(est[3], manoeuvre="manoeuvre_target")  # obstacle1 differs
    assert [g[:2] for g in update_groups(dataclasses.replace(spec, estimators=tuple(est)),
                                          m.slices)] == []
    ics = list(spec.interconnections)
    ics[6], ics[7] = ics[7], ics[6]  # theta of obstacle2 before that of obstacle1
    assert [g[:2] for g in update_groups(dataclasses.replace(spec, interconnections=tuple(ics)),
                                          m.slices)] == [(8, 3), (11, 3), (14, 3)]


def test_second_order_option_reaches_the_update(base):
    """`second_order: true` on an interconnection of a model file (opt-in; docs/design.md)
    widens the posterior of d after a phi update from the broad prior."""
    raw = load_raw("base")
    opt = dict(raw, interconnections=[dict(i, second_order=True) if i["name"] == "phi" else i
                                      for i in raw["interconnections"]])
    spec = spec_from_dict(opt)
    assert [i.second_order for i in spec.interconnections] == [
        i["name"] == "phi" for i in raw["interconnections"]]
    model = CompiledModel(spec)
    params = base.default_params()
    meas = geometry_measurements(0.0, 10.0, [0.0, 0.0, 0.0])
    only_phi = {k: jnp.asarray(k == "target/phi") for k in CHANNELS}
    sd = []
    for m in (base, model):
        state, _, _, _ = m.filter_fn(m.init_state(params), meas, only_phi, params)
        sd.append(np.sqrt(np.diag(np.asarray(state.cov))))
    d = base.state_labels.index("target.d")
    assert sd[1][d] > 1.05 * sd[0][d]


def test_covariance_at_prior_reaches_the_update(base):
    """`filter: covariance_at: prior` in a model file: a phi update from the broad prior keeps
    base's iterated mean and takes the covariance a one-step model (`iterations: 1`) gives."""
    raw = load_raw("base")
    prior, one = (CompiledModel(spec_from_dict(dict(raw, filter=f)))
                  for f in ({"iterations": 2, "covariance_at": "prior"}, {"iterations": 1}))
    params = base.default_params()
    meas = geometry_measurements(0.0, 10.0, [0.0, 0.0, 0.0])
    only_phi = {k: jnp.asarray(k == "target/phi") for k in CHANNELS}
    post = [m.filter_fn(m.init_state(params), meas, only_phi, params)[0]
            for m in (base, prior, one)]
    np.testing.assert_allclose(post[1].mean, post[0].mean, rtol=1e-12)
    np.testing.assert_allclose(post[1].cov, post[2].cov, rtol=1e-9, atol=1e-15)
    assert not np.allclose(post[0].cov, post[2].cov, rtol=1e-3)


def test_a_jump_soon_after_another_also_inflates_what_the_first_left_out():
    """Departure from the paper (design.md "Core", jump memory): a first broken assumption
    inflates the estimator by `manoeuvre`; one within about `jump_memory` s of the last uses
    `manoeuvre_repeat`; the memory is 1 at a jump and decays by exp(-dt / jump_memory)."""
    raw = load_raw("base")
    params = dict(raw["params"])
    params["manoeuvre_target"] = [0.05, 1.0, 0.6, 0.6, 0.1, 0.0]  # a first jump: no growth
    params["manoeuvre_repeat_target"] = [0.05, 1.0, 0.6, 0.6, 0.1, 0.5]
    params["jump_memory"] = 1.0
    est = [dict(e, manoeuvre_repeat="manoeuvre_repeat_target") if e["name"] == "target" else e
           for e in raw["estimators"]]
    model = CompiledModel(spec_from_dict(dict(raw, params=params, estimators=est)))
    p = model.default_params()
    i_rdot = model.slices["target"][0] + 5
    n_e, n_i = len(model.estimator_names), len(model.interconnection_names)
    memory = slice(n_e + 5 * n_i, n_e + 5 * n_i + n_e)
    k_target = model.estimator_names.index("target")
    state = model.init_state(p)

    def tick(state, theta):
        meas = geometry_measurements(theta, 10.0, [0.0, 0.0, 0.0])
        state, _, _, info = model.filter(state, meas, ALL_VALID, p)
        return state, float(state.cov[i_rdot, i_rdot]), np.asarray(state.adapt)[memory]

    for _ in range(60):
        state, var0, mem = tick(state, 0.0)
    assert mem[k_target] == 0.0
    state, var1, mem = tick(state, 0.5)  # far beyond the jump gate: a jump at once
    assert mem[k_target] == 1.0
    assert var1 < 2.0 * var0 + 1e-10, (var0, var1)  # the first jump leaves the growth rate
    for _ in range(4):
        state, _, mem = tick(state, 0.5)
    decay = np.exp(-float(p["dt"]) / 1.0)
    assert mem[k_target] == pytest.approx(decay**4)
    state, var2, mem = tick(state, 1.0)  # another jump 0.2 s later
    assert var2 > 100.0 * var1 and var2 > 0.01 * 0.5**2, (var1, var2)
    with pytest.raises(ValueError, match="manoeuvre_repeat needs manoeuvre"):
        est = [dict(e, manoeuvre_repeat="manoeuvre_target") if e["name"] == "robot" else e
               for e in raw["estimators"]]
        CompiledModel(spec_from_dict(dict(raw, estimators=est)))


def test_a_second_excess_breaks_the_assumption_only_with_the_same_sign(base):
    """ekf.py, innovation check: after a first excess (rejected as an outlier) a second one of
    the same sign is a broken assumption (inflation), one of the other sign another outlier,
    as a noise burst gives (disturbance_noise: the 5x noisier camera's spikes were inflating
    the target's radius)."""
    params = base.default_params()
    k_theta = base.interconnection_names.index("theta")

    def inflations(offsets):
        state, out = base.init_state(params), []
        for k in range(60 + len(offsets)):
            meas = geometry_measurements(0.0, 10.0, [0.0, 0.0, 0.0])
            if k >= 60:
                meas["target/theta"] = jnp.asarray(offsets[k - 60], dtype=np.float64)
            state, _, _, info = base.filter(state, meas, ALL_VALID, params)
            if k >= 60:
                out.append((float(info["inflation"][k_theta]), bool(info["applied"][k_theta])))
        return out

    # 5 sigma of the reported 0.02 rad: NIS 25, above the gate (9), below the jump gate (100)
    flips = inflations([0.1, -0.1, 0.1, -0.1])
    assert all(beta == 0.0 for beta, _ in flips), flips
    assert flips[:2] == [(0.0, False), (0.0, False)], flips  # later the noise level has risen
    same = inflations([0.1, 0.1])
    assert same[0] == (0.0, False) and same[1][0] > 0.0 and same[1][1], same


def test_an_excess_after_one_of_the_other_sign_raises_the_noise_level_at_once(base):
    """Departure from the paper (design.md "Sensor noise larger than reported"): an excess
    right after one of the other sign is the sign rule's evidence of a noisier sensor, so the
    camera's noise level rises by `noise_jump` at once instead of by the averaged rate alone
    (a camera 5x noisier than reported let its first same-sign pairs pass as breaks that
    inflated the target's scale). A same-sign pair (a break) gets no such jump."""
    params = base.default_params()
    jump = float(params["noise_jump"])
    assert jump > 0.0
    k_theta = base.interconnection_names.index("theta")

    def level_after(offsets, params=params):
        state = base.init_state(params)
        for k in range(60 + len(offsets)):
            meas = geometry_measurements(0.0, 10.0, [0.0, 0.0, 0.0])
            if k >= 60:
                meas["target/theta"] = jnp.asarray(offsets[k - 60], dtype=np.float64)
            state, _, _, info = base.filter(state, meas, ALL_VALID, params)
        return float(info["noise_level"][k_theta])

    flip, same = level_after([0.1, -0.1]), level_after([0.1, 0.1])
    assert flip >= jump and flip - same >= jump, (flip, same)
    without = level_after([0.1, -0.1], dict(params, noise_jump=0.0))
    assert without < jump and flip - without == pytest.approx(jump), (flip, without)


def _lost_target_tick(model, theta):
    """A belief with the target at bearing `theta` (d 10 m, known well), the robot at rest,
    and a tick whose sensor reports no sighting."""
    params = model.default_params()
    beliefs = model.init_state(params)
    mean, cov = np.array(beliefs.mean), np.array(beliefs.cov)
    t0 = model.slices["target"][0]
    mean[t0:t0 + 2] = [theta, 10.0]
    cov[t0:t0 + 6, :] = cov[:, t0:t0 + 6] = 0.0
    cov[np.arange(t0, t0 + 6), np.arange(t0, t0 + 6)] = [0.05**2, 0.5**2, 0.1, 0.1, 0.01, 1e-6]
    state = beliefs._replace(mean=jnp.asarray(mean), cov=jnp.asarray(cov),
                             action=jnp.zeros(3))
    meas, mask = model.empty_measurements()
    meas = {**meas, "vel": jnp.zeros(3), "target/visible": jnp.ones(1) * 0.0}
    mask = {**mask, "vel": jnp.asarray(True), "target/visible": jnp.asarray(True)}
    return state, meas, mask, params


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_e4_turns_towards_a_target_just_lost_from_view(side):
    """No sighting this tick: the visual interconnections are silent in the update, but the
    look-ahead counts what they would deliver, weighted by the predicted visibility, so
    turning the lost target back into view pays off (issue 32, "E4 finds a target")."""
    model = load_model("e4_fov")
    theta = side * (model.default_params()["half_fov"] + 0.15)
    state, meas, mask, params = _lost_target_tick(model, theta)
    _, action, info = model.step(state, meas, mask, params)
    grad = np.asarray(info["action_gradient"])
    # theta > 0 is to the left; turning left (wz > 0) lowers it: the goal falls that way,
    # and clearly (before the look-ahead counted the silent interconnections: |wz| < 1e-3)
    assert side * grad[2] < -0.01, grad
    assert side * float(action[2]) > 0.05, action


def test_e4_no_sighting_moves_the_bearing_out_of_view():
    model = load_model("e4_fov")
    h = model.default_params()["half_fov"]
    state, meas, mask, params = _lost_target_tick(model, h - 0.05)  # believed just inside
    post, *_ = model.filter(state, meas, mask, params)
    t0 = model.slices["target"][0]
    assert float(post.mean[t0]) > h  # not seen: it is beyond the edge
    seen, *_ = model.filter(state, {**meas, "target/visible": jnp.ones(1)}, mask, params)
    assert float(seen.mean[t0]) < h


def test_an_estimators_belief_before_the_predict_is_an_input_by_name():
    """`inputs: [robot, robot@before]` (the lagged models' target): the target is predicted
    from the robot's velocity after and before the tick; a name that is no estimator is refused
    when the model loads."""
    import dataclasses

    from aicon_ros.core.regularities import r2_target_frame
    from aicon_ros.core.spec import validate_spec

    model = load_model("e4_fov_lagged")
    assert tuple(model.spec.estimators[1].inputs) == ("robot", "robot@before")
    params = model.default_params()
    rs, rn = model.slices["robot"]
    ts, tn = model.slices["target"]
    mean = model.init_state(params).mean
    mean = mean.at[rs:rs + rn].set(jnp.array([2.0, -1.0, 0.5])).at[ts + 1].set(8.0)
    cov = jnp.eye(mean.shape[0]) * 1e-2
    action = jnp.array([-5.0, 3.0, -2.0])
    new, p = model._predict(mean, cov, action, params)
    after = new[rs:rs + rn]
    expected = r2_target_frame.object_in_robot_frame_tick_mean(
        mean[ts:ts + tn], (after, mean[rs:rs + rn]), params)
    np.testing.assert_allclose(new[ts:ts + tn], expected, rtol=1e-12)
    # not the paper's R2 with the new velocity alone
    paper = r2_target_frame.object_in_robot_frame(mean[ts:ts + tn], (after,), params)
    assert float(jnp.abs(new[ts:ts + tn] - paper).max()) > 1e-3
    assert bool(jnp.all(jnp.isfinite(p)))
    est = list(model.spec.estimators)
    est[1] = dataclasses.replace(est[1], inputs=("robot", "robt@before"))
    with pytest.raises(ValueError, match="robt@before"):
        validate_spec(dataclasses.replace(model.spec, estimators=tuple(est)))


def test_a_list_entry_like_a_parents_replaces_only_its_own_keys(tmp_path):
    """`- like: target` in a child model: the parent's entry with the given keys replaced (the
    lagged models' target); a name the parent lacks is refused, naming it."""
    base = {e["name"]: e for e in load_raw("base")["estimators"]}["target"]
    lagged = {e["name"]: e for e in load_raw("e4_fov_lagged")["estimators"]}["target"]
    assert lagged["inputs"] == ["robot", "robot@before"]
    assert lagged["forward"] == "r2_target_frame.object_in_robot_frame_tick_mean"
    assert {k: v for k, v in lagged.items() if k not in ("inputs", "forward")} == \
        {k: v for k, v in base.items() if k not in ("inputs", "forward")}
    bad = tmp_path / "bad.yaml"
    bad.write_text("extends: base\nname: bad\nestimators:\n  - robot\n  - {like: targte}\n")
    with pytest.raises(ValueError, match="targte"):
        load_raw(str(bad))
