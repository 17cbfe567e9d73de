"""Uncertainty landscapes (paper Sec. "Composition Adapts Automatically", Fig. "ablation"):
which commanded motion the network prefers for reducing its distance uncertainty, with the
full model, without R3 (motion parallax) and without R4 (visual divergence), and versus the
target's size.

The landscape: for one fixed robot-target configuration (CONFIG: the target straight ahead at
12 m, a belief such as the filter holds mid-episode, the testbed sensor's noise on the
channels), sigma_d after one look-ahead step of the model (`model.lookahead_goal` with only the
variance term in the goal, as the paper's figure shows only that term) as a function of the
commanded velocity relative to the target, (v_lat, v_lon) on a grid, with its gradient
(`model.action_gradient`, the direction of increasing uncertainty).

The angle: the direction of the gradient of sigma_d^2 at the reference command (equal lateral
and longitudinal speed, REF_SPEED each), atan2(|g_lon|, |g_lat|) in degrees: 0 = only lateral
motion reduces uncertainty, 90 = only longitudinal.

The closed-loop check: the share of the commanded motion that is lateral (relative to the true
line of sight), sum v_lat^2 / sum (v_lat^2 + v_lon^2) over all steps and trials, for base,
-R3, -R4 on the base scenario and base on the small and large target scenarios
(config/scenarios, run by the scenario suite's batched runner).
"""

from __future__ import annotations

import math
import time

import numpy as np

ABLATIONS = ("base", "no_r3", "no_r4")
SIZES = (0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0)  # m, target radius of the sweep
DISTANCE = 12.0  # m, robot-target distance of the configuration
REF_SPEED = 2.0  # m/s, lateral and longitudinal component of the reference command
GRID = 21  # points per axis of the landscape grid
SPAN = 6.0  # m/s, grid over [-SPAN, SPAN]^2 (inside v_max = 8 m/s)
SENSOR_REL_STD = 0.02  # the testbed's 2 % noise on phi, theta_dot, phi_dot (base.yaml)
CLOSED_LOOP = (("base", "base"), ("base", "no_r3"), ("base", "no_r4"),
               ("small_target", "base"), ("large_target", "base"))  # (scenario, model)


def _setup(model, radius, distance=DISTANCE, ref=REF_SPEED):
    """(beliefs, obs, enabled, params) of the configuration: target ahead (theta = 0, so body
    x is longitudinal and y lateral), robot moving at the reference command."""
    import jax.numpy as jnp

    from aicon_ros.core import Belief

    params = model.default_params(w_distance_error=0.0, w_distance_variance=1.0,
                                  w_distance_std=0.0)
    v = np.array([ref, ref, 0.0])  # [v_lon, v_lat, wz] = [vx, vy, wz] with theta = 0
    beliefs = {
        "robot": Belief(jnp.asarray(v), jnp.eye(3) * 0.01**2),
        "target": Belief(jnp.asarray([0.0, distance, 0.0, 0.0, radius, 0.0]),
                         jnp.diag(jnp.asarray([0.02, 2.0, 0.05, 0.05, 0.05 * radius, 0.001])
                                  ** 2)),
    }
    eta = radius / distance
    phi = 2 * math.asin(eta)
    theta_dot = -v[1] / distance  # static target: relative velocity = the robot's
    phi_dot = 2 * eta / math.sqrt(1 - eta**2) * v[0] / distance
    meas, mask = model.empty_measurements()
    meas = dict(meas, **{"vel": jnp.asarray(v), "target/theta": jnp.asarray(0.0),
                         "target/phi": jnp.asarray(phi), "target/theta_dot": jnp.asarray(theta_dot),
                         "target/phi_dot": jnp.asarray(phi_dot)})
    for ch, z in (("target/phi", phi), ("target/theta_dot", theta_dot),
                  ("target/phi_dot", phi_dot)):
        meas[ch + ":var"] = jnp.asarray((SENSOR_REL_STD * z) ** 2)
    for ch in ("vel", "target/theta", "target/phi", "target/theta_dot", "target/phi_dot"):
        mask[ch] = jnp.asarray(True)
    obs, enabled = model.observe(meas, mask, params)
    return beliefs, obs, enabled, params


