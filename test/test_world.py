"""World geometry, kinematics, sensors and determinism (pure JAX, no ROS)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sim_node import world as W


def noiseless(params):
    """All sensor noise off, every sensor on."""
    def quiet(sp):
        return sp._replace(enabled=jnp.asarray(True), abs_std=jnp.zeros_like(sp.abs_std),
                           rel_std=jnp.zeros_like(sp.rel_std))
    return params._replace(vel_sensor=quiet(params.vel_sensor),
                           visual_sensor=quiet(params.visual_sensor),
                           camera_sensor=quiet(params.camera_sensor),
                           target_vel_sensor=quiet(params.target_vel_sensor))


init_world = jax.jit(W.init_world)  # eager init dispatches hundreds of small ops: jit it
observe = jax.jit(W.observe)
truth = jax.jit(W.truth)


@jax.jit
def _scan(key, cmds, params):
    def body(s, c):
        s, m, k = W.world_step(s, c, params)
        return s, (s._replace(held={}), m, k)  # held repeats m: keep the outputs small

    s0 = W.init_world(key, params)
    return s0, jax.lax.scan(body, s0, cmds)[1]


N_SCAN = 400  # every rollout is padded to this length: one compilation per world structure


def scan_run(params, cmds, key=0):
    """States, measurements and masks after each command (stacked numpy arrays), from one
    jitted lax.scan (compiled once per actuation mode and array shapes)."""
    cmds = np.asarray(cmds, dtype=np.float64)
    n = len(cmds)
    assert n <= N_SCAN
    padded = np.concatenate([cmds, np.repeat(cmds[-1:], N_SCAN - n, axis=0)])
    out = jax.device_get(_scan(jax.random.PRNGKey(key), padded, params)[1])
    return jax.tree.map(lambda x: x[:n], out)


def rollout(params, commands, key=0):
    """States and measurement dicts at t = 0, dt, 2 dt, ... (initial observation first)."""
    cmds = np.asarray(commands, dtype=np.float64)
    n = len(cmds)
    padded = np.concatenate([cmds, np.repeat(cmds[-1:], N_SCAN - n, axis=0)])
    s0, (states, meas, _) = _scan(jax.random.PRNGKey(key), padded, params)
    m0, _ = observe(s0, params)
    s0, states, meas, m0 = jax.device_get((s0, states, meas, m0))
    out = [m0] + [{k: v[i] for k, v in meas.items()} for i in range(n)]
    st = [s0] + [jax.tree.map(lambda x, i=i: x[i], states) for i in range(n)]
    return st, out


def central_difference(values, dt, angle=False):
    v = np.asarray(values)
    diff = v[2:] - v[:-2]
    if angle:
        diff = (diff + np.pi) % (2 * np.pi) - np.pi
    return diff / (2 * dt)


@pytest.mark.parametrize("target_vel", [(0.0, 0.0), (3.0, -2.0)])
def test_rates_match_finite_differences_with_rotation(target_vel):
    p = noiseless(W.default_params())
    p = p._replace(dt=W._f(0.002), target=p.target._replace(seg_vel=jnp.array([target_vel])),
                   start=p.start._replace(bearing=W._f(0.7)))
    # Translation and rotation together, piecewise-constant commands (blocks of 40 steps).
    n = 400
    cmds = [(2.0 + np.sin(k // 40), 3.0 * np.cos(k // 40), 1.2 * np.sin(0.7 * (k // 40)))
            for k in range(n)]
    _, meas = rollout(p, cmds)
    theta = [m["target/theta"] for m in meas]
    phi = [m["target/phi"] for m in meas]
    fd_theta = central_difference(theta, 0.002, angle=True)
    fd_phi = central_difference(phi, 0.002)
    rep_theta_dot = np.array([m["target/theta_dot"] for m in meas])[1:-1]
    rep_phi_dot = np.array([m["target/phi_dot"] for m in meas])[1:-1]
    # Central difference at step k spans intervals k and k+1: compare where they share a command.
    same = np.array([cmds[k - 1] == cmds[k] for k in range(1, n)])
    fd_theta, fd_phi = fd_theta[same], fd_phi[same]
    rep_theta_dot, rep_phi_dot = rep_theta_dot[same], rep_phi_dot[same]
    assert np.max(np.abs(rep_theta_dot)) > 0.5  # the test exercises non-trivial rates
    np.testing.assert_allclose(fd_theta, rep_theta_dot, atol=1e-4 * np.max(np.abs(rep_theta_dot)))
    np.testing.assert_allclose(fd_phi, rep_phi_dot, atol=1e-4 * np.max(np.abs(rep_phi_dot)))


def test_pure_rotation_changes_bearing_by_minus_omega():
    p = noiseless(W.default_params())
    states, meas = rollout(p, [(0.0, 0.0, 1.0)] * 5)
    assert float(meas[0]["target/theta"]) == pytest.approx(0.0, abs=1e-12)  # faces the target
    assert float(meas[-1]["target/theta"]) == pytest.approx(-5 * 0.05, abs=1e-9)
    assert float(meas[-1]["target/theta_dot"]) == pytest.approx(-1.0, abs=1e-9)


def test_velocity_limits_and_noise_free_velocity_sensor():
    p = noiseless(W.default_params())
    states, meas = rollout(p, [(30.0, 40.0, -10.0)])
    v = np.asarray(meas[-1]["vel"])
    np.testing.assert_allclose(v, [8 * 0.6, 8 * 0.8, -3.0], atol=1e-9)
    np.testing.assert_allclose(np.asarray(states[-1].vel), v, atol=1e-12)


def test_nonfinite_command_stops_robot():
    p = noiseless(W.default_params())
    states, meas = rollout(p, [(1.0, 1.0, 0.5), (np.nan, 0.0, 0.0)])
    np.testing.assert_array_equal(np.asarray(states[-1].vel), 0.0)
    np.testing.assert_allclose(states[-1].pose, states[-2].pose)


def test_wrong_command_shape_is_rejected():
    p = W.default_params("diffdrive")
    s = init_world(jax.random.PRNGKey(0), p)
    with pytest.raises(ValueError, match="shape"):
        W.world_step(s, jnp.zeros(3), p)


def test_determinism_and_vmap_equals_single():
    p = W.default_params()
    keys = jax.random.split(jax.random.PRNGKey(3), 4)
    cmd = jnp.array([1.0, -2.0, 0.3])

    def run(key):
        s = W.init_world(key, p)
        def body(s, _):
            s, m, k = W.world_step(s, cmd, p)
            return s, (s.pose, m["target/theta"], m["target/phi_dot"])
        return jax.lax.scan(body, s, None, length=50)[1]

    batched = jax.jit(jax.vmap(run))(keys)
    for i in range(4):
        single = jax.jit(run)(keys[i])
        again = jax.jit(run)(keys[i])
        for a, b, c in zip(single, again, batched, strict=True):
            np.testing.assert_array_equal(a, b)
            np.testing.assert_allclose(a, c[i], rtol=0, atol=1e-12)
    # different seeds really differ (random start bearing)
    assert not np.allclose(batched[0][0], batched[0][1])


def test_sensors_report_their_nominal_noise_variance_not_the_disturbances():
    """Each channel comes with "<channel>:var" = abs_std^2 + (rel_std * reported value)^2 of
    its sensor: what a driver knows. A noise window (a disturbance) leaves it unchanged."""
    p = W.default_params()
    p = p._replace(visual_sensor=p.visual_sensor._replace(
        noise_windows=W._windows([[0.0, 100.0, 5.0]], 3)))
    s = init_world(jax.random.PRNGKey(3), p)
    for _ in range(3):
        s, meas, mask = jax.jit(W.world_step)(s, jnp.array([2.0, 1.0, 0.2]), p)
    assert float(meas["target/theta" + W.VAR_SUFFIX]) == pytest.approx(0.02**2)
    for ch in ("phi", "theta_dot", "phi_dot"):
        z = float(meas[f"target/{ch}"])
        assert float(meas[f"target/{ch}" + W.VAR_SUFFIX]) == pytest.approx((0.02 * z) ** 2)
    np.testing.assert_allclose(meas["vel" + W.VAR_SUFFIX], [0.01**2] * 3)
    assert meas["target/edges" + W.VAR_SUFFIX].shape == (2,)
