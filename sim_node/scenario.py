"""Scenario files (YAML) → :class:`sim_node.world.WorldParams`, with strict validation.

    sc = load_scenario("config/scenarios/e4_fov.yaml")     # or scenario_from_dict({...})
    state = init_world(jax.random.PRNGKey(sc.seed), sc.params)

A scenario describes a world completely; every key, unit and default is documented in
``config/scenarios/base.yaml`` (an empty file gives exactly those defaults). ``extends: other.yaml``
(or a list) loads other files first (paths relative to this one) and deep-merges this file over
them: mappings merge key by key, everything else (lists included) replaces.

Errors name the file and the key path, e.g. ``e1.yaml: robot.sped_limit: unknown key (known:
...)`` or ``sensors.visual.dropout_rate: must be in [0, 1], got 1.5``; they are raised as
:class:`ScenarioError` (a ValueError) before anything runs.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import jax.numpy as jnp
import yaml

from aicon_ros.config import config_dirs, find_config
from sim_node import world as W

SENSOR_COMPONENTS = {"velocity": 3, "visual": 4, "camera": 4, "target_velocity": 2}
FRAMES = {"world": W.FRAME_WORLD, "line_of_sight": W.FRAME_LINE_OF_SIGHT,
          "robot_heading": W.FRAME_ROBOT_HEADING}
KICK_OBJECTS = {"robot": W.KICK_ROBOT, "target": W.KICK_TARGET}
TARGET_MOTIONS = ("stationary", "constant", "scripted")


class ScenarioError(ValueError):
    pass


@dataclass(frozen=True)
class Scenario:
    name: str
    params: W.WorldParams
    seed: int = 0
    episode_steps: int = 300
    desired_distance: float = 10.0
    config: dict = field(default_factory=dict)  # merged, validated scenario mapping
    criterion: dict = field(default_factory=dict)  # success criterion, defaults filled


# ----------------------------------------------------------------------------- value checks


class _Ctx:
    def __init__(self, source):
        self.source = source

    def fail(self, path, msg):
        raise ScenarioError(f"{self.source}: {path}: {msg}")


def _number(ctx, path, v, lo=-math.inf, hi=math.inf, lo_open=False, allow_inf=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        ctx.fail(path, f"must be a number, got {v!r}")
    v = float(v)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        ctx.fail(path, f"must be finite, got {v}")
    if v < lo or v > hi or (lo_open and v == lo):
        left = "(" if lo_open else "["
        ctx.fail(path, f"must be in {left}{lo:g}, {hi:g}], got {v:g}")
    return v


def _int(ctx, path, v, lo=0, hi=2**63 - 1):
    if isinstance(v, bool) or not isinstance(v, int):
        ctx.fail(path, f"must be an integer, got {v!r}")
    if v < lo or v > hi:
        ctx.fail(path, f"must be in [{lo}, {hi}], got {v}")
    return v


def _bool(ctx, path, v):
    if not isinstance(v, bool):
        ctx.fail(path, f"must be true or false, got {v!r}")
    return v


def _choice(ctx, path, v, choices):
    if v not in choices:
        ctx.fail(path, f"must be one of {list(choices)}, got {v!r}")
    return v


def _vector(ctx, path, v, n, lo=-math.inf, hi=math.inf, scalar_ok=True):
    """A list of n numbers (or one number broadcast to n when scalar_ok)."""
    if scalar_ok and not isinstance(v, (list, tuple)):
        return [_number(ctx, path, v, lo, hi)] * n
    if not isinstance(v, (list, tuple)) or len(v) != n:
        ctx.fail(path, f"must be a list of {n} numbers" + (" or one number" if scalar_ok else "")
                 + f", got {v!r}")
    return [_number(ctx, f"{path}[{i}]", x, lo, hi) for i, x in enumerate(v)]


def _rows(ctx, path, v, width, check_row=None):
    if v is None:
        return []
    if not isinstance(v, (list, tuple)):
        ctx.fail(path, f"must be a list of rows of {width} numbers, got {v!r}")
    rows = []
    for i, row in enumerate(v):
        r = _vector(ctx, f"{path}[{i}]", row, width, scalar_ok=False)
        if check_row is not None:
            check_row(f"{path}[{i}]", r)
        rows.append(r)
    return rows


def _window_order(ctx):
    def check(path, r):
        if r[0] < 0 or r[1] < r[0]:
            ctx.fail(path, f"needs 0 <= t0 <= t1, got t0={r[0]:g}, t1={r[1]:g}")
    return check


def _mapping(ctx, path, v, known):
    if v is None:
        return {}
    if not isinstance(v, dict):
        ctx.fail(path or "<top>", f"must be a mapping, got {type(v).__name__}")
    for k in v:
        if k not in known:
            ctx.fail(f"{path}.{k}" if path else str(k),
                     f"unknown key (known: {', '.join(sorted(known))})")
    return v


# ----------------------------------------------------------------------------- sections


_SENSOR_KEYS = {"enabled", "abs_std", "rel_std", "bias", "dropout_rate", "dropout_windows",
                "rate_hz", "noise_windows", "bias_windows"}


def _sensor(ctx, path, cfg, base: W.SensorParams, n):
    cfg = _mapping(ctx, path, cfg, _SENSOR_KEYS)
    sp = base
    if "enabled" in cfg:
        sp = sp._replace(enabled=jnp.asarray(_bool(ctx, f"{path}.enabled", cfg["enabled"])))
    for key in ("abs_std", "rel_std"):
        if key in cfg:
            sp = sp._replace(**{key: W._f(_vector(ctx, f"{path}.{key}", cfg[key], n, lo=0.0))})
    if "bias" in cfg:
        sp = sp._replace(bias=W._f(_vector(ctx, f"{path}.bias", cfg["bias"], n)))
    if "dropout_rate" in cfg:
        sp = sp._replace(dropout_rate=W._f(_number(ctx, f"{path}.dropout_rate",
                                                   cfg["dropout_rate"], 0.0, 1.0)))
    if "rate_hz" in cfg:
        sp = sp._replace(rate=W._f(_number(ctx, f"{path}.rate_hz", cfg["rate_hz"], 0.0)))
    order = _window_order(ctx)
    if "dropout_windows" in cfg:
        rows = _rows(ctx, f"{path}.dropout_windows", cfg["dropout_windows"], 2, order)
        sp = sp._replace(dropout_windows=W._windows(rows, 2))
    if "noise_windows" in cfg:
        def check(p, r):
            order(p, r)
            if r[2] < 0:
                ctx.fail(p, f"scale must be >= 0, got {r[2]:g}")
        rows = _rows(ctx, f"{path}.noise_windows", cfg["noise_windows"], 3, check)
        sp = sp._replace(noise_windows=W._windows(rows, 3))
    if "bias_windows" in cfg:
        rows = _rows(ctx, f"{path}.bias_windows", cfg["bias_windows"], 2 + n, order)
        sp = sp._replace(bias_windows=W._windows(rows, 2 + n))
    return sp


def _robot(ctx, cfg, rp: W.RobotParams):
    cfg = _mapping(ctx, "robot", cfg, {"speed_limit", "yaw_rate_limit", "accel_limit",
                                       "yaw_accel_limit", "wheel_separation", "wheel_speed_limit",
                                       "radius", "actuation_noise", "actuation_lag"})
    for key in ("speed_limit", "yaw_rate_limit", "accel_limit", "yaw_accel_limit",
                "wheel_separation", "wheel_speed_limit"):
        if key in cfg:
            rp = rp._replace(**{key: W._f(_number(ctx, f"robot.{key}", cfg[key], 0.0,
                                                  lo_open=True))})
    if "radius" in cfg:
        rp = rp._replace(radius=W._f(_number(ctx, "robot.radius", cfg["radius"], 0.0)))
    if "actuation_lag" in cfg:
        v = _vector(ctx, "robot.actuation_lag", cfg["actuation_lag"], 3, lo=0.0)
        rp = rp._replace(actuation_lag=W._f(v))
    if "actuation_noise" in cfg:
        an = _mapping(ctx, "robot.actuation_noise", cfg["actuation_noise"], {"abs_std", "rel_std"})
        for key in ("abs_std", "rel_std"):
            if key in an:
                v = _vector(ctx, f"robot.actuation_noise.{key}", an[key], 3, lo=0.0)
                rp = rp._replace(**{f"act_{key}": W._f(v)})
    return rp


def _start(ctx, cfg, sp: W.StartParams):
    cfg = _mapping(ctx, "start", cfg, {"distance", "bearing", "yaw_offset", "yaw_offset_range",
                                       "velocity"})
    if "distance" in cfg:
        d = cfg["distance"]
        if isinstance(d, (list, tuple)):
            lo, hi = _vector(ctx, "start.distance", d, 2, lo=0.0, scalar_ok=False)
            if lo <= 0.0 or hi < lo:
                ctx.fail("start.distance", f"range needs 0 < min <= max, got {list(d)}")
        else:
            lo = hi = _number(ctx, "start.distance", d, 0.0, lo_open=True)
        sp = sp._replace(distance=W._f(lo), distance_max=W._f(hi))
    if "bearing" in cfg:
        b = cfg["bearing"]
        sp = sp._replace(bearing=W._f(math.nan if b == "random"
                                      else _number(ctx, "start.bearing", b)))
    if "yaw_offset" in cfg:
        sp = sp._replace(yaw_offset=W._f(_number(ctx, "start.yaw_offset", cfg["yaw_offset"])))
    if "yaw_offset_range" in cfg:
        sp = sp._replace(yaw_offset_range=W._f(_number(ctx, "start.yaw_offset_range",
                                                       cfg["yaw_offset_range"], 0.0, math.pi)))
    if "velocity" in cfg:
        sp = sp._replace(velocity=W._f(_vector(ctx, "start.velocity", cfg["velocity"], 3,
                                               scalar_ok=False)))
    return sp


def _target(ctx, cfg, tp: W.TargetParams):
    cfg = _mapping(ctx, "target", cfg, {"position", "radius", "size_profile", "motion", "speed",
                                        "heading", "segments", "random_heading",
                                        "heading_oscillation"})
    if "position" in cfg:
        tp = tp._replace(position=W._f(_vector(ctx, "target.position", cfg["position"], 2,
                                               scalar_ok=False)))
    radius = _number(ctx, "target.radius", cfg.get("radius", 1.0), 0.0, lo_open=True)
    profile = cfg.get("size_profile") or []
    if profile:
        def check(p, r):
            if r[1] <= 0:
                ctx.fail(p, f"radius must be > 0, got {r[1]:g}")
        rows = _rows(ctx, "target.size_profile", profile, 2, check)
        times = [r[0] for r in rows]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)) or times[0] < 0:
            ctx.fail("target.size_profile", f"times must start >= 0 and increase, got {times}")
        st, sv = W._pad_profile(times, [r[1] for r in rows])
    else:
        st, sv = W._pad_profile([0.0], [radius])
    tp = tp._replace(size_times=st, size_values=sv)

    motion = _choice(ctx, "target.motion", cfg.get("motion", "stationary"), TARGET_MOTIONS)
    only = {"constant": ("speed", "heading"), "scripted": ("segments", "random_heading")}
    for m, keys in only.items():
        for k in keys:
            if k in cfg and motion != m:
                ctx.fail(f"target.{k}", f"only used with motion: {m} (motion is {motion})")
    seg_times, seg_vel, seg_frame, random_heading = [0.0], [[0.0, 0.0]], [W.FRAME_WORLD], False
    if motion == "constant":
        speed = _number(ctx, "target.speed", cfg.get("speed", 4.0), 0.0)
        heading = cfg.get("heading", "random")
        if heading == "random":
            seg_vel, random_heading = [[speed, 0.0]], True
        else:
            h = _number(ctx, "target.heading", heading)
            seg_vel = [[speed * math.cos(h), speed * math.sin(h)]]
    elif motion == "scripted":
        segs = cfg.get("segments")
        if not isinstance(segs, list) or not segs:
            ctx.fail("target.segments", "motion: scripted needs a non-empty list of segments")
        seg_times, seg_vel, seg_frame = [], [], []
        for i, seg in enumerate(segs):
            p = f"target.segments[{i}]"
            seg = _mapping(ctx, p, seg, {"t", "vel", "frame"})
            if "t" not in seg or "vel" not in seg:
                ctx.fail(p, "needs t (start time, s) and vel ([vx, vy], m/s)")
            seg_times.append(_number(ctx, f"{p}.t", seg["t"], 0.0))
            seg_vel.append(_vector(ctx, f"{p}.vel", seg["vel"], 2, scalar_ok=False))
            seg_frame.append(FRAMES[_choice(ctx, f"{p}.frame", seg.get("frame", "world"),
                                            FRAMES)])
        if any(b <= a for a, b in zip(seg_times, seg_times[1:], strict=False)):
            ctx.fail("target.segments", f"start times must increase, got {seg_times}")
        random_heading = _bool(ctx, "target.random_heading", cfg.get("random_heading", False))
    # Pad segments so that a few more never retrace; padded starts are never reached.
    n_pad = max(W.PAD_ROWS, len(seg_times)) - len(seg_times)
    tp = tp._replace(
        seg_times=W._f(seg_times + [math.inf] * n_pad),
        seg_vel=W._f(seg_vel + [[0.0, 0.0]] * n_pad),
        seg_frame=jnp.asarray(seg_frame + [W.FRAME_WORLD] * n_pad, dtype=jnp.int32),
        random_heading=jnp.asarray(random_heading),
    )
    if "heading_oscillation" in cfg:
        osc = _mapping(ctx, "target.heading_oscillation", cfg["heading_oscillation"],
                       {"amplitude", "frequency", "phase"})
        p = "target.heading_oscillation"
        tp = tp._replace(
            osc_amplitude=W._f(_number(ctx, f"{p}.amplitude", osc.get("amplitude", 0.0))),
            osc_frequency=W._f(_number(ctx, f"{p}.frequency", osc.get("frequency", 0.0), 0.0)),
            osc_phase=W._f(_number(ctx, f"{p}.phase", osc.get("phase", 0.0))),
        )
    return tp


def _obstacles(ctx, cfg):
    if cfg is None:
        cfg = []
    if not isinstance(cfg, list):
        ctx.fail("obstacles", f"must be a list, got {type(cfg).__name__}")
    pos, rad, vel, start_frame = [], [], [], []
    for i, ob in enumerate(cfg):
        p = f"obstacles[{i}]"
        ob = _mapping(ctx, p, ob, {"position", "radius", "velocity", "frame"})
        if "position" not in ob:
            ctx.fail(p, "needs position: [x, y]")
        pos.append(_vector(ctx, f"{p}.position", ob["position"], 2, scalar_ok=False))
        rad.append(_number(ctx, f"{p}.radius", ob.get("radius", 1.0), 0.0, lo_open=True))
        vel.append(_vector(ctx, f"{p}.velocity", ob.get("velocity", [0.0, 0.0]), 2,
                           scalar_ok=False))
        start_frame.append(_choice(ctx, f"{p}.frame", ob.get("frame", "start"),
                                   ("world", "start")) == "start")
    n = len(pos)
    return W.ObstacleParams(
        position=W._f(pos).reshape(n, 2), radius=W._f(rad).reshape(n),
        velocity=W._f(vel).reshape(n, 2), start_frame=jnp.asarray(start_frame, dtype=bool)
        .reshape(n))


def _disturbances(ctx, cfg, dp: W.DisturbanceParams):
    cfg = _mapping(ctx, "disturbances", cfg, {"drift", "drift_seen_by_velocity_sensor", "kicks"})
    if "drift" in cfg:
        rows = _rows(ctx, "disturbances.drift", cfg["drift"], 4, _window_order(ctx))
        dp = dp._replace(drift_windows=W._windows(rows, 4))
    if "drift_seen_by_velocity_sensor" in cfg:
        dp = dp._replace(drift_seen_by_vel_sensor=jnp.asarray(
            _bool(ctx, "disturbances.drift_seen_by_velocity_sensor",
                  cfg["drift_seen_by_velocity_sensor"])))
    if "kicks" in cfg:
        kicks = cfg["kicks"] or []
        if not isinstance(kicks, list):
            ctx.fail("disturbances.kicks", "must be a list of {t, dx, dy, dyaw, object}")
        rows = []
        for i, k in enumerate(kicks):
            p = f"disturbances.kicks[{i}]"
            k = _mapping(ctx, p, k, {"t", "dx", "dy", "dyaw", "object"})
            if "t" not in k:
                ctx.fail(p, "needs t (s)")
            who = _choice(ctx, f"{p}.object", k.get("object", "robot"), KICK_OBJECTS)
            rows.append([_number(ctx, f"{p}.t", k["t"], 0.0, lo_open=True),
                         _number(ctx, f"{p}.dx", k.get("dx", 0.0)),
                         _number(ctx, f"{p}.dy", k.get("dy", 0.0)),
                         _number(ctx, f"{p}.dyaw", k.get("dyaw", 0.0)), KICK_OBJECTS[who]])
        dp = dp._replace(kicks=W._windows(rows, 5))
    return dp


_TOP_KEYS = {"name", "description", "extends", "seed", "dt", "actuation", "episode_steps",
             "desired_distance", "robot", "start", "target", "obstacles", "sensors",
             "disturbances", "criterion"}
_CRITERION_KEYS = {"expect", "task_error", "window", "worst_seed", "collisions", "nees",
                   "outside_3sigma", "honest", "unobservable"}
# The estimated quantities whose honesty a criterion may judge (aicon_ros.experiments.scenarios)
HONEST_STATES = ("d", "theta", "target_vel", "radius", "robot_vel")


def _criterion(ctx, cfg, episode_steps):
    """The scenario's success criterion, defaults filled (config/scenarios/base.yaml explains
    each key). Read by the tests and `aicon-experiment scenarios` alike."""
    cfg = _mapping(ctx, "criterion", cfg, _CRITERION_KEYS)
    expect = _choice(ctx, "criterion.expect", cfg.get("expect", "pass"), ("pass", "fail"))
    window = _vector(ctx, "criterion.window", cfg.get("window", [100, episode_steps]), 2,
                     lo=0.0, hi=float(episode_steps), scalar_ok=False)
    if window[1] <= window[0]:
        ctx.fail("criterion.window", f"needs start < end, got {window}")
    nees = _vector(ctx, "criterion.nees", cfg.get("nees", [0.3, 3.0]), 2, lo=0.0,
                   scalar_ok=False)
    if nees[1] < nees[0]:
        ctx.fail("criterion.nees", f"needs low <= high, got {nees}")
    return {
        "expect": expect,
        "task_error": _number(ctx, "criterion.task_error", cfg.get("task_error", 0.5), 0.0,
                              lo_open=True),
        "window": [int(window[0]), int(window[1])],
        "worst_seed": (None if cfg.get("worst_seed") is None else
                       _number(ctx, "criterion.worst_seed", cfg["worst_seed"], 0.0,
                               lo_open=True)),
        "collisions": _int(ctx, "criterion.collisions", cfg.get("collisions", 0), 0),
        "nees": nees,
        "outside_3sigma": _number(ctx, "criterion.outside_3sigma",
                                  cfg.get("outside_3sigma", 0.05), 0.0, 1.0),
        "honest": _honest(ctx, cfg.get("honest", ["d"])),
        "unobservable": _bool(ctx, "criterion.unobservable", cfg.get("unobservable", False)),
    }


def _honest(ctx, v):
    if not isinstance(v, list) or any(x not in HONEST_STATES for x in v):
        ctx.fail("criterion.honest", f"must be a list of {list(HONEST_STATES)}, got {v!r}")
    return list(v)
_SENSORS = {"fov_deg", "velocity", "visual", "camera", "target_velocity"}


def scenario_from_dict(cfg: dict, source: str = "<scenario>") -> Scenario:
    """Validate a scenario mapping (``extends`` already resolved) and build its parameters."""
    ctx = _Ctx(source)
    cfg = _mapping(ctx, "", cfg if cfg is not None else {}, _TOP_KEYS)
    if "extends" in cfg:
        ctx.fail("extends", "only allowed in files (use load_scenario)")
    actuation = _choice(ctx, "actuation", cfg.get("actuation", "velocity"), W.ACTUATIONS)
    obstacles = _obstacles(ctx, cfg.get("obstacles"))
    p = W.default_params(actuation, obstacles.radius.shape[0])._replace(obstacles=obstacles)
    if "dt" in cfg:
        p = p._replace(dt=W._f(_number(ctx, "dt", cfg["dt"], 0.0, 10.0, lo_open=True)))
    p = p._replace(robot=_robot(ctx, cfg.get("robot"), p.robot),
                   start=_start(ctx, cfg.get("start"), p.start),
                   target=_target(ctx, cfg.get("target"), p.target),
                   disturbances=_disturbances(ctx, cfg.get("disturbances"), p.disturbances))
    sensors = _mapping(ctx, "sensors", cfg.get("sensors"), _SENSORS)
    if "fov_deg" in sensors:
        fov = _number(ctx, "sensors.fov_deg", sensors["fov_deg"], 0.0, 360.0, lo_open=True)
        p = p._replace(fov=W._f(math.radians(fov)))
    fields = {"velocity": "vel_sensor", "visual": "visual_sensor", "camera": "camera_sensor",
              "target_velocity": "target_vel_sensor"}
    for key, fname in fields.items():
        if key in sensors:
            sp = _sensor(ctx, f"sensors.{key}", sensors[key], getattr(p, fname),
                         SENSOR_COMPONENTS[key])
            p = p._replace(**{fname: sp})
    if float(p.start.distance) <= float(p.target.size_values.max()) + float(p.robot.radius):
        ctx.fail("start.distance", "robot would start inside the target")
    episode_steps = _int(ctx, "episode_steps", cfg.get("episode_steps", 300), 1)
    return Scenario(
        name=str(cfg.get("name", os.path.splitext(os.path.basename(source))[0])),
        params=p,
        seed=_int(ctx, "seed", cfg.get("seed", 0), 0, 2**32 - 1),
        episode_steps=episode_steps,
        criterion=_criterion(ctx, cfg.get("criterion"), episode_steps),
        desired_distance=_number(ctx, "desired_distance", cfg.get("desired_distance", 10.0), 0.0,
                                 lo_open=True),
        config=cfg,
    )


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _read_own(path: str) -> tuple[dict, list[str]]:
    """A file's own mapping and its ``extends`` list (absolute paths)."""
    name = os.path.basename(path)
    try:
        with open(path) as f:
            cfg = yaml.safe_load(f)
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario {path}: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{name}: not valid YAML: {exc}") from exc
    if cfg is None:
        cfg = {}
    if not isinstance(cfg, dict):
        raise ScenarioError(f"{name}: must be a mapping at the top level")
    parents = cfg.pop("extends", [])
    if isinstance(parents, str):
        parents = [parents]
    if not isinstance(parents, list) or not all(isinstance(x, str) for x in parents):
        raise ScenarioError(f"{name}: extends: must be a file name or a list of file names")
    return cfg, [os.path.abspath(os.path.join(os.path.dirname(path), x)) for x in parents]


