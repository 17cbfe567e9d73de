"""The paper's four baselines ("Baseline Controllers") as controllers for the batched world loop
(`aicon_ros.experiment`), next to AICON itself. Pure JAX when stepping; no rclpy.

- `hand`: Parallax-Only (`no_r4` estimators) and Fixed-Strategy (`base` estimators), each the
  model's filter plus a hand-made explore-then-exploit policy;
- `learned`: PPO and RecurrentPPO (stable-baselines3 / sb3-contrib), trained by `aicon-train`
  (`train`) in the gymnasium environment `env` on the stationary target; the shipped weights
  (`weights/`) are evaluated by a JAX re-implementation of their actors.

    from aicon_ros.baselines import make
    controller, params = make("fixed_strategy", d_star=10.0)
    run = aicon_ros.experiment.episode_batch(controller, 300)
"""

NAMES = ("aicon", "parallax_only", "fixed_strategy", "ppo", "recurrent_ppo")
# Extra rows of the comparison, not controllers of the graph: Fixed-Strategy with the gains swept
# for its own estimators (`hand.VARIANTS`); the paper's Fixed-Strategy has Parallax-Only's.
EXTRA = ("fixed_strategy_own",)


def make(name: str, d_star: float = 10.0):
    """(experiment.Controller, its default params) of controller `name` (one of NAMES or EXTRA)
    for the base (velocity-controlled) testbed. The learned ones import torch to load their
    weights."""
    if name == "aicon":
        from aicon_ros import core
        from aicon_ros.experiment import aicon_controller

        model = core.load_model("base")
        return aicon_controller(model), model.default_params(d_desired=d_star)
    if name in ("parallax_only", "fixed_strategy"):
        from aicon_ros.baselines.hand import HandBaseline

        hb = HandBaseline(name)
        return hb.controller, hb.default_params(d_desired=d_star)
    if name in EXTRA:
        from aicon_ros.baselines.hand import VARIANTS, HandBaseline

        base, policy = VARIANTS[name]
        hb = HandBaseline(base)
        return hb.controller, hb.default_params(policy=policy, d_desired=d_star)
    if name in ("ppo", "recurrent_ppo"):
        from aicon_ros.baselines.learned import LearnedBaseline

        lb = LearnedBaseline(name)
        return lb.controller, lb.default_params(d_star=d_star)
    raise ValueError(f"unknown controller {name!r}; one of {NAMES + EXTRA}")