_FNS: dict = {}


def _value_and_grad(model):
    """Jitted f(actions (k, 3), beliefs, obs, enabled, params) -> (sigma_d^2 (k,), gradient
    (k, 3)) of the model's look-ahead; one compile per model (sizes are values, not shapes)."""
    if model.name not in _FNS:
        import jax

        from aicon_ros import core

        def one(a, beliefs, obs, enabled, params):
            # The un-jitted look-ahead (what the jitted `model.lookahead_goal` runs): a jitted
            # core entry point cannot be nested in another jit or vmap (its compiler options).
            return model._lookahead_goal(a, beliefs, obs, enabled, params)[0]

        from aicon_ros.experiments.scenarios import QUICK_COMPILE

        # a grid of a few hundred look-aheads runs in milliseconds: compile quick (34 s -> 8 s
        # for the part's landscapes)
        _FNS[model.name] = core.jit(jax.vmap(jax.value_and_grad(one),
                                             (0, None, None, None, None)), batched=True,
                                    compiler_options=QUICK_COMPILE)
    return _FNS[model.name]


def landscape(model, radius=1.0, grid=GRID, span=SPAN):
    """sigma_d after one look-ahead step over commanded (v_lat, v_lon) in [-span, span]^2 and
    the gradient of sigma_d^2 there. Returns dict of numpy arrays: v_lat, v_lon (grid,),
    sigma_d (grid, grid) [i_lon, i_lat], grad_lat, grad_lon (same), and the reference
    gradient `ref_grad` [g_lon, g_lat] with its `angle_deg`."""
    import jax.numpy as jnp

    beliefs, obs, enabled, params = _setup(model, radius)
    axis = np.linspace(-span, span, grid)
    lat, lon = np.meshgrid(axis, axis)  # [i_lon, i_lat]
    acts = np.stack([lon.ravel(), lat.ravel(), np.zeros(lat.size)], axis=1)
    acts = np.concatenate([acts, [[REF_SPEED, REF_SPEED, 0.0]]])  # last: the reference
    var, grad = _value_and_grad(model)(jnp.asarray(acts), beliefs, obs, enabled, params)
    var, grad = np.asarray(var), np.asarray(grad)
    g = grad[-1]
    var, grad = var[:-1], grad[:-1]
    return {
        "v_lat": axis, "v_lon": axis,
        "sigma_d": np.sqrt(np.maximum(var, 0.0)).reshape(lat.shape),
        "grad_lon": grad[:, 0].reshape(lat.shape), "grad_lat": grad[:, 1].reshape(lat.shape),
        "ref_grad": [float(g[0]), float(g[1])],
        "angle_deg": gradient_angle(g[0], g[1]),
    }


def gradient_angle(g_lon, g_lat):
    """0 deg = the uncertainty gradient is purely lateral, 90 deg = purely longitudinal."""
    return float(math.degrees(math.atan2(abs(float(g_lon)), abs(float(g_lat)))))


def lateral_share(out):
    """Share of the squared commanded speed that is lateral to the true line of sight, from the
    scenario runner's records (pose, target, action), over all steps and trials."""
    pose, tgt, act = out["pose"], out["target"], out["action"]
    rel = tgt - pose[..., :2]
    theta = np.arctan2(rel[..., 1], rel[..., 0]) - pose[..., 2]  # bearing in the body frame
    c, s = np.cos(theta), np.sin(theta)
    v_lon = act[..., 0] * c + act[..., 1] * s
    v_lat = -act[..., 0] * s + act[..., 1] * c
    lat2, lon2 = float(np.sum(v_lat**2)), float(np.sum(v_lon**2))
    return lat2 / max(lat2 + lon2, 1e-12)


