"""The paper's behaviour figures with numbers: Fig. 4 (`fig:base-scenario`: the base scenario,
four sensorimotor disturbances, four target manipulations) and Fig. 6 (`fig:extensions`: E1-E6
and two combinations), from the scenario suite's records (`experiments.batch`, trials first).

Each panel of a figure is one condition: one representative trial (the median task error) as
in the paper, and below it the condition's behaviour over all trials. The numbers per
condition (`figure4_rows`, `figure6_rows`) and the claims of the captions (`figure4_claims`,
`figure6_claims`) are computed from the same records; `experiments.behaviour` defines every
measure. Comparisons against "the same steps without the disturbance" pair each trial with the
base scenario's trial of the same seed (same start; the scenario files share seed 0).
"""

from __future__ import annotations

import numpy as np

from aicon_ros.experiments import behaviour as B

# The paper's Fig. 4 does not name its panels; these were chosen from config/scenarios before
# any figure here was computed: one per kind of disturbance (actuation noise, an external drift
# the odometry does not see, displacements of robot and target, a sensor-noise burst) and the
# four target-size manipulations (its caption: "target size variations").
DISTURBANCES = ("disturbance_actuation", "disturbance_drift", "disturbance_kicks",
                "disturbance_noise")
TARGETS = ("small_target", "large_target", "size_grow", "size_shrink")
FIG4 = ("base",) + DISTURBANCES + TARGETS
EXTENSIONS = ("e1_accel", "e1_accel_no_vel", "e2_diffdrive", "e3_target_vel", "e4_fov",
              "e5_camera", "e6_obstacles", "e2_e6", "e4_e5")
LABELS6 = {"e1_accel": "E1", "e1_accel_no_vel": "E1 without velocity", "e2_diffdrive": "E2",
           "e3_target_vel": "E3", "e4_fov": "E4", "e5_camera": "E5", "e6_obstacles": "E6",
           "e2_e6": "E2+E6", "e4_e5": "E4+E5"}

# Thresholds of the claims, declared with them (before the runs they judge)
LATERAL_MIN = 0.05  # "has lateral motion": lateral share >= 0.05 (|v_lat| ~ 22 % of |v|)
HEADING_MIN = 10.0  # deg, "rotating the target to one side": mean heading offset >= 10 deg
IN_VIEW_MIN = 0.95  # "maintains visibility": >= 95 % of steps with the target in view
REPORTED = 0.9  # "being reported": the monitor names a direction in >= 90 % of trials
UNGROUNDED = 0.1  # fraction of d*: "estimation becomes ungrounded": error above 0.1 d*


def _speed(out):
    return np.linalg.norm(np.asarray(out["action"])[..., :2], axis=-1)


def _actuation(prep):
    return prep.scenario.params.static.actuation


def figure4_rows(records, preps):
    """{condition: figures} for FIG4 conditions present in `records` ({name: out}) with their
    `preps` ({name: scenarios.Prepared}); disturbances and size changes are compared with the
    base scenario's trials of the same seeds (needs "base")."""
    base = records.get("base")
    rows = {}
    for name in FIG4:
        if name not in records:
            continue
        out, prep = records[name], preps[name]
        sc = prep.scenario
        d_star, dt = sc.desired_distance, float(sc.params.dt)
        steps = out["d"].shape[1]
        approach, hold = B.phases(out, d_star)
        v_lon, v_lat = B.los_velocity(out, _actuation(prep))
        sig = np.asarray(out["sigma_d"])
        lat_app = B.lateral_share(v_lon, v_lat, approach)
        row = {"trials": int(out["d"].shape[0]), "_lateral_approach_trials": lat_app,
               "lateral_approach": B.band(lat_app),
               "lateral_hold": B.band(B.lateral_share(v_lon, v_lat, hold)),
               "sigma_approach": B.band(B.masked_mean(sig, approach)),
               "sigma_hold": B.band(B.masked_mean(sig, hold)),
               "sigma_approach_vs_hold": B.paired(B.masked_mean(sig, approach),
                                                  B.masked_mean(sig, hold)),
               "arrival_step": B.band(B.arrival(out, d_star).astype(float))}
        if name in DISTURBANCES and base is not None:
            wins = B.disturbance_windows(sc.config)
            mask = B.window_mask(wins, steps, dt)
            row["windows_s"] = [[t0, None if np.isinf(t1) else t1] for t0, t1 in wins]
            row["window_steps"] = int(mask.sum())
            row["sigma_window"] = B.paired(B.masked_mean(sig, mask),
                                           B.masked_mean(base["sigma_d"], mask))
            row["action_window"] = B.paired(B.masked_mean(_speed(out), mask),
                                            B.masked_mean(_speed(base), mask))
        profile = sc.config.get("target", {}).get("size_profile") or []
        if name in TARGETS and profile and base is not None:
            # after the size starts to change, against the base scenario's same steps
            t0 = float(profile[0][0])
            mask = np.arange(steps) * dt >= t0 - 1e-9
            b_lon, b_lat = B.los_velocity(base)
            row["after_change_s"] = t0
            row["lateral_after_change"] = B.paired(B.lateral_share(v_lon, v_lat, mask),
                                                   B.lateral_share(b_lon, b_lat, mask))
        rows[name] = row
    return rows