def _linearize(path: str, stack: tuple, order: list, own: dict) -> None:
    """Depth-first, parents before children, each file once (so that a shared ancestor such as
    base.yaml, which lists every default, is applied first and never re-applied over a sibling)."""
    if path in stack:
        chain = " -> ".join(os.path.basename(x) for x in stack + (path,))
        raise ScenarioError(f"{os.path.basename(path)}: extends: cycle {chain}")
    if path in own:
        return
    cfg, parents = _read_own(path)
    for parent in parents:
        _linearize(parent, stack + (path,), order, own)
    own[path] = cfg
    order.append(path)


def read_scenario_dict(path: str) -> dict:
    """The scenario mapping of ``path`` with ``extends`` resolved (not yet validated)."""
    path = os.path.abspath(path)
    order: list[str] = []
    own: dict[str, dict] = {}
    _linearize(path, (), order, own)
    merged: dict[str, Any] = {}
    for p in order:
        cfg = dict(own[p])
        if p != path:
            cfg.pop("name", None)  # a parent's name never names the child
        merged = _merge(merged, cfg)
    return merged


def load_scenario(path: str, overrides: dict | None = None) -> Scenario:
    """Load, merge (``extends``, then ``overrides``) and validate a scenario file."""
    cfg = read_scenario_dict(path)
    if overrides:
        cfg = _merge(cfg, overrides)
    cfg.setdefault("name", os.path.splitext(os.path.basename(path))[0])
    return scenario_from_dict(cfg, source=os.path.basename(path))


def scenario_dir() -> str:
    """The first directory searched for scenarios (:func:`aicon_ros.config.config_dirs`)."""
    return str(config_dirs("scenarios")[0])


def resolve_scenario_path(name_or_path: str) -> str:
    """The scenario file of a name or path (:func:`aicon_ros.config.find_config`)."""
    try:
        return str(find_config("scenarios", name_or_path))
    except FileNotFoundError as exc:
        raise ScenarioError(str(exc)) from None
