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

The arrows of the figure: the gradient's direction at every ARROW_EVERY-th grid point
(`arrows`); `arrows_point_up` checks them against the plotted field itself (finite differences
of sigma_d on the grid), so the figure shows what its caption says.

The closed-loop check: per trial, the share of the commanded motion that is lateral (relative
to the true line of sight), sum v_lat^2 / sum (v_lat^2 + v_lon^2) over all steps, for base,
-R3, -R4 on the base scenario and base on the small and large target scenarios
(config/scenarios, run by the scenario suite's batched runner, or passed in as records); the
same seeds in every case, so differences are paired.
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
ARROW_EVERY = GRID // 8  # grid points between drawn arrows
# Thresholds of the claims, declared with them
NO_LATERAL = 0.10  # "can no longer reduce ... through lateral motion": |dsigma^2/dv_lat| at the
#                    reference <= 10 % of the full model's
ARROWS_UP = 0.95  # share of drawn arrows that must point up the plotted sigma_d field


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
    """Per trial, the share of the squared commanded speed that is lateral to the true line of
    sight over all steps, from the scenario runner's records (pose, target, action)."""
    from aicon_ros.experiments import behaviour as B

    return B.lateral_share(*B.los_velocity(out))


def arrows(m, every=ARROW_EVERY):
    """(v_lat, v_lon, u, v) of the drawn arrows: the gradient's unit direction (towards
    increasing sigma_d) at every `every`-th grid point; zero where the gradient vanishes."""
    lat, lon = np.meshgrid(m["v_lat"], m["v_lon"])
    gx, gy = m["grad_lat"], m["grad_lon"]
    n = np.hypot(gx, gy)
    n = np.where(n > 0, n, 1.0)
    k = slice(None, None, max(1, every))
    return lat[k, k], lon[k, k], (gx / n)[k, k], (gy / n)[k, k]


def arrows_point_up(m, every=ARROW_EVERY):
    """(share, n): of the drawn arrows where the plotted sigma_d field has a slope, the share
    that points up it (positive dot product with the field's finite-difference gradient)."""
    h = float(m["v_lat"][1] - m["v_lat"][0])
    d_lon, d_lat = np.gradient(m["sigma_d"], h)
    k = slice(None, None, max(1, every))
    _, _, u, v = arrows(m, every)
    fx, fy = d_lat[k, k], d_lon[k, k]
    slope = np.hypot(fx, fy) > 1e-9
    arrow = np.hypot(u, v) > 0
    use = slope & arrow
    up = (u * fx + v * fy) > 0
    return float(up[use].mean()) if use.any() else float("nan"), int(use.sum())


def closed_loop_uses(trials, steps, cases=CLOSED_LOOP):
    """The closed loop's runs, as `scenarios.quick_for` takes them: [(prep, steps, trials)]."""
    from aicon_ros.experiments import scenarios as S

    return [(S.prepare(scenario, model=model, allow_mismatch=True), steps, trials)
            for scenario, model in cases]


def closed_loop(trials=100, steps=None, cases=CLOSED_LOOP, progress=None,
                compiler_options=None, records=None, first_seed=0):
    """[{scenario, model, trials, lateral_share (mean), lateral_ci99, per_trial, task_error}]
    of closed-loop runs. `records`: {(scenario, model): runner records} run elsewhere (then
    nothing runs here); else `scenarios.run` with `compiler_options` (default
    `scenarios.quick_for` these runs) and seeds from `first_seed`."""
    from aicon_ros.experiments import behaviour as B
    from aicon_ros.experiments import scenarios as S

    rows = []
    uses = closed_loop_uses(trials, steps, cases)
    if records is None and compiler_options is None:
        compiler_options = S.quick_for(uses)
    for (scenario, model), (prep, _, _) in zip(cases, uses):
        if progress is not None:
            progress(f"{scenario}/{model}")
        if records is not None:
            out = records[(scenario, model)]
        else:
            out, _ = S.run(prep, trials, steps=steps, compiler_options=compiler_options,
                           first_seed=first_seed)
        a, b = prep.scenario.criterion["window"]
        err = np.abs(out["d"][:, a:b] - prep.scenario.desired_distance)
        per = lateral_share(out)
        mean, ci, n = B.band(per)
        rows.append({"scenario": scenario, "model": model, "trials": n,
                     "lateral_share": mean, "lateral_ci99": ci, "per_trial": per.tolist(),
                     "task_error": float(err.mean()) if err.size else float("nan")})
    return rows


def run_landscape(trials=100, steps=None, sizes=SIZES, progress=None,
                  closed_loop_cases=CLOSED_LOOP, compiler_options=None, records=None,
                  first_seed=0):
    """Everything of the part: landscapes (for the figure), angles, arrows, closed-loop
    shares, claims, timing. The JSON part is `summary(result)`; `compiler_options`,
    `records`, `first_seed`: the closed loop's (`closed_loop`)."""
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
                       compiler_options=compiler_options, records=records,
                       first_seed=first_seed)
    t2 = time.perf_counter()
    drawn = {**{f"{k}": v for k, v in maps.items()},
             **{f"size {r:g} m": v for r, v in size_maps.items() if r in _drawn_sizes(size_maps)}}
    up = {k: arrows_point_up(v) for k, v in drawn.items()}
    res = {"maps": maps, "size_maps": size_maps, "ablation": ablation, "size_sweep": sweep,
           "reference_gradient": {k: v["ref_grad"] for k, v in maps.items()},
           "arrows_up": up, "closed_loop": loop,
           "timing": {"landscapes_s": t1 - t0, "closed_loop_s": t2 - t1}}
    res["claims"] = claims(res)
    return res


