"""Which model covers which scenario: a guard against running a world with a model that cannot
see part of it (no ROS, no JAX compile).

A scenario's *features* come from its world parameters, a model's from its structure:

- actuation (velocity, acceleration, diffdrive): the scenario's `actuation:`; the model's
  action labels ([vx, vy, wz], [ax, ay, alpha], [v_left, v_right]);
- `velocity`, `visual`, `camera` (E5), `target_velocity` (E3) sensors: enabled in the
  scenario; the model reads `vel`, `target/theta` (phi, rates), `target/edges`, `target/vel`;
- `fov` (E4): sensors.fov_deg < 360; an interconnection weighted by a visibility estimate;
- `obstacles` (E6): the number of obstacles; the number of `obstacle{i}` estimators.

A model covers a scenario when the actuation and the obstacle count are equal and every
sensor and FOV feature agrees both ways: a sensor the model does not read would be ignored
(e4_e5 run with base never sees its target), a sensor channel the model needs but the world
never sends leaves part of the network without data (the model was built for another world).
"""

from __future__ import annotations

import math

ACTUATION_LABELS = {
    ("vx", "vy", "wz"): "velocity",
    ("ax", "ay", "alpha"): "acceleration",
    ("v_left", "v_right"): "diffdrive",
}
SENSORS = ("velocity", "visual", "camera", "target_velocity")
_SENSOR_CHANNELS = {
    "velocity": ("vel",),
    "visual": ("target/theta", "target/phi", "target/theta_dot", "target/phi_dot"),
    "camera": ("target/edges", "target/edges_dot"),
    "target_velocity": ("target/vel",),
}


def half_fov(scenario) -> float:
    """Half the opening angle [rad] of the scenario's visual and camera sensors
    (``sensors.fov_deg``; π when unrestricted): what a model's ``half_fov`` is set to and what
    the trajectory panel draws."""
    return 0.5 * float(scenario.params.fov)


def fov_restricted(scenario) -> bool:
    return half_fov(scenario) < math.pi - 1e-9


class ModelMismatch(ValueError):
    """The model does not cover the scenario (message names the missing features)."""


def scenario_features(scenario) -> dict:
    """Features of a loaded :class:`sim_node.scenario.Scenario`."""
    p = scenario.params
    sensors = {
        "velocity": p.vel_sensor, "visual": p.visual_sensor, "camera": p.camera_sensor,
        "target_velocity": p.target_vel_sensor,
    }
    return {
        "actuation": p.static.actuation,
        "sensors": frozenset(k for k, sp in sensors.items() if bool(sp.enabled)),
        "fov": fov_restricted(scenario),
        "obstacles": int(p.obstacles.radius.shape[0]),
    }


def model_features(model) -> dict:
    """Features of a :class:`aicon_ros.core.CompiledModel` (or anything with its spec)."""
    spec = model.spec
    used = {ch for ic in spec.interconnections for ch in ic.channels}
    return {
        "actuation": ACTUATION_LABELS.get(tuple(spec.action_labels), "custom"),
        "sensors": frozenset(k for k, chans in _SENSOR_CHANNELS.items()
                             if any(ch in used for ch in chans)),
        "fov": any(ic.weight is not None for ic in spec.interconnections),
        "obstacles": sum(1 for e in spec.estimators if e.name.startswith("obstacle")),
    }


def mismatches(model, scenario) -> list[str]:
    """What the model lacks for the scenario (and what it needs that the scenario lacks);
    empty when it covers it."""
    m, s = model_features(model), scenario_features(scenario)
    out = []
    if m["actuation"] != s["actuation"]:
        out.append(f"actuation: scenario {s['actuation']}, model {m['actuation']}")
    for sensor in SENSORS:
        if sensor in s["sensors"] and sensor not in m["sensors"]:
            out.append(f"{sensor} sensor: the scenario has it, the model does not read it")
        if sensor in m["sensors"] and sensor not in s["sensors"]:
            out.append(f"{sensor} sensor: the model needs it, the scenario has none")
    if s["fov"] and not m["fov"]:
        out.append("restricted field of view: the model has no visibility estimate (E4)")
    if m["fov"] and not s["fov"]:
        out.append("visibility estimate: the model expects a restricted field of view")
    if m["obstacles"] != s["obstacles"]:
        out.append(f"obstacles: scenario {s['obstacles']}, model estimates {m['obstacles']}")
    return out


def check_covers(model, scenario) -> None:
    """Raise :class:`ModelMismatch` naming every missing feature."""
    missing = mismatches(model, scenario)
    if missing:
        raise ModelMismatch(
            f"model {model.name!r} does not cover scenario {scenario.name!r}: "
            + "; ".join(missing))


def model_for(scenario, load_model, names) -> str:
    """The model to run a scenario with: the one named like the scenario if it covers it,
    else the first covering one of `names` (base first). `load_model(name)` gives a model
    (compilation is lazy, so this is cheap). Raises :class:`ModelMismatch` when none does,
    naming what the closest model lacks."""
    ordered = sorted(names, key=lambda n: (n != scenario.name, n != "base", n))
    best = None
    for name in ordered:
        missing = mismatches(load_model(name), scenario)
        if not missing:
            return name
        if best is None or len(missing) < len(best[1]):
            best = (name, missing)
    detail = f"; closest {best[0]!r} lacks: " + "; ".join(best[1]) if best else ""
    raise ModelMismatch(f"no model in config/models covers scenario {scenario.name!r}{detail}")
