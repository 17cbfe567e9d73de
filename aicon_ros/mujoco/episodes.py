"""Closed-loop MuJoCo episodes without ROS, through the rules the graph runs
(console script ``aicon-mujoco-batch``):

    MujocoWorld.render -> detect.detect -> vision.VisionFrontEnd -> MeasurementAssembler
    MujocoWorld.odometry ------------------------------------------^      |
    MujocoWorld.step <- ControllerRuntime.control (aicon_node's runtime) <-+

one lock-step tick at a time, with aicon-run's parameters (the scenario's d*, the camera's
half opening as ``half_fov``, aicon-vision's defaults), so a seed gives what
``aicon-run SCENARIO --world mujoco`` gives up to message timing (none in lock-step).

    aicon-mujoco-batch base --seeds 20                   # holonomic base, stationary target
    aicon-mujoco-batch e2_diffdrive --seeds 20 --size 640x480
    aicon-mujoco-batch base --seeds 20 --kinematic        # diagnosis: no actuator lag
    aicon-mujoco-batch base --seeds 20 --truth view --configured-noise   # diagnosis: no camera

Per run and over the seeds: mean |d - d*| over the criterion's window (steps 100-300 by
default) and the NEES of d, mean ((d_hat - d) / sigma_d)^2, over the same steps (the scenario
suite's definitions, aicon_ros/experiments/scenarios.py); the timing per tick of physics,
render, detection and the controller; and how honest the camera chain is: per visual channel,
where the detector found the target, the error of aicon-vision's value against the geometry's
(`truth_visual`), its rms, the median std the chain reports and their NEES.

Diagnoses (none is what a robot has): `--kinematic` (the base follows its commands at once);
`--truth rates|all|view` replaces the chain's rates, or all four visual values, by the
geometry's where the detector sees the target, or (`view`) also decides visibility by the
geometry (the target's centre within the camera's half opening); `--configured-noise` leaves
out the variances the chain reports, so the model's configured noise is used, as on the 2-D
testbed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from types import SimpleNamespace

import numpy as np

START_NS = 1_000_000_000  # sim time of step 0 (as aicon-mujoco: a zero stamp is "unstamped")
DEFAULT_MODELS = {"holonomic": "e4_fov_lagged", "diffdrive": "e2_diffdrive_lagged"}
VISUAL = ("target/theta", "target/phi", "target/theta_dot", "target/phi_dot")
TRUTH_MODES = ("rates", "all", "view")


def truth_visual(tr: dict) -> dict:
    """The four visual values the geometry gives at this instant (MujocoWorld.truth()): bearing
    theta = atan2(p_y, p_x) and visual angle phi = 2 asin(r / d) of the target's centre p in the
    body frame, and their time derivatives from the relative velocity in the rotating body
    frame, p_dot = R^T (v_target - v_robot) - omega x p (a constant radius)."""
    x, y, yaw = tr["robot_pose"]
    c, s = math.cos(yaw), math.sin(yaw)
    rel = np.asarray(tr["target_pos"][:2], float) - np.array([x, y])
    p = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]])
    vt = np.asarray(tr["target_vel"][:2], float)
    vx, vy, wz = tr["robot_vel_body"]
    p_dot = np.array([c * vt[0] + s * vt[1] - vx + wz * p[1],
                      -s * vt[0] + c * vt[1] - vy - wz * p[0]])
    d2 = float(p @ p)
    r = float(tr["target_radius"])
    d_dot = float(p @ p_dot) / math.sqrt(d2)
    return {"target/theta": math.atan2(p[1], p[0]),
            "target/phi": 2.0 * math.asin(min(r / math.sqrt(d2), 1.0)),
            "target/theta_dot": float(p[0] * p_dot[1] - p[1] * p_dot[0]) / d2,
            "target/phi_dot": -2.0 * r * d_dot / (d2 * math.sqrt(max(1.0 - r * r / d2, 1e-12)))}


def chain_honesty(samples: list[tuple[dict, dict]]) -> dict:
    """Per visual channel over (chain result, geometry) pairs: rms error of the chain's value,
    the median std it reports and the NEES mean(error^2 / variance); angles' errors wrapped."""
    out = {}
    for key in VISUAL:
        pairs = [(seen[key], geo[key], seen.get(key + ":var", math.nan)) for seen, geo in samples
                 if key in seen]
        if not pairs:
            continue
        value, geo, var = (np.asarray(v, float) for v in zip(*pairs))
        err = value - geo
        if key == "target/theta":
            err = np.remainder(err + math.pi, 2 * math.pi) - math.pi
        good = np.isfinite(var) & (var > 0)
        out[key] = {"n": int(err.size), "rms_error": float(np.sqrt(np.mean(err ** 2))),
                    "reported_std": float(np.sqrt(np.median(var[good]))) if good.any()
                    else math.nan,
                    "nees": float(np.mean(err[good] ** 2 / var[good])) if good.any()
                    else math.nan}
    return out


