"""AICON core: Gaussian beliefs, recursive estimators (EKF), active interconnections,
goals and gradient-descent actions, compiled from a declarative model into one jitted step.

Pure JAX, float64, no ROS. Typical use::

    from aicon_ros.core import load_model
    model = load_model("base")            # config/models/base.yaml
    params = model.default_params()       # array pytree; change values freely, no retrace
    state = model.init_state(params)
    state, action, info = model.step(state, measurements, mask, params)
"""

import jax

# Every belief is float64: covariances of d shrink over orders of magnitude (see docs/design.md).
jax.config.update("jax_enable_x64", True)

from aicon_ros.core.gaussian import Belief, wrap_angle  # noqa: E402
from aicon_ros.core.network import CompiledModel, compile_model  # noqa: E402
from aicon_ros.core.spec import (  # noqa: E402
    EstimatorSpec,
    GoalSpec,
    InterconnectionSpec,
    LimitSpec,
    ModelSpec,
)
from aicon_ros.core.state import NetworkState  # noqa: E402
from aicon_ros.core.tracing import COMPILER_OPTIONS, jit  # noqa: E402
from aicon_ros.core.models import load_model, load_spec, model_names  # noqa: E402

__all__ = [
    "COMPILER_OPTIONS",
    "Belief",
    "CompiledModel",
    "EstimatorSpec",
    "GoalSpec",
    "InterconnectionSpec",
    "LimitSpec",
    "ModelSpec",
    "NetworkState",
    "compile_model",
    "jit",
    "load_model",
    "load_spec",
    "model_names",
    "wrap_angle",
]