def _drawn_sizes(size_maps):
    """The four sizes the figure's second row draws: smallest, largest and two between."""
    sizes = sorted(size_maps)
    return [sizes[round(i * (len(sizes) - 1) / 3)] for i in range(4)] if sizes else []


def summary(res):
    """DIR/landscape.json."""
    loop = [{k: v for k, v in r.items() if k != "per_trial"} for r in res["closed_loop"]]
    return {"ablation": res["ablation"], "size_sweep": res["size_sweep"],
            "reference_gradient": res["reference_gradient"], "arrows_up": res["arrows_up"],
            "closed_loop": loop, "claims": res["claims"],
            "configuration": {"distance_m": DISTANCE, "reference_command_m_s": [REF_SPEED,
                              REF_SPEED], "angle": "0 deg lateral, 90 deg longitudinal"},
            "timing": res["timing"]}


def claims(res):
    """The paper's sentences about the landscapes as checks: [claims.claim(...)]."""
    from aicon_ros.experiments import behaviour as B
    from aicon_ros.experiments.claims import FIG5, SEC_B, SEC_SUM, claim

    a = res["ablation"]
    out = []

    def add(*args):
        out.append(claim(*args))

    up = res.get("arrows_up", {})
    add("arrows_increasing_uncertainty", FIG5, "the gradient of uncertainty, with arrows "
        "indicating directions of increasing uncertainty", f"in every drawn panel at least "
        f"{100 * ARROWS_UP:.0f} % of the arrows point up the plotted sigma_d field (positive "
        "dot product with its finite-difference gradient)",
        bool(up) and all(s >= ARROWS_UP for s, _ in up.values()),
        ", ".join(f"{k} {100 * s:.0f} % of {n}" for k, (s, n) in up.items()) or "no panels")
    add("ablation_no_r4_lateral", f"{FIG5}; {SEC_B}", "Ablating visual divergence (R4) ... "
        "shifts behavioral preferences toward lateral ... motion", "gradient angle at the "
        "reference command < 45 deg and below the full model's",
        a["no_r4"] < 45.0 and a["no_r4"] < a["base"],
        f"no_r4 {a['no_r4']:.1f} deg, base {a['base']:.1f} deg")
    add("ablation_no_r3_longitudinal", f"{FIG5}; {SEC_B}", "Ablating ... motion parallax (R3) "
        "shifts behavioral preferences toward ... longitudinal motion", "gradient angle at the "
        "reference command > 45 deg and above the full model's",
        a["no_r3"] > 45.0 and a["no_r3"] > a["base"],
        f"no_r3 {a['no_r3']:.1f} deg, base {a['base']:.1f} deg")
    ref = res.get("reference_gradient", {})
    if "no_r3" in ref and "base" in ref:
        r3, rb = abs(ref["no_r3"][1]), abs(ref["base"][1])
        add("no_r3_no_lateral_reduction", SEC_B, "When we remove the motion parallax "
            "interconnection (R3), the network can no longer reduce distance uncertainty "
            "through lateral motion", f"|d sigma_d^2 / d v_lat| at the reference command <= "
            f"{100 * NO_LATERAL:.0f} % of the full model's", r3 <= NO_LATERAL * rb,
            f"no_r3 {r3:.2e}, base {rb:.2e} ({100 * r3 / max(rb, 1e-300):.1f} %)")
    sw = res["size_sweep"]
    angles = [x for _, x in sw]
    add("size_sweep_small_lateral_large_longitudinal", FIG5, "small targets favor lateral "
        "motion (motion parallax more informative) while large targets favor longitudinal "
        "approaches", f"gradient angle < 45 deg at {sw[0][0]:g} m and > 45 deg at "
        f"{sw[-1][0]:g} m", angles[0] < 45.0 < angles[-1],
        f"{sw[0][0]:g} m: {angles[0]:.1f} deg, {sw[-1][0]:g} m: {angles[-1]:.1f} deg")
    if "no_r3" in a and "no_r4" in a:
        s0, s1 = angles[0], angles[-1]
        like = abs(s0 - a["no_r4"]) < abs(s0 - a["no_r3"]) and \
            abs(s1 - a["no_r3"]) < abs(s1 - a["no_r4"])
        add("size_resembles_ablation", SEC_B, "Small targets produce gradient landscapes "
            "resembling the R4-ablated case, while large targets resemble the R3-ablated case",
            f"the angle at {sw[0][0]:g} m is nearer no_r4's than no_r3's, the angle at "
            f"{sw[-1][0]:g} m nearer no_r3's than no_r4's", like,
            f"{sw[0][0]:g} m {s0:.1f}, {sw[-1][0]:g} m {s1:.1f}, no_r4 {a['no_r4']:.1f}, "
            f"no_r3 {a['no_r3']:.1f} deg")
    mono = all(b >= a_ - 1.0 for a_, b in zip(angles, angles[1:]))  # 1 deg numerical slack
    steps_ = [b - a_ for a_, b in zip(angles, angles[1:])]
    span = angles[-1] - angles[0]
    smooth = bool(steps_) and max(steps_) <= 0.5 * span
    add("size_sweep_continuous", SEC_B, "Intermediate sizes show continuous transitions",
        "the angle is non-decreasing in size (1 deg slack) and no step between neighbouring "
        "sizes carries more than half the whole change", mono and smooth,
        ", ".join(f"{r:g} m: {x:.1f}" for r, x in sw) + " deg"
        + (f"; largest step {max(steps_):.1f} of {span:.1f} deg" if steps_ else ""))
    per = {(r["scenario"], r["model"]): np.asarray(r["per_trial"]) for r in res["closed_loop"]
           if "per_trial" in r}

    def pair(x, y):
        return B.paired(per[x], per[y])

    def show(p, x, y):
        return (f"{x} {p['a']:.3f}, {y} {p['b']:.3f}, difference {p['diff']:+.3f} "
                f"[{p['diff_ci99'][0]:+.3f}, {p['diff_ci99'][1]:+.3f}]")

    base, r3, r4 = ("base", "base"), ("base", "no_r3"), ("base", "no_r4")
    small, large = ("small_target", "base"), ("large_target", "base")
    if base in per and r3 in per:
        p = pair(r3, base)
        add("closed_loop_no_r3_longitudinal", SEC_B, "The model automatically compensates by "
            "producing longitudinal motion that exploits visual divergence (R4) instead",
            "closed loop, base scenario, per trial: lateral share without R3 below the full "
            "model's (99 % interval of the paired difference below 0)", p["diff_ci99"][1] < 0,
            show(p, "no_r3", "base"))
    if base in per and r4 in per:
        p = pair(r4, base)
        add("closed_loop_no_r4_lateral", SEC_B, "The converse occurs when we ablate visual "
            "divergence: the model shifts to lateral motion exploiting motion parallax",
            "closed loop, base scenario, per trial: lateral share without R4 above the full "
            "model's (99 % interval of the paired difference above 0)", p["diff_ci99"][0] > 0,
            show(p, "no_r4", "base"))
    if small in per and large in per:
        p = pair(small, large)
        add("closed_loop_size", FIG5, "small targets favor lateral motion ... while large "
            "targets favor longitudinal approaches [closed loop]", "per trial (same seeds): "
            "lateral share on small_target above large_target's (99 % interval of the paired "
            "difference above 0)", p["diff_ci99"][0] > 0, show(p, "small", "large"))
    if all(k in per for k in (base, r3, r4, small, large)):
        ps, pl, p4, p3 = pair(small, base), pair(large, base), pair(r4, base), pair(r3, base)
        same = (ps["diff_ci99"][0] > 0 and p4["diff_ci99"][0] > 0
                and pl["diff_ci99"][1] < 0 and p3["diff_ci99"][1] < 0)
        add("size_and_ablation_same_shift", SEC_SUM, "both manipulations [ablation and target "
            "size] produce identical shifts in behavioral strategy", "closed loop, paired "
            "against base: the small target and no_r4 both raise the lateral share, the large "
            "target and no_r3 both lower it (each 99 % interval clear of 0)", same,
            "; ".join(f"{k} {p['diff']:+.3f} [{p['diff_ci99'][0]:+.3f}, "
                      f"{p['diff_ci99'][1]:+.3f}]" for k, p in
                      (("small", ps), ("no_r4", p4), ("large", pl), ("no_r3", p3))))
    return out


def _panel(ax, m, title):
    lat, lon = np.meshgrid(m["v_lat"], m["v_lon"])
    cs = ax.contourf(lat, lon, m["sigma_d"], levels=20, cmap="viridis")
    ax.quiver(*arrows(m), color="w", scale=14, width=0.006)  # towards increasing sigma_d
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
    for ax, rad in zip(axes[1], _drawn_sizes(res["size_maps"])):
        cs = _panel(ax, res["size_maps"][rad], f"(c) base, target radius {rad:g} m")
        fig.colorbar(cs, ax=ax, shrink=0.7).ax.tick_params(labelsize=6)
    fig.suptitle(f"σ_d after one look-ahead step vs commanded velocity relative to the target "
                 f"(target ahead at {DISTANCE:g} m); arrows: directions of increasing "
                 "uncertainty", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