def default_model(robot: str) -> str:
    """The model aicon-run runs on a MuJoCo robot: the one with the robot's servo (its velocity
    lags the command): E4's visibility estimate for the holonomic base (the camera restricts the
    view), e2_diffdrive_lagged for the differential drive (no shipped model has both)."""
    return DEFAULT_MODELS[robot]


def model_values(model, d_star: float, half_fov: float) -> dict:
    """The model file's values with what aicon-run sets: d_desired, and half_fov where the
    model has one."""
    from aicon_ros.nodes.runtime import host_defaults

    values = host_defaults(model)
    values["d_desired"] = np.asarray(float(d_star))
    if "half_fov" in values:
        values["half_fov"] = np.asarray(float(half_fov))
    return values


class Episode:
    """One scenario's world, detector, vision front end and controller, reused across seeds."""

    def __init__(self, scenario: str, model: str | None = None, width: int = 320,
                 height: int = 480, camera_hfov_deg: float = 120.0, kinematic: bool = False,
                 truth: str | None = None, reported_noise: bool = True):
        from aicon_ros.core import load_model
        from aicon_ros.mujoco.scene import scene_config
        from aicon_ros.mujoco.world import MujocoWorld
        from aicon_ros.nodes.runtime import ControllerRuntime
        from aicon_ros.vision import VISION_PARAMS
        from aicon_ros.errors import reading
        from sim_node.scenario import load_scenario, resolve_scenario_path

        if truth not in (None, *TRUTH_MODES):
            raise ValueError(f"truth: one of {', '.join(TRUTH_MODES)} (got {truth!r})")
        path = resolve_scenario_path(scenario)
        with reading(path):  # a broken file: one line naming it
            self.sc = load_scenario(path)
        self.cfg = scene_config(self.sc, width, height, camera_hfov_deg)
        self.world = MujocoWorld(self.cfg, kinematic=kinematic)
        self.model_name = model or default_model(self.cfg.robot)
        self.model = load_model(self.model_name)
        self.half_fov = self.world.camera.half_fov()
        self.runtime = ControllerRuntime(
            self.model, model_values(self.model, self.sc.desired_distance, self.half_fov),
            model_ref=self.model_name)
        self.runtime.warm_up()
        self.vision_cfg = {p.name: p.default for p in VISION_PARAMS}
        self.truth, self.reported_noise = truth, reported_noise
        self.samples = []  # (chain result, geometry) where the detector saw the target
        self._chain_var = {}

    def _visual(self, seen, tr):
        """The visual measurement the controller gets: the chain's, or the diagnoses'."""
        geo = truth_visual(tr)
        chain_sees = seen is not None and seen.get("visible", False)
        if chain_sees:
            self.samples.append((seen, geo))
            self._chain_var = {k: v for k, v in seen.items() if k.endswith(":var")}
        if self.truth == "view":  # the chain's last reported variances (configured before any)
            inview = abs(geo["target/theta"]) < self.half_fov
            seen = ({"visible": True, **geo, **self._chain_var} if inview
                    else {"visible": False})
        elif self.truth is not None and chain_sees:
            keys = VISUAL if self.truth == "all" else ("target/theta_dot", "target/phi_dot")
            seen = {**seen, **{k: geo[k] for k in keys}}
        if seen is not None and not self.reported_noise:
            seen = {k: v for k, v in seen.items() if not k.endswith(":var")}
        return seen

    def run(self, seed: int, steps: int | None = None) -> dict:
        """One episode of seed ``seed``: per step (0..steps) the true distance, d_hat, sigma_d,
        the command; and the time spent per tick in physics, render, detection, control."""
        from aicon_ros import messages as msgs
        from aicon_ros.detect import DEFAULTS as DETECT_DEFAULTS
        from aicon_ros.detect import detect
        from aicon_ros.nodes.inputs import MeasurementAssembler, required_topics_for
        from aicon_ros.vision import VisionFrontEnd, measurement_channels

        steps = steps or self.sc.episode_steps
        w, m = self.world, self.model
        w.reset(seed)
        self.runtime.reset()
        self._chain_var = {}
        asm = MeasurementAssembler(m.channels, required_topics_for(m.channels))
        front = VisionFrontEnd(w.camera, self.vision_cfg)
        dt_ns = int(round(self.cfg.dt * 1e9))
        d_slice = m.slices["target"][0] + list(m.labels["target"]).index("d")
        rec = {k: [] for k in ("d", "d_hat", "sigma_d", "visible", "collided")}
        rec["action"] = []
        times = {k: 0.0 for k in ("physics", "render", "detect", "control")}
        for k in range(steps + 1):
            stamp = START_NS + k * dt_ns
            tr = w.truth()
            t0 = time.perf_counter()
            image = w.render()
            t1 = time.perf_counter()
            box = detect(image, DETECT_DEFAULTS)
            t2 = time.perf_counter()
            vel, var = w.odometry()
            asm.add(msgs.VELOCITY, stamp, stamp, (*vel, tuple(var)))
            roi = None if box is None else SimpleNamespace(
                x_offset=box[0], y_offset=box[1], width=box[2], height=box[3])
            values, mask = measurement_channels(self._visual(front.process(stamp, roi), tr))
            arr = SimpleNamespace(header=None, measurements=[])
            msgs.fill_objects(arr, SimpleNamespace, msgs.VISUAL, ["target"], values, mask)
            asm.add(msgs.VISUAL, stamp, stamp, msgs.objects_from_msg(msgs.VISUAL, arr))
            if asm.complete_stamp() != stamp:
                raise RuntimeError(f"step {k}: no complete measurement set")
            z, zvar, valid, _ = asm.take(stamp)
            cmd, _, host, _ = self.runtime.control(z, zvar, valid)
            t3 = time.perf_counter()
            _, _, _, cov = self.runtime.tick.unpack(host)
            mean = host[len(m.action_labels) + self.runtime.tick.info_layout.size:]
            rec["d"].append(tr["target_distance"])
            rec["d_hat"].append(float(mean[d_slice]))
            rec["sigma_d"].append(math.sqrt(max(float(cov[d_slice, d_slice]), 0.0)))
            rec["visible"].append(box is not None)
            rec["collided"].append(bool(tr["collided"]))
            rec["action"].append(np.asarray(cmd, dtype=float))
            if k == steps:
                break
            w.step(cmd)
            t4 = time.perf_counter()
            times["render"] += t1 - t0
            times["detect"] += t2 - t1
            times["control"] += t3 - t2
            times["physics"] += t4 - t3
        out = {k: np.asarray(v) for k, v in rec.items()}
        out["tick_ms"] = {k: 1e3 * v / steps for k, v in times.items()}
        return out

    def close(self) -> None:
        self.world.close()