def closed_loop_uses(trials, steps, cases=CLOSED_LOOP):
    """The closed loop's runs, as `scenarios.quick_for` takes them: [(prep, steps, trials)]."""
    from aicon_ros.experiments import scenarios as S

    return [(S.prepare(scenario, model=model, allow_mismatch=True), steps, trials)
            for scenario, model in cases]


def closed_loop(trials=100, steps=None, cases=CLOSED_LOOP, progress=None,
                compiler_options=None):
    """[{scenario, model, lateral_share, task_error}] of closed-loop runs. `compiler_options`:
    the scenario suite's (default `scenarios.quick_for` these runs)."""
    from aicon_ros.experiments import scenarios as S

    rows = []
    uses = closed_loop_uses(trials, steps, cases)
    if compiler_options is None:
        compiler_options = S.quick_for(uses)
    for (scenario, model), (prep, _, _) in zip(cases, uses):
        if progress is not None:
            progress(f"{scenario}/{model}")
        out, _ = S.run(prep, trials, steps=steps, compiler_options=compiler_options)
        a, b = prep.scenario.criterion["window"]
        err = np.abs(out["d"][:, a:b] - prep.scenario.desired_distance)
        rows.append({"scenario": scenario, "model": model, "trials": trials,
                     "lateral_share": lateral_share(out),
                     "task_error": float(err.mean()) if err.size else float("nan")})
    return rows


def run_landscape(trials=100, steps=None, sizes=SIZES, progress=None,
                  closed_loop_cases=CLOSED_LOOP, compiler_options=None):
    """Everything of the part: landscapes (for the figure), angles, closed-loop shares,
    claims, timing. The JSON part is `summary(result)`; `compiler_options`: the closed
    loop's (`closed_loop`)."""
    from aicon_ros.core import load_model

    t0 = time.perf_counter()
    maps, ablation = {}, {}
    for name in ABLATIONS:
        if progress is not None:
            progress(name)
        maps[name] = landscape(load_model(name), 1.0)
        ablation[name] = maps[name]["angle_deg"]
    base = load_model("base")
    sweep, size_maps = [], {}
    for r in sizes:
        if progress is not None:
            progress(f"size {r:g} m")
        m = landscape(base, float(r))
        size_maps[float(r)] = m
        sweep.append([float(r), m["angle_deg"]])
    t1 = time.perf_counter()
    loop = closed_loop(trials, steps, closed_loop_cases, progress=progress,
                       compiler_options=compiler_options)
    t2 = time.perf_counter()
    res = {"maps": maps, "size_maps": size_maps, "ablation": ablation, "size_sweep": sweep,
           "closed_loop": loop, "timing": {"landscapes_s": t1 - t0, "closed_loop_s": t2 - t1}}
    res["claims"] = claims(res)
    return res


def summary(res):
    """DIR/landscape.json."""
    return {"ablation": res["ablation"], "size_sweep": res["size_sweep"],
            "closed_loop": res["closed_loop"], "claims": res["claims"],
            "configuration": {"distance_m": DISTANCE, "reference_command_m_s": [REF_SPEED,
                              REF_SPEED], "angle": "0 deg lateral, 90 deg longitudinal"},
            "timing": res["timing"]}


