"""Worlds drawn from declared distributions, split into a tuning and an evaluation set.

A *family* is a distribution over scenarios (a function of a numpy generator that returns the
scenario's mapping over config/scenarios/base.yaml). A *split* fixes the generator seeds:
world k of family f in split s is drawn from `default_rng([SPLITS[s], family index, k])`, and
its episode seeds (the scenario's `seed`, PRNG keys 1000 * seed + 0..n-1) lie in a range that
no shipped file, test or other split uses. Tests and sweeps use the tuning split; the
evaluation split is only reported (docs/design.md, "Judged out of sample").

    worlds = draw("tune", per_family=3)          # [(family, name, mapping), ...]
    results = run(worlds, seeds=20)              # one result dict per world (scenarios.evaluate)
    table = summarise(results)                   # per family: pass share, NEES, failures

Each world's criterion is the shipped files' (config/scenarios/base.yaml): mean |d - d*| over
the last 200 steps at most 0.01 d* for a plain world (stationary target of constant size, no
disturbance, no sensor fault, velocity control, 360 deg sensor) and 0.05 d* otherwise; NEES per
dimension of d and of the target's velocity in [0.3, 3], at most 5 % of steps beyond their
3-sigma tail; no collision. Episodes are longer where the approach needs it (far starts, fast
targets). Worlds that are impossible by construction (a target faster than 90 % of the
robot's top speed) are never drawn.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

V_MAX = 8.0  # the robot's top speed in every shipped scenario (m/s)
DT = 0.05
SPLITS = {"tune": 1, "eval": 2}
# Episode seeds of world k in split s: scenario seed = SEED_BASE * s + k (keys 1000x that).
SEED_BASE = 100_000
FAST = 0.9 * V_MAX  # the fastest target drawn
JUDGED = ("d", "target_vel")  # the estimates whose honesty a drawn world's criterion judges
# Episode lengths: few distinct ones, since each is a compiled runner of its own.
STEP_BUCKETS = (300, 400, 600, 900, 1200)


@dataclass(frozen=True)
class Family:
    name: str
    description: str
    draw: Callable  # (rng) -> scenario mapping (over base.yaml)


def _u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


def _log_u(rng, lo, hi):
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _heading(rng):
    return _u(rng, -math.pi, math.pi)


def _moving(rng, speed):
    """A target moving at `speed` in a random frame: world (random heading), line of sight or
    robot heading (random direction in that frame)."""
    frame = str(rng.choice(["world", "line_of_sight", "robot_heading"]))
    a = _heading(rng)
    vel = [speed * math.cos(a), speed * math.sin(a)]
    return {"motion": "scripted", "random_heading": frame == "world",
            "segments": [{"t": 0.0, "vel": vel, "frame": frame}]}


def _target_speed(rng):
    return {"target": _moving(rng, _u(rng, 0.5, FAST))}


def _heading_steps(rng):
    speed = _u(rng, 1.0, 0.7 * V_MAX)
    frame = str(rng.choice(["world", "line_of_sight"]))
    t, a, segs = 0.0, _heading(rng), []
    while t < 14.0:
        segs.append({"t": round(t, 2), "vel": [speed * math.cos(a), speed * math.sin(a)],
                     "frame": frame})
        t += _u(rng, 1.0, 5.0)
        a += _u(rng, -math.pi, math.pi)
    return {"target": {"motion": "scripted", "random_heading": frame == "world",
                       "segments": segs}}


def _heading_swing(rng):
    target = _moving(rng, _u(rng, 1.0, 0.7 * V_MAX))
    target["heading_oscillation"] = {"amplitude": _u(rng, 0.1, 1.5),
                                     "frequency": _log_u(rng, 0.05, 3.0),
                                     "phase": _heading(rng)}
    return {"target": target}


def _stop_and_go(rng):
    frame = str(rng.choice(["world", "line_of_sight"]))
    t, go, segs = 0.0, bool(rng.integers(2)), []
    while t < 14.0:
        speed = _u(rng, 1.0, 0.8 * V_MAX) if go else 0.0
        a = _heading(rng)
        segs.append({"t": round(t, 2), "vel": [speed * math.cos(a), speed * math.sin(a)],
                     "frame": frame})
        t += _u(rng, 0.5, 5.0)
        go = not go
    return {"target": {"motion": "scripted", "random_heading": frame == "world",
                       "segments": segs}}


def _accel_bursts(rng):
    """Short accelerations (5-20 m/s^2 for 0.1-0.5 s) from a cruise velocity, as a velocity
    ramp of one segment per tick."""
    v = np.array([_u(rng, -1, 1), _u(rng, -1, 1)]) * _u(rng, 0.0, 0.4 * V_MAX) / math.sqrt(2)
    segs = [{"t": 0.0, "vel": [float(v[0]), float(v[1])], "frame": "world"}]
    t = _u(rng, 1.0, 4.0)
    for _ in range(int(rng.integers(1, 4))):
        acc, dur, a = _u(rng, 5.0, 20.0), _u(rng, 0.1, 0.5), _heading(rng)
        ticks = max(1, int(round(dur / DT)))
        for i in range(ticks):
            v = v + acc * DT * np.array([math.cos(a), math.sin(a)])
            speed = float(np.linalg.norm(v))
            if speed > FAST:
                v = v * FAST / speed
            segs.append({"t": round(t + i * DT, 3), "vel": [float(v[0]), float(v[1])],
                         "frame": "world"})
        t += ticks * DT + _u(rng, 1.0, 4.0)
    return {"target": {"motion": "scripted", "random_heading": True, "segments": segs}}


def _size(rng):
    """Radius 0.2-4 m with ramps and steps of up to +-50 %, the target at rest or moving."""
    r = _log_u(rng, 0.2, 4.0)
    profile, t = [[0.0, r]], _u(rng, 2.0, 6.0)
    for _ in range(int(rng.integers(1, 3))):
        new = float(np.clip(r * (1.0 + _u(rng, -0.5, 0.5)), 0.2, 4.0))
        span = DT if rng.random() < 0.5 else _u(rng, 1.0, 5.0)
        profile += [[round(t, 3), r], [round(t + span, 3), new]]
        r, t = new, t + span + _u(rng, 1.0, 4.0)
    target = {"size_profile": profile}
    if rng.random() < 0.5:
        target.update(_moving(rng, _u(rng, 0.5, 0.5 * V_MAX)))
    return {"target": target}


def _starts(rng):
    """Start 2-80 m from a stationary target, d* 3-25 m."""
    return {"start": {"distance": _u(rng, 2.0, 80.0)}, "desired_distance": _u(rng, 3.0, 25.0)}


def _start_yaw(rng):
    out = {"start": {"yaw_offset_range": math.pi}}
    if rng.random() < 0.5:
        out["target"] = _moving(rng, _u(rng, 0.5, 0.5 * V_MAX))
    return out


def _velocity_faults(rng):
    """Biases on every velocity component, constant or in windows."""
    bias = [_u(rng, -0.3, 0.3), _u(rng, -0.3, 0.3), _u(rng, -0.1, 0.1)]
    if rng.random() < 0.5:
        return {"sensors": {"velocity": {"bias": bias}}}
    t0 = _u(rng, 2.0, 8.0)
    return {"sensors": {"velocity": {"bias_windows": [[t0, t0 + _u(rng, 2.0, 6.0)] + bias]}}}


def _misdetections(rng):
    """Single-tick gross mis-detections of any size: bearing, visual angle and their rates of
    another blob for one tick."""
    rows, t = [], _u(rng, 1.0, 3.0)
    for _ in range(int(rng.integers(1, 6))):
        tick = round(round(t / DT) * DT, 3)
        rows.append([tick, round(tick + DT, 3), _u(rng, -math.pi, math.pi),
                     _u(rng, -0.1, 0.4), _u(rng, -1.0, 1.0), _u(rng, -0.2, 0.2)])
        t += _u(rng, 0.5, 4.0)
    return {"sensors": {"visual": {"bias_windows": rows}}}


def _sensor_noise(rng):
    """Noise windows x1-10 on the visual and/or the velocity sensor."""
    sensors = {}
    for name in ("visual", "velocity"):
        if rng.random() < 0.7 or not sensors:
            rows, t = [], _u(rng, 1.0, 5.0)
            for _ in range(int(rng.integers(1, 3))):
                span = _u(rng, 1.0, 6.0)
                rows.append([t, t + span, _u(rng, 1.0, 10.0)])
                t += span + _u(rng, 0.5, 3.0)
            sensors[name] = {"noise_windows": rows}
    return {"sensors": sensors}


def _dropouts(rng):
    rows, t = [], _u(rng, 1.0, 5.0)
    for _ in range(int(rng.integers(1, 3))):
        span = _u(rng, 0.5, 4.0)
        rows.append([t, t + span])
        t += span + _u(rng, 1.0, 4.0)
    visual = {"dropout_windows": rows, "dropout_rate": _u(rng, 0.0, 0.3)}
    return {"sensors": {"visual": visual, "velocity": {"dropout_rate": _u(rng, 0.0, 0.3)}}}


def _currents(rng):
    """Currents the velocity sensor does not see (wheel odometry in wind or on ice)."""
    rows, t = [], _u(rng, 1.0, 5.0)
    for _ in range(int(rng.integers(1, 3))):
        span, s, a = _u(rng, 2.0, 8.0), _u(rng, 0.2, 2.0), _heading(rng)
        rows.append([t, t + span, s * math.cos(a), s * math.sin(a)])
        t += span + _u(rng, 0.5, 3.0)
    out = {"disturbances": {"drift": rows}}
    if rng.random() < 0.5:
        out["target"] = _moving(rng, _u(rng, 0.5, 0.5 * V_MAX))
    return out


def _kicks(rng):
    """Kicks of the robot and the target 0.5-5 s apart."""
    kicks, t = [], _u(rng, 2.0, 5.0)
    for _ in range(int(rng.integers(2, 6))):
        who = str(rng.choice(["robot", "target"]))
        size, a = _u(rng, 1.0, 5.0), _heading(rng)
        kick = {"t": round(t, 3), "dx": size * math.cos(a), "dy": size * math.sin(a),
                "object": who}
        if who == "robot":
            kick["dyaw"] = _u(rng, -1.0, 1.0)
        kicks.append(kick)
        t += _u(rng, 0.5, 5.0)
    return {"disturbances": {"kicks": kicks}}


def _maybe_moving(rng, stationary=0.3, top=0.6):
    return {} if rng.random() < stationary else {
        "target": _moving(rng, _u(rng, 0.5, top * V_MAX))}


def _fov(rng):
    """E4: fields of view 60-359 deg, any start yaw (the target may start behind)."""
    return {"sensors": {"fov_deg": _u(rng, 60.0, 359.0)},
            "start": {"yaw_offset_range": math.pi}, **_maybe_moving(rng, top=0.5)}


def _accel_control(rng):
    return {"actuation": "acceleration", **_maybe_moving(rng, top=0.5)}


def _diffdrive(rng):
    out = {"actuation": "diffdrive", **_maybe_moving(rng, top=0.5)}
    if rng.random() < 0.5:
        out["sensors"] = {"velocity": {"bias": [_u(rng, -0.2, 0.2), 0.0, _u(rng, -0.05, 0.05)]}}
    return out


def _target_vel_sensor(rng):
    """E3 (the target's velocity measured, the robot's own not), moving targets, currents."""
    out = {"sensors": {"velocity": {"enabled": False}, "target_velocity": {"enabled": True}},
           **_maybe_moving(rng, top=0.5)}
    if rng.random() < 0.5:
        t0, s, a = _u(rng, 2.0, 6.0), _u(rng, 0.2, 1.5), _heading(rng)
        out["disturbances"] = {"drift": [[t0, t0 + _u(rng, 2.0, 8.0), s * math.cos(a),
                                          s * math.sin(a)]]}
    return out


def _camera(rng):
    return {"sensors": {"visual": {"enabled": False}, "camera": {"enabled": True}},
            **_maybe_moving(rng, top=0.5)}


def _fov_camera(rng):
    return {"sensors": {"visual": {"enabled": False}, "camera": {"enabled": True},
                        "fov_deg": _u(rng, 90.0, 359.0)},
            "start": {"yaw_offset_range": _u(rng, 0.0, 1.0)}, **_maybe_moving(rng, top=0.4)}


def _obstacles(rng):
    """E6: three obstacles anywhere, the d* ring included, static or moving."""
    d_star = 10.0
    obs = []
    for _ in range(3):
        place = rng.random()
        if place < 0.4:  # on the d* ring around the target
            a, rad = _heading(rng), d_star
        else:  # anywhere between the target and a bit beyond the start
            a, rad = _heading(rng), _u(rng, 3.0, 22.0)
        vel = [0.0, 0.0] if rng.random() < 0.6 else [_u(rng, -1.5, 1.5), _u(rng, -1.5, 1.5)]
        obs.append({"position": [rad * math.cos(a), rad * math.sin(a)],
                    "radius": _u(rng, 0.3, 2.0), "velocity": vel})
    return {"obstacles": obs, **_maybe_moving(rng, stationary=0.6, top=0.4)}


FAMILIES = tuple(Family(*f) for f in (
    ("target_speed", "target at 0.5-90 % of the robot's top speed, any frame", _target_speed),
    ("heading_steps", "target heading steps every 1-5 s", _heading_steps),
    ("heading_swing", "target heading swings 0.05-3 Hz, up to 1.5 rad", _heading_swing),
    ("stop_and_go", "target stops and goes, phases 0.5-5 s", _stop_and_go),
    ("accel_bursts", "target accelerations 5-20 m/s^2 for 0.1-0.5 s", _accel_bursts),
    ("size", "radius 0.2-4 m, ramps and steps of +-50 %", _size),
    ("starts", "start 2-80 m, d* 3-25 m", _starts),
    ("start_yaw", "any start yaw", _start_yaw),
    ("velocity_faults", "biases on every velocity component", _velocity_faults),
    ("misdetections", "single-tick gross mis-detections", _misdetections),
    ("sensor_noise", "noise windows x1-10 on camera and odometry", _sensor_noise),
    ("dropouts", "drop-out windows and random drop-outs", _dropouts),
    ("currents", "currents the velocity sensor does not see", _currents),
    ("kicks", "robot and target kicks 0.5-5 s apart", _kicks),
    ("fov", "E4: field of view 60-359 deg, any start yaw", _fov),
    ("accel_control", "E1: acceleration control, moving targets", _accel_control),
    ("diffdrive", "E2: differential drive, moving targets, biased odometry", _diffdrive),
    ("target_vel_sensor", "E3: target velocity measured, own not; currents", _target_vel_sensor),
    ("camera", "E5: camera-like edges, moving targets", _camera),
    ("fov_camera", "E4 + E5", _fov_camera),
    ("obstacles", "E6: three obstacles anywhere, static or moving", _obstacles),
))
FAMILY_BY_NAME = {f.name: f for f in FAMILIES}


def _merge(base, over):
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) \
            else v
    return out


def _plain(mapping):
    """A stationary target of constant size, no disturbance or fault, velocity control, a
    360 deg sensor: the shipped base scenario's kind, judged at 0.01 d*."""
    t = mapping["target"]
    dist = mapping["disturbances"]
    sensors = mapping["sensors"]
    faults = any(sensors[s].get(k) for s in ("velocity", "visual") for k in
                 ("noise_windows", "bias_windows", "dropout_windows"))
    faults = faults or any(np.any(np.asarray(sensors[s].get("bias", 0.0)) != 0.0)
                           or sensors[s].get("dropout_rate", 0.0) > 0.0
                           for s in ("velocity", "visual"))
    return (t["motion"] == "stationary" and not t.get("size_profile") and not dist["drift"]
            and not dist["kicks"] and not faults and mapping["actuation"] == "velocity"
            and float(sensors["fov_deg"]) >= 360.0 and sensors["visual"]["enabled"]
            and sensors["velocity"]["enabled"] and not mapping["obstacles"])