def _band_text(b, digits=3):
    m, ci, _ = b
    return f"{m:.{digits}f} [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


def _pair_text(p, what="", digits=3):
    return (f"{what}{p['a']:.{digits}f} vs {p['b']:.{digits}f} (x{p['ratio']:.2f}), difference "
            f"{p['diff']:+.{digits}f} [{p['diff_ci99'][0]:+.{digits}f}, "
            f"{p['diff_ci99'][1]:+.{digits}f}]")


def figure4_claims(rows, results):
    """The Fig. 4 caption's sentences as checks. `results`: {name: scenarios.evaluate dict}."""
    from aicon_ros.experiments.claims import FIG4 as WHERE
    from aicon_ros.experiments.claims import SEC_A, claim

    out = []
    if "base" in rows and "base" in results:
        r, row = results["base"], rows["base"]
        out.append(claim("fig4_base_holds_d_star", WHERE, "In the base scenario, the robot "
                         "approaches and maintains the desired distance from a stationary "
                         "target", "base meets its file's criterion (task error over steps "
                         f"{r['criterion']['window'][0]}-{r['criterion']['window'][1]} <= "
                         f"{r['criterion']['task_error']:g} m, honest sigma_d)", r["passed"],
                         f"task error {r['task_error']:.3f} m, NEES {r['nees']:.2f}; "
                         f"arrival at step {row['arrival_step'][0]:.0f} on average"))
        la, p = row["lateral_approach"], row["sigma_approach_vs_hold"]
        out.append(claim("fig4_base_explores_while_uncertain", WHERE, "balancing exploration "
                         "(lateral motion for distance estimation) with goal pursuit "
                         "(longitudinal motion) [the base approach has lateral motion while "
                         "sigma_d is high]", f"base, approaching (before |d - d*| <= "
                         f"{B.ARRIVED:g} d*): lower 99 % bound of the lateral share >= "
                         f"{LATERAL_MIN:g} and <= 1 - {LATERAL_MIN:g} (both kinds of motion), "
                         "and sigma_d then above its holding value (paired 99 % interval "
                         "above 0)", la[1][0] >= LATERAL_MIN and la[1][1] <= 1 - LATERAL_MIN
                         and p["diff_ci99"][0] > 0,
                         f"lateral share approaching {_band_text(la)}, holding "
                         f"{_band_text(row['lateral_hold'])}; sigma_d "
                         + _pair_text(p, "approaching vs holding ") + " m"))
    names = [n for n in DISTURBANCES + TARGETS if n in results]
    if names:
        ok = [n for n in names if results[n]["passed"]]
        out.append(claim("fig4_unmodified_model_appropriate", f"{WHERE}; {SEC_A}", "Under "
                         "sensorimotor disturbances ... and target manipulations ..., the "
                         "same unmodified model generates situation-appropriate behavior",
                         "each of the eight conditions, run with the base model, meets its "
                         "file's criterion", len(ok) == len(names),
                         f"{len(ok)}/{len(names)} meet their criterion"
                         + ("; missed: " + ", ".join(f"{n} ({results[n]['why']})" for n in names
                                                     if n not in ok) if len(ok) < len(names)
                            else "")))
    for n in DISTURBANCES:
        if n not in rows or "sigma_window" not in rows[n]:
            continue
        s, a = rows[n]["sigma_window"], rows[n]["action_window"]
        out.append(claim(f"fig4_disturbance_raises_sigma_and_action:{n}", WHERE,
                         f"Disturbances increase estimation uncertainty, producing stronger "
                         f"corrective actions [{n}]", "inside the disturbance window, per "
                         "trial against the base scenario's same steps and seed: mean sigma_d "
                         "and mean commanded speed |a| both higher (paired 99 % intervals "
                         "above 0)", s["diff_ci99"][0] > 0 and a["diff_ci99"][0] > 0,
                         _pair_text(s, "sigma_d ") + " m; " + _pair_text(a, "|a| ")
                         + f" m/s; window {_windows_text(rows[n]['windows_s'])}"))
    if "small_target" in rows and "large_target" in rows:
        # per trial, paired by seed: same start, only the target's radius differs
        s, la = rows["small_target"], rows["large_target"]
        p = _approach_pair(s, la)
        out.append(claim("fig4_small_more_lateral_than_large", WHERE, "target size variations "
                         "automatically shift the balance between motion parallax and visual "
                         "divergence strategies [small targets are approached with more "
                         "lateral motion than large ones]", "approaching, per trial (same "
                         "seeds): lateral share on small_target above large_target's (99 % "
                         "interval of the paired difference above 0)",
                         p is not None and p["diff_ci99"][0] > 0,
                         _pair_text(p, "small vs large ") if p else "no per-trial shares"))
    if "size_grow" in rows and "size_shrink" in rows and \
            "lateral_after_change" in rows["size_grow"]:
        g, sh = rows["size_grow"]["lateral_after_change"], \
            rows["size_shrink"]["lateral_after_change"]
        out.append(claim("fig4_size_change_shifts_balance", WHERE, "target size variations "
                         "automatically shift the balance between motion parallax and visual "
                         "divergence strategies [a target that grows / shrinks]", "from the "
                         "start of the size change on, per trial against base's same steps "
                         "and seed: lateral share lower while the target grows (size_grow) "
                         "and higher while it shrinks (size_shrink) (paired 99 % intervals "
                         "clear of 0)", g["diff_ci99"][1] < 0 and sh["diff_ci99"][0] > 0,
                         _pair_text(g, "grow vs base ") + "; " + _pair_text(sh, "shrink vs base ")))
    return out