def claims(res):
    """The paper's statements as checks on the angles and shares: [{id, claim, holds, evidence}]."""
    a = res["ablation"]
    out = []

    def add(key, claim, holds, evidence):
        out.append({"id": key, "claim": claim, "holds": bool(holds), "evidence": evidence})

    add("ablation_no_r3_longitudinal",
        "without R3 the preferred direction turns longitudinal (angle > 45 deg and above "
        "base's)", a["no_r3"] > 45.0 and a["no_r3"] > a["base"],
        f"no_r3 {a['no_r3']:.1f} deg, base {a['base']:.1f} deg")
    add("ablation_no_r4_lateral",
        "without R4 the preferred direction turns lateral (angle < 45 deg and below base's)",
        a["no_r4"] < 45.0 and a["no_r4"] < a["base"],
        f"no_r4 {a['no_r4']:.1f} deg, base {a['base']:.1f} deg")
    sw = res["size_sweep"]
    angles = [x for _, x in sw]
    mono = all(b >= a_ - 1.0 for a_, b in zip(angles, angles[1:]))  # 1 deg numerical slack
    add("size_sweep_continuous",
        f"small targets favour lateral motion, large ones longitudinal, continuously (angle "
        f"< 45 deg at {sw[0][0]:g} m, > 45 deg at {sw[-1][0]:g} m, non-decreasing in size)",
        angles[0] < 45.0 < angles[-1] and mono,
        ", ".join(f"{r:g} m: {x:.1f} deg" for r, x in sw))
    share = {(r["scenario"], r["model"]): r["lateral_share"] for r in res["closed_loop"]}
    keys = [("base", "no_r4"), ("base", "base"), ("base", "no_r3")]
    if all(k in share for k in keys):
        s4, sb, s3 = (share[k] for k in keys)
        add("closed_loop_ablation", "closed loop: lateral share no_r4 > base > no_r3", s4 > sb > s3,
            f"no_r4 {s4:.2f}, base {sb:.2f}, no_r3 {s3:.2f}")
    if ("small_target", "base") in share and ("large_target", "base") in share:
        ss, sl = share[("small_target", "base")], share[("large_target", "base")]
        add("closed_loop_size", "closed loop: the small target is approached with more lateral "
            "motion than the large one", ss > sl,
            f"small {ss:.2f}, large {sl:.2f}")
    return out


def _panel(ax, m, title):
    lat, lon = np.meshgrid(m["v_lat"], m["v_lon"])
    cs = ax.contourf(lat, lon, m["sigma_d"], levels=20, cmap="viridis")
    gx, gy = m["grad_lat"], m["grad_lon"]
    n = np.hypot(gx, gy)
    n = np.where(n > 0, n, 1.0)
    k = max(1, len(m["v_lat"]) // 8)
    ax.quiver(lat[::k, ::k], lon[::k, ::k], (gx / n)[::k, ::k], (gy / n)[::k, ::k],
              color="w", scale=14, width=0.006)
    ax.set_title(f"{title}\ngradient angle {m['angle_deg']:.0f}°", fontsize=8)
    ax.set_xlabel("lateral velocity [m/s]", fontsize=7)
    ax.set_ylabel("longitudinal velocity [m/s]", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.set_aspect("equal")
    return cs


def figure(res, path):
    """Row 1: base, -R3, -R4 landscapes and the angle versus size; row 2: landscapes for four
    target sizes. Colour: sigma_d after one look-ahead step; arrows: direction of increasing
    uncertainty (normalised)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 4, figsize=(13, 6.6))
    titles = {"base": "(a) base", "no_r3": "(b) −R3 (no motion parallax)",
              "no_r4": "(b) −R4 (no visual divergence)"}
    for ax, name in zip(axes[0], ABLATIONS):
        cs = _panel(ax, res["maps"][name], titles[name])
        fig.colorbar(cs, ax=ax, shrink=0.7).ax.tick_params(labelsize=6)
    ax = axes[0, 3]
    r, ang = np.array(res["size_sweep"]).T
    ax.plot(r, ang, "o-")
    ax.axhline(45, color="0.6", ls=":")
    ax.set_xlabel("target radius [m]", fontsize=7)
    ax.set_ylabel("gradient angle [deg] (0 lateral, 90 longitudinal)", fontsize=7)
    ax.set_ylim(0, 90)
    ax.set_title("(c) size sweep", fontsize=8)
    ax.tick_params(labelsize=6)
    sizes = sorted(res["size_maps"])
    pick = [sizes[round(i * (len(sizes) - 1) / 3)] for i in range(4)]
    for ax, rad in zip(axes[1], pick):
        cs = _panel(ax, res["size_maps"][rad], f"(c) base, target radius {rad:g} m")
        fig.colorbar(cs, ax=ax, shrink=0.7).ax.tick_params(labelsize=6)
    fig.suptitle(f"σ_d after one look-ahead step vs commanded velocity relative to the target "
                 f"(target ahead at {DISTANCE:g} m)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