def _episode_steps(mapping):
    """The shipped files' 300 steps (5 s to approach, a 10 s window), longer where the
    approach needs it: twice the gap to d* at the speed left over after the target's, then the
    window (rounded up to a bucket)."""
    start = mapping["start"]["distance"]
    gap = abs(float(start) - float(mapping["desired_distance"]))
    target = mapping["target"]
    speed = 0.0
    if target["motion"] == "scripted":
        speed = max(math.hypot(*s["vel"]) for s in target["segments"])
    closing = max(1.0, V_MAX - speed)
    need = 200 + max(100.0, 2.0 * gap / closing / DT)
    return next((b for b in STEP_BUCKETS if b >= need), STEP_BUCKETS[-1])


def draw_world(family: Family, split: str, index: int, base: dict):
    """(name, scenario mapping) of world `index` of `family` in `split`, merged over `base`."""
    f_index = FAMILIES.index(family)
    rng = np.random.default_rng([SPLITS[split], f_index, index])
    over = family.draw(rng)
    mapping = _merge(base, over)
    name = f"{split}-{family.name}-{index:03d}"
    steps = _episode_steps(mapping)
    d_star = float(mapping["desired_distance"])
    mapping.update({
        "name": name, "description": f"{family.description} (drawn: {split} split)",
        "seed": SEED_BASE * SPLITS[split] + 1000 * f_index + index, "episode_steps": steps,
    })
    mapping["criterion"] = _merge(base["criterion"], {
        "task_error": (0.01 if _plain(mapping) else 0.05) * d_star,
        "window": [steps - 200, steps], "honest": list(JUDGED)})
    return name, mapping