def _approach_pair(a, b):
    """Paired per-trial approach lateral shares of two figure4 rows (kept as `_per_trial`)."""
    x, y = a.get("_lateral_approach_trials"), b.get("_lateral_approach_trials")
    if x is None or y is None:
        return None
    return B.paired(x, y)


def _windows_text(wins):
    return ", ".join(f"[{t0:g}, {'end' if t1 is None else f'{t1:g}'}) s" for t0, t1 in wins)


def figure6_rows(records, covs, preps, results):
    """{extension: figures} for the EXTENSIONS present: task and estimation error (from
    `results`, {name: scenarios.evaluate dict}), heading offset and lateral share approaching
    and holding (velocity or wheel commands), share of steps in view, clearance, and the
    online monitor's reports per trial (`covs`: {name: covs})."""
    from aicon_ros import coverage
    from aicon_ros.experiments import scenarios as S

    rows = {}
    for name in EXTENSIONS:
        if name not in records:
            continue
        out, prep, res = records[name], preps[name], results[name]
        sc = prep.scenario
        d_star, dt = sc.desired_distance, float(sc.params.dt)
        approach, hold = B.phases(out, d_star)
        head = B.heading_offset_deg(out)
        view = B.in_view(out, coverage.half_fov(sc))
        gap = B.clearance(out, np.asarray(sc.params.obstacles.radius),
                          float(sc.params.robot.radius))
        every = max(1, int(round(S.SAMPLE_PERIOD_S / dt)))
        reports = B.report_times(prep.model, out, covs[name], every, dt)
        est = np.abs(np.asarray(out["d_hat"]) - np.asarray(out["d"]))
        a, b = res["criterion"]["window"]
        q = max(1, (b - a) // 4)
        row = {"label": LABELS6[name], "model": prep.model.name, "trials": int(out["d"].shape[0]),
               "actuation": _actuation(prep), "passed": res["passed"],
               "expect": res["criterion"]["expect"], "task_error": res["task_error"],
               "criterion_task_error": res["criterion"]["task_error"],
               "estimate_error": res["estimate_error"],
               "estimate_growth": float(est[:, b - q:b].mean())
               / max(float(est[:, a:a + q].mean()), 1e-12),
               "d_star": d_star,
               "heading_approach": B.band(B.masked_mean(head, approach)),
               "heading_hold": B.band(B.masked_mean(head, hold)),
               "in_view": B.band(view.mean(axis=1)),
               "in_view_worst_trial": float(view.mean(axis=1).min()),
               "reported_share": float(np.isfinite(reports).mean()),
               "report_time_median_s": float(np.nanmedian(reports))
               if np.isfinite(reports).any() else None,
               "fov_deg": float(np.degrees(2 * coverage.half_fov(sc)))}
        if np.isfinite(gap).any():
            per = gap.min(axis=1)
            row.update({"min_clearance": float(per.min()),
                        "min_clearance_median": float(np.median(per)),
                        "touching_trials": int((per <= 0).sum()),
                        "d_safety": res.get("d_safety")})
        if row["actuation"] in ("velocity", "diffdrive"):
            v_lon, v_lat = B.los_velocity(out, row["actuation"])
            row["lateral_approach"] = B.band(B.lateral_share(v_lon, v_lat, approach))
            row["lateral_hold"] = B.band(B.lateral_share(v_lon, v_lat, hold))
            w = np.abs(B.yaw_rate(out, row["actuation"], float(sc.params.robot.wheel_separation)))
            row["yaw_rate_approach"] = B.band(B.masked_mean(w, approach))
            row["yaw_rate_hold"] = B.band(B.masked_mean(w, hold))
            row["yaw_rate_limit"] = float(sc.params.robot.yaw_rate_limit)
        rows[name] = row
    return rows


def figure6_claims(rows, base_row=None):
    """The Fig. 6 caption's and its section's sentences as checks. `base_row`: Fig. 4's base
    row (the holonomic robot's lateral share, for E2's comparison; optional)."""
    from aicon_ros.experiments.claims import FIG6, SEC_C, claim

    out = []
    passing = [n for n in EXTENSIONS if n in rows and rows[n]["expect"] == "pass"]
    if passing:
        ok = [n for n in passing if rows[n]["passed"]]
        out.append(claim("fig6_appropriate_behaviour", FIG6, "Despite these changes to the "
                         "network, appropriate behavior emerges", "every extension and "
                         "combination but E1 without velocity meets its file's criterion",
                         len(ok) == len(passing), f"{len(ok)}/{len(passing)}"
                         + ("; missed: " + ", ".join(rows[n]["label"] for n in passing
                                                     if n not in ok) if len(ok) < len(passing)
                            else "")))
    if "e2_diffdrive" in rows:
        r = rows["e2_diffdrive"]
        h, la = r["heading_approach"], r.get("lateral_approach")
        ok = h[1][0] >= HEADING_MIN and la is not None and la[1][0] >= LATERAL_MIN
        ev = (f"heading offset approaching {_band_text(h, 1)} deg (holding "
              f"{_band_text(r['heading_hold'], 1)}); lateral share approaching "
              f"{_band_text(la) if la else 'n/a'}")
        if base_row is not None:
            ev += f" (holonomic base {_band_text(base_row['lateral_approach'])})"
        out.append(claim("fig6_e2_rotates_for_lateral_motion", f"{FIG6}; {SEC_C}", "the "
                         "differential-drive robot compensates for lost lateral motion through "
                         "rotation (\"rotating the target to one side, moving forward, and then "
                         "reorienting toward the target as needed\")", "E2, approaching: lower "
                         f"99 % bounds of the heading offset >= {HEADING_MIN:g} deg (target to "
                         f"one side) and of the lateral share of its (forward-only) motion "
                         f"relative to the line of sight >= {LATERAL_MIN:g}", ok, ev))
    fov = [n for n in ("e4_fov", "e4_e5") if n in rows]
    if "e4_fov" in rows:
        r = rows["e4_fov"]
        out.append(claim("fig6_e4_keeps_target_in_view", FIG6, "the restricted-FOV robot "
                         "actively maintains target visibility", f"E4 ({r['fov_deg']:.0f} deg "
                         "field of view): lower 99 % bound of the per-trial share of steps with "
                         f"the target's centre in view >= {IN_VIEW_MIN:g}",
                         r["in_view"][1][0] >= IN_VIEW_MIN,
                         f"in view {_band_text(r['in_view'])}, worst trial "
                         f"{r['in_view_worst_trial']:.3f}"))
    for n in ("e6_obstacles",):
        if n in rows and "min_clearance" in rows[n]:
            r = rows[n]
            out.append(claim("fig6_e6_approach_and_avoidance", FIG6, "the obstacle scenario "
                             "balances approach and avoidance", "E6: no trial touches an "
                             "obstacle (every trial's minimum clearance > 0) and the task "
                             "error meets the file's criterion",
                             r["touching_trials"] == 0 and r["task_error"]
                             <= r["criterion_task_error"],
                             f"minimum clearance {r['min_clearance']:.2f} m (median trial "
                             f"{r['min_clearance_median']:.2f} m, d_safety "
                             f"{r['d_safety'] if r['d_safety'] is not None else 'n/a'}), "
                             f"{r['touching_trials']} trials touching; task error "
                             f"{r['task_error']:.3f} m (criterion {r['criterion_task_error']:g})"))
    combos = [n for n in ("e2_e6", "e4_e5") if n in rows]
    if combos:
        parts, ok = [], True
        for n in combos:
            r = rows[n]
            good = r["passed"]
            text = f"{r['label']}: {'passes' if r['passed'] else 'misses'} (task error " \
                f"{r['task_error']:.3f} m)"
            if "min_clearance" in r:
                good = good and r["touching_trials"] == 0
                text += f", minimum clearance {r['min_clearance']:.2f} m"
            if n in fov:
                good = good and r["in_view"][1][0] >= IN_VIEW_MIN
                text += f", in view {_band_text(r['in_view'])}"
            ok = ok and good
            parts.append(text)
        out.append(claim("fig6_combinations", SEC_C, "Combinations of extensions (e.g., "
                         "differential-drive with obstacles, restricted FOV with camera-like "
                         "measurements) also produce appropriate behavior without any "
                         "additional engineering", "E2+E6 and E4+E5 meet their files' "
                         "criteria; E2+E6 touches no obstacle; E4+E5 keeps the target in view "
                         f"(lower 99 % bound >= {IN_VIEW_MIN:g})", ok, "; ".join(parts)))
    if "e1_accel_no_vel" in rows:
        r = rows["e1_accel_no_vel"]
        e1 = rows.get("e1_accel")
        only = all(rows[n]["passed"] for n in passing)
        fails = r["task_error"] > r["criterion_task_error"]
        out.append(claim("fig6_single_failure", f"{FIG6}; {SEC_C}", "The single failure ... "
                         "occurs when acceleration control is combined with removal of velocity "
                         "measurements", "E1 without velocity misses the task (error above its "
                         "file's bound) while E1 and every other extension meet theirs",
                         fails and only and (e1 is None or e1["passed"]),
                         f"E1 without velocity {r['task_error']:.3f} m (bound "
                         f"{r['criterion_task_error']:g}); E1 "
                         + (f"{e1['task_error']:.3f} m, {'passes' if e1['passed'] else 'misses'}"
                            if e1 else "not run")))
        ungrounded = r["estimate_error"] > UNGROUNDED * r["d_star"] and r["estimate_growth"] >= 1.5
        reported = r["reported_share"] >= REPORTED and (e1 is None or e1["reported_share"] == 0)
        out.append(claim("fig6_e1_no_vel_diverges_and_is_reported", SEC_C, "Integrating "
                         "acceleration alone cannot determine absolute velocity ... estimation "
                         "becomes ungrounded, and behavior fails [and the online diagnosis "
                         "reports it]", f"E1 without velocity: estimation error over the window "
                         f"> {UNGROUNDED:g} d* and growing (last quarter >= 1.5 x first); the "
                         "monitor names an unobservable direction in >= "
                         f"{100 * REPORTED:.0f} % of trials, and in none of E1's",
                         ungrounded and reported,
                         f"estimation error {r['estimate_error']:.2f} m, growth "
                         f"{r['estimate_growth']:.2f}; reported in "
                         f"{100 * r['reported_share']:.0f} % of trials (median at "
                         f"{r['report_time_median_s'] or float('nan'):.0f} s); E1: "
                         + (f"{100 * e1['reported_share']:.0f} %" if e1 else "not run")))
    return out


# ----------------------------------------------------------------------------- figures


def _mean_band(ax, t, x, color, label, ls="-"):
    from aicon_ros.analysis.stats import mean_band

    mean, half, _ = mean_band(np.asarray(x, float), 0.99)
    ax.plot(t, mean, color=color, lw=1.1, ls=ls, label=label)
    if np.isfinite(half).any():
        ax.fill_between(t, mean - half, mean + half, color=color, alpha=0.2, lw=0)


def _shade(ax, windows, end):
    for t0, t1 in windows:
        ax.axvspan(t0, end if t1 is None else min(t1, end), color="C1", alpha=0.12, lw=0)


def _style(ax, ylabel=None):
    ax.tick_params(labelsize=6)
    ax.grid(alpha=0.3)
    if ylabel:
        ax.set_ylabel(ylabel, fontsize=7)


def _trajectory(ax, out, prep, res, title, failure=False):
    from aicon_ros.experiments import figures

    sc = prep.scenario
    seed = figures.representative_seed(out, res["criterion"]["window"], sc.desired_distance)
    figures.trajectory_panel(ax, out, seed, sc, title=title, d_safety=res.get("d_safety"))
    if failure:
        ax.set_facecolor("#fbe3e3")


def figure4(records, preps, results, rows, path):
    """Fig. 4 with numbers: per condition (columns) a representative trial's trajectory, then
    sigma_d and the commanded speed over time (mean over trials, 99 % bands) against the base
    scenario's (grey, dashed), the disturbance window or size change shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in FIG4 if n in records]
    fig, axes = plt.subplots(3, len(names), figsize=(2.35 * len(names), 7.4), squeeze=False)
    base = records.get("base")
    for j, n in enumerate(names):
        out, prep, row = records[n], preps[n], rows[n]
        sc = prep.scenario
        dt = float(sc.params.dt)
        t = np.arange(out["d"].shape[1]) * dt
        la, lh = row["lateral_approach"][0], row["lateral_hold"][0]
        _trajectory(axes[0, j], out, prep, results[n], f"{n}\nlateral share approach "
                    f"{la:.2f}, hold {lh:.2f}")
        wins = row.get("windows_s") or ([[row["after_change_s"], None]]
                                        if "after_change_s" in row else [])
        for i, (key, ylabel) in enumerate((("sigma_d", "σ_d [m]"), ("speed", "|a| [m/s]")),
                                          start=1):
            ax = axes[i, j]
            get = (lambda o: np.asarray(o["sigma_d"])) if key == "sigma_d" else _speed
            if base is not None and n != "base":
                _mean_band(ax, t, get(base), "0.5", "base", ls="--")
            _mean_band(ax, t, get(out), "C0" if i == 1 else "C1", n)
            if key == "speed":
                v_lon, v_lat = B.los_velocity(out, _actuation(prep))
                ax.plot(t, np.abs(v_lat).mean(axis=0), color="C2", lw=0.9, ls=":",
                        label="|lateral| (mean)")
            if key == "sigma_d":
                ax.set_yscale("log")
            _shade(ax, wins, t[-1])
            _style(ax, ylabel if j == 0 else None)
            if i == 2:
                ax.set_xlabel("t [s]", fontsize=7)
            if key == "sigma_d" and "sigma_window" in row:
                p = row["sigma_window"]
                ax.set_title(f"window: σ_d x{p['ratio']:.2f}, |a| "
                             f"x{row['action_window']['ratio']:.2f}", fontsize=7)
        if j == 0:
            axes[2, 0].legend(fontsize=5, loc="upper right")
    axes[1, -1].legend(fontsize=5, loc="upper right")
    fig.suptitle(f"Fig. 4 reproduced: base, four sensorimotor disturbances, four target "
                 f"manipulations ({rows[names[0]]['trials']} trials each; shaded: disturbance "
                 "window / size change)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def figure6(records, preps, results, rows, path):
    """Fig. 6 with numbers: per extension (columns) a representative trial's trajectory (red:
    the expected failure), then the behaviour its caption names over time (mean over trials,
    99 % bands): heading offset (E2), share of trials with the target in view (E4, E4+E5),
    clearance (E6, E2+E6: the closest trial and the median), the estimation error and sigma_d
    with the median report time (E1 without velocity), else the task error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aicon_ros import coverage

    names = [n for n in EXTENSIONS if n in records]
    fig, axes = plt.subplots(2, len(names), figsize=(2.35 * len(names), 5.2), squeeze=False)
    for j, n in enumerate(names):
        out, prep, row, res = records[n], preps[n], rows[n], results[n]
        sc = prep.scenario
        t = np.arange(out["d"].shape[1]) * float(sc.params.dt)
        fail = row["expect"] == "fail"
        _trajectory(axes[0, j], out, prep, res, f"{row['label']} [{row['model']}]\n"
                    f"{row['task_error']:.2f} m, "
                    + ("fails as expected" if fail and row["passed"]
                       else "pass" if row["passed"] else "MISS"), failure=fail)
        ax = axes[1, j]
        if n == "e2_diffdrive":
            _mean_band(ax, t, B.heading_offset_deg(out), "C0", "heading offset")
            ax.set_title(f"heading offset approaching {row['heading_approach'][0]:.0f}°",
                         fontsize=7)
            _style(ax, "|bearing| [deg]")
        elif n in ("e4_fov", "e4_e5"):
            view = B.in_view(out, coverage.half_fov(sc)).astype(float)
            _mean_band(ax, t, view, "C2", "in view")
            ax.set_ylim(-0.05, 1.05)
            ax.set_title(f"in view {100 * row['in_view'][0]:.1f} % of steps", fontsize=7)
            _style(ax, "target in view (share)")
        elif "min_clearance" in row:
            gap = B.clearance(out, np.asarray(sc.params.obstacles.radius),
                              float(sc.params.robot.radius))
            ax.plot(t, gap.min(axis=0), color="C3", lw=1.0, label="closest trial")
            ax.plot(t, np.median(gap, axis=0), color="C0", lw=1.0, label="median trial")
            ax.axhline(0.0, color="k", lw=0.7)
            if row.get("d_safety"):
                ax.axhline(row["d_safety"], color="0.5", ls="--", lw=0.7, label="d_safety")
            ax.set_ylim(-0.5, max(5.0, 2 * (row.get("d_safety") or 0)))
            ax.set_title(f"min clearance {row['min_clearance']:.2f} m", fontsize=7)
            ax.legend(fontsize=5)
            _style(ax, "clearance [m]")
        elif n == "e1_accel_no_vel":
            est = np.abs(np.asarray(out["d_hat"]) - np.asarray(out["d"]))
            _mean_band(ax, t, est, "C3", "|d̂ − d|")
            _mean_band(ax, t, out["sigma_d"], "C0", "σ_d")
            if row["report_time_median_s"] is not None:
                ax.axvline(row["report_time_median_s"], color="k", ls=":", lw=0.9,
                           label="reported (median)")
            ax.set_yscale("log")
            ax.set_title(f"reported in {100 * row['reported_share']:.0f} % of trials",
                         fontsize=7)
            ax.legend(fontsize=5)
            _style(ax, "[m]")
        else:
            _mean_band(ax, t, np.abs(np.asarray(out["d"]) - sc.desired_distance), "C0",
                       "|d − d*|")
            ax.set_yscale("log")
            _style(ax, "task error [m]")
        if fail:
            ax.set_facecolor("#fbe3e3")
        ax.set_xlabel("t [s]", fontsize=7)
    fig.suptitle(f"Fig. 6 reproduced: extensions E1-E6 and combinations "
                 f"({rows[names[0]]['trials']} trials each)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
