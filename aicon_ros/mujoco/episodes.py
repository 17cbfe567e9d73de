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

Per run and over the seeds: mean |d - d*| over the criterion's window (steps 100-300 by
default) and the NEES of d, mean ((d_hat - d) / sigma_d)^2, over the same steps (the scenario
suite's definitions, aicon_ros/experiments/scenarios.py); the timing per tick of physics,
render, detection and the controller.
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
DEFAULT_MODELS = {"holonomic": "e4_fov", "diffdrive": "e2_diffdrive"}


def default_model(robot: str) -> str:
    """The model aicon-run runs on a MuJoCo robot: E4's visibility estimate for the holonomic
    base (the camera restricts the view); e2_diffdrive for the differential drive (no shipped
    model has both)."""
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
                 height: int = 480, camera_hfov_deg: float = 120.0, kinematic: bool = False):
        from aicon_ros.core import load_model
        from aicon_ros.mujoco.scene import scene_config
        from aicon_ros.mujoco.world import MujocoWorld
        from aicon_ros.nodes.runtime import ControllerRuntime
        from aicon_ros.vision import VISION_PARAMS
        from aicon_ros.errors import reading
        from sim_node.scenario import load_scenario, resolve_scenario_path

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
            values, mask = measurement_channels(front.process(stamp, roi))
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
    p.add_argument("--model", default=None, help="AICON model (default: e4_fov on the "
                   "holonomic base, e2_diffdrive on the differential drive)")
    p.add_argument("--steps", type=int, default=None, help="steps (default: the scenario's)")
    p.add_argument("--size", default="320x240", help="camera image WIDTHxHEIGHT (px)")
    p.add_argument("--camera-fov", type=float, default=120.0,
                   help="deg, horizontal opening when the scenario's view is unrestricted")
    p.add_argument("--kinematic", action="store_true",
                   help="diagnosis: the holonomic base follows commands exactly (as the "
                        "testbed), no actuator lag")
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
                     args.kinematic)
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
          f"{', kinematic actuation' if args.kinematic else ''}; "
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
               "tick_ms": tick, "wall_s": time.perf_counter() - t0, "runs": rows}
    print(f"aicon-mujoco-batch: {sc.name}, {len(rows)} seeds: mean |d - d*| "
          f"{summary['task_error']:.3f} m (worst seed {summary['worst_seed']:.3f} m), NEES of d "
          f"{summary['nees']:.2f} (median {summary['nees_median']:.2f}); per tick "
          + ", ".join(f"{k} {v:.2f} ms" for k, v in tick.items())
          + f"; {summary['wall_s']:.0f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