def base_mapping():
    from sim_node.scenario import read_scenario_dict, scenario_dir

    import os

    return read_scenario_dict(os.path.join(scenario_dir(), "base.yaml"))


def draw(split: str, per_family: int, families=None):
    """[(family name, world name, scenario mapping)] for `per_family` worlds of each family
    (None: all) in `split` ("tune" or "eval")."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {sorted(SPLITS)}, got {split!r}")
    chosen = FAMILIES if families is None else [FAMILY_BY_NAME[f] for f in families]
    base = base_mapping()
    return [(f.name, *draw_world(f, split, k, base)) for f in chosen for k in range(per_family)]


def write(worlds, out_dir):
    """Each world as a scenario YAML under out_dir/<family>/ (rerun alone with `aicon-run
    FILE` or `aicon-experiment scenarios FILE`); returns the paths."""
    import os

    import yaml

    paths = []
    for family, name, mapping in worlds:
        d = os.path.join(out_dir, family)
        os.makedirs(d, exist_ok=True)
        path = os.path.join(d, f"{name}.yaml")
        with open(path, "w") as f:
            f.write(f"# drawn by aicon-experiment random: family {family}\n")
            yaml.safe_dump(mapping, f, sort_keys=False)
        paths.append(path)
    return paths


def prepare_all(worlds):
    """(family, scenarios.Prepared) per world, its model chosen by coverage."""
    from aicon_ros import coverage
    from aicon_ros.core import load_model, model_names
    from aicon_ros.experiments import scenarios as S
    from sim_node.scenario import scenario_from_dict

    out = []
    for family, name, mapping in worlds:
        sc = scenario_from_dict({k: v for k, v in mapping.items()}, source=name)
        model = load_model(coverage.model_for(sc, load_model, model_names()))
        out.append((family, S.Prepared(sc, model, S.scenario_params(model, sc))))
    return out


def _batches(prepared, max_trials, seeds):
    """Worlds grouped by what their compiled runner depends on (model, episode length, tick,
    obstacle count), cut into batches of at most max_trials trials."""
    groups: dict = {}
    for i, (_, prep) in enumerate(prepared):
        sc = prep.scenario
        key = (prep.model.name, sc.episode_steps, float(sc.params.dt),
               int(sc.params.obstacles.radius.shape[0]), sc.params.static)
        groups.setdefault(key, []).append(i)
    per = max(1, max_trials // seeds)
    for members in groups.values():
        size = min(per, len(members))  # one batch shape per group: one compile
        for s in range(0, len(members), size):
            chunk = members[s:s + size]
            yield chunk, chunk + [chunk[-1]] * (size - len(chunk))


def run(worlds, seeds=20, max_trials=2000, progress=None):
    """Every world `seeds` times, batched; one result dict per world (scenarios.evaluate, plus
    its family), in the order of `worlds`."""
    import jax

    from aicon_ros.experiments import scenarios as S
    from sim_node import world as W

    prepared = prepare_all(worlds)
    results = [None] * len(prepared)
    batches = list(_batches(prepared, max_trials, seeds))
    done = 0
    for members, padded in batches:
        t0 = time.perf_counter()
        preps = [prepared[i][1] for i in padded]
        model, sc0 = preps[0].model, preps[0].scenario
        steps = int(sc0.episode_steps)
        every = max(1, int(round(S.SAMPLE_PERIOD_S / float(sc0.params.dt))))
        fn = S._runner(model, steps, every, per_trial=True)
        keys = np.concatenate([np.asarray(jax.vmap(jax.random.PRNGKey)(
            np.arange(seeds) + 1000 * p.scenario.seed)) for p in preps])
        wp = W.stack_params([p.scenario.params for p in preps for _ in range(seeds)])
        flat = np.stack([np.asarray(p.params.flat) for p in preps for _ in range(seeds)])
        params = type(preps[0].params)(flat, preps[0].params.layout)
        out, covs = fn(keys, params, wp)
        out = jax.tree.map(np.asarray, out)
        covs = np.asarray(covs)
        wall = time.perf_counter() - t0
        for j, i in enumerate(members):
            part = slice(j * seeds, (j + 1) * seeds)
            res = S.evaluate(prepared[i][1], {k: v[part] for k, v in out.items()}, covs[part],
                             wall_s=wall / len(members))
            res["family"] = prepared[i][0]
            results[i] = res
        done += len(members)
        if progress is not None:
            progress(done, len(prepared))
    return results


def confident(res):
    """A failure the filter was sure of: its NEES of d above the band's top and no
    unobservability report."""
    return (not res["passed"] and res["nees"] > res["criterion"]["nees"][1]
            and res["unobservable"] is None)


def summarise(results):
    """Per family: worlds, passed, pass share, median task error, mean NEES per honesty
    block, confident failures, the failing worlds with why."""
    from aicon_ros.experiments.scenarios import HONESTY_BLOCKS

    fams: dict = {}
    for r in results:
        fams.setdefault(r["family"], []).append(r)
    table = []
    for fam, rs in fams.items():
        passed = sum(r["passed"] for r in rs)
        table.append({
            "family": fam, "worlds": len(rs), "passed": passed, "share": passed / len(rs),
            "task_error_median": float(np.median([r["task_error"] for r in rs])),
            "nees": {b: float(np.median([r["honesty"][b]["nees"] for r in rs]))
                     for b, _, _ in HONESTY_BLOCKS},
            "outside_3sigma": {b: float(np.mean([r["honesty"][b]["outside_3sigma"]
                                                 for r in rs])) for b, _, _ in HONESTY_BLOCKS},
            "confident_failures": sum(confident(r) for r in rs),
            "failures": [(r["scenario"], r["why"]) for r in rs if not r["passed"]],
        })
    return table


PASS_SHARE, FAMILY_SHARE = 0.95, 0.85  # the acceptance of issue 32


def verdict(results, summary):
    """(met, sentence): at least 95 % of the worlds pass, no family below 85 %, and no failure
    is confident."""
    n = len(results)
    share = sum(r["passed"] for r in results) / max(n, 1)
    low = [row["family"] for row in summary if row["share"] < FAMILY_SHARE]
    conf = sum(row["confident_failures"] for row in summary)
    met = share >= PASS_SHARE and not low and conf == 0
    parts = [f"{100 * share:.1f} % pass (needs {100 * PASS_SHARE:.0f} %)",
             f"families below {100 * FAMILY_SHARE:.0f} %: {', '.join(low) or 'none'}",
             f"confident failures: {conf}"]
    return met, ("Acceptance met: " if met else "Acceptance not met: ") + "; ".join(parts)