def figures(run: dict, d_star: float, window) -> dict:
    """mean |d - d*| and NEES of d over the steps ``window`` [a, b) of one run (the whole run
    when it is shorter than the window)."""
    a, b = window
    if b > run["d"].size:
        a, b = 0, run["d"].size
    d, d_hat, sig = run["d"][a:b], run["d_hat"][a:b], run["sigma_d"][a:b]
    z2 = ((d_hat - d) / np.maximum(sig, 1e-12)) ** 2
    return {"task_error": float(np.mean(np.abs(d - d_star))), "nees": float(np.mean(z2)),
            "estimate_error": float(np.mean(np.abs(d_hat - d))),
            "visible": float(np.mean(run["visible"][a:b])),
            "collided": bool(np.any(run["collided"]))}


def build_parser():
    p = argparse.ArgumentParser(prog="aicon-mujoco-batch", description=__doc__.splitlines()[0])
    p.add_argument("scenario", help="scenario name (config/scenarios/) or YAML path")
    p.add_argument("--seeds", type=int, default=20, help="episodes (seeds first-seed ...)")
    p.add_argument("--first-seed", type=int, default=None,
                   help="seed of the first episode (default: the scenario's)")
    p.add_argument("--model", default=None, help="AICON model (default: e4_fov_lagged on the "
                   "holonomic base, e2_diffdrive_lagged on the differential drive)")
    p.add_argument("--steps", type=int, default=None, help="steps (default: the scenario's)")
    p.add_argument("--size", default="320x240", help="camera image WIDTHxHEIGHT (px)")
    p.add_argument("--camera-fov", type=float, default=120.0,
                   help="deg, horizontal opening when the scenario's view is unrestricted")
    p.add_argument("--kinematic", action="store_true",
                   help="diagnosis: the holonomic base follows commands exactly (as the "
                        "testbed), no actuator lag")
    p.add_argument("--truth", choices=TRUTH_MODES, default=None,
                   help="diagnosis: the geometry's rates (rates) or all four visual values "
                        "(all) where the detector sees the target, or also the geometry's "
                        "visibility (view)")
    p.add_argument("--configured-noise", action="store_true",
                   help="diagnosis: leave out the variances the camera chain reports (the "
                        "model's configured noise is used, as on the 2-D testbed)")
    p.add_argument("--json", default=None, help="write every run's figures to this file")
    p.add_argument("--series", action="store_true",
                   help="with --json: every run's per-step d, d_hat and sigma_d too")
    return p


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size: WIDTHxHEIGHT, got {text!r}") from None
    return w, h


def main(argv=None) -> int:
    from aicon_ros.mujoco import MujocoUnavailable
    from aicon_ros.mujoco.scene import SceneError

    from aicon_ros.errors import InputError, summary
    from aicon_ros.jaxsetup import configure_jax, enable_compilation_cache

    args = build_parser().parse_args(argv)
    configure_jax(1)  # as aicon_node: one XLA thread, its compilation cache
    enable_compilation_cache("~/.cache/aicon_ros/jax")
    try:
        width, height = parse_size(args.size)
        ep = Episode(args.scenario, args.model, width, height, args.camera_fov,
                     args.kinematic, args.truth, not args.configured_noise)
    except (ValueError, FileNotFoundError, InputError, SceneError, MujocoUnavailable) as exc:
        print(f"aicon-mujoco-batch: error: {summary(exc)}", file=sys.stderr)
        return 2
    sc = ep.sc
    window = sc.criterion["window"]
    if args.steps is not None and args.steps < window[1]:
        window = [0, args.steps + 1]  # a short run: judged whole
    first = sc.seed if args.first_seed is None else args.first_seed
    print(f"aicon-mujoco-batch: scenario {sc.name} ({ep.cfg.robot}), model {ep.model_name}, "
          f"camera {width}x{height} {math.degrees(ep.cfg.hfov):g} deg, seeds {first}.."
          f"{first + args.seeds - 1}, lock-step"
          f"{', kinematic actuation' if args.kinematic else ''}"
          f"{f', truth {args.truth}' if args.truth else ''}"
          f"{', configured noise' if args.configured_noise else ''}; "
          f"window steps {window[0]}-{window[1]}")
    rows = []
    t0 = time.perf_counter()
    for seed in range(first, first + args.seeds):
        ts = time.perf_counter()
        run = ep.run(seed, args.steps)
        f = figures(run, sc.desired_distance, window)
        f.update(seed=seed, wall_s=time.perf_counter() - ts, tick_ms=run["tick_ms"])
        if args.series:
            f.update({k: run[k].tolist() for k in ("d", "d_hat", "sigma_d")})
        rows.append(f)
        print(f"  seed {seed:3d}: |d - d*| {f['task_error']:.3f} m, NEES {f['nees']:.2f}, "
              f"|d_hat - d| {f['estimate_error']:.3f} m, visible {100 * f['visible']:.0f} %"
              f"{', collided' if f['collided'] else ''} ({f['wall_s']:.1f} s)", flush=True)
    ep.close()
    err = np.array([r["task_error"] for r in rows])
    nees = np.array([r["nees"] for r in rows])
    tick = {k: float(np.mean([r["tick_ms"][k] for r in rows])) for k in rows[0]["tick_ms"]}
    summary = {"scenario": sc.name, "robot": ep.cfg.robot, "model": ep.model_name,
               "size": [width, height], "kinematic": args.kinematic,
               "hfov_deg": math.degrees(ep.cfg.hfov),
               "seeds": [first, first + args.seeds - 1], "window": window,
               "task_error": float(err.mean()), "worst_seed": float(err.max()),
               "nees": float(nees.mean()), "nees_median": float(np.median(nees)),
               "truth": args.truth, "configured_noise": args.configured_noise,
               "camera_chain": chain_honesty(ep.samples), "tick_ms": tick,
               "wall_s": time.perf_counter() - t0, "runs": rows}
    print(f"aicon-mujoco-batch: {sc.name}, {len(rows)} seeds: mean |d - d*| "
          f"{summary['task_error']:.3f} m (worst seed {summary['worst_seed']:.3f} m), NEES of d "
          f"{summary['nees']:.2f} (median {summary['nees_median']:.2f}); per tick "
          + ", ".join(f"{k} {v:.2f} ms" for k, v in tick.items())
          + f"; {summary['wall_s']:.0f} s")
    for key, h in summary["camera_chain"].items():
        print(f"  camera chain {key}: rms error {h['rms_error']:.4g} against the geometry, "
              f"reported std {h['reported_std']:.4g} (median), NEES {h['nees']:.3g} "
              f"({h['n']} detections)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
