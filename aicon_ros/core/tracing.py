"""How core functions are traced and compiled: XLA options, batched tracing, entry points.

* `COMPILER_OPTIONS`: the classic (non-"fusion emitter") CPU code generator compiles this graph
  of many tiny ops ~4x faster (about 3 s instead of 12 s for the base step) and runs it as fast
  or faster (benchmarks/bench_core.py). `jit(fn)` applies them; pass them to your own jax.jit
  around model.step_fn (e.g. world + controller in one lax.scan).
* `batched_tracing()` / `jit(fn, batched=True)`: for a function that vmaps the step over many
  trials, matrix products are traced as XLA dots (`ekf.dot_products`) and the action gradient
  in reverse mode (one backward pass instead of a tangent per action component: about 30 %
  shorter runs at the same compile time, benchmarks/bench_runners.py); a single step is faster
  in forward mode (docs/design.md "Performance"). ContextVars: threads tracing other functions
  meanwhile are not affected.
* `Entry`: a compiled function taking params at a position; a plain dict there is packed on the
  host first, so dict users get the same compiled code (no retrace) at some dispatch cost.
"""

import contextlib
import contextvars
import functools

import jax

from aicon_ros.core import ekf
from aicon_ros.core.packed import Packed

COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}

# Whether the action gradient is traced in reverse mode (set by `batched_tracing`).
REVERSE_GRADIENT = contextvars.ContextVar("aicon_reverse_gradient", default=False)
# What `batched_tracing` sets it to; False traces batched runners in forward mode too (the
# A/B of benchmarks/bench_runners.py --forward-gradient).
BATCHED_REVERSE_GRADIENT = True


@contextlib.contextmanager
def batched_tracing():
    """Trace for a function that vmaps the step over many trials (module docstring)."""
    token = REVERSE_GRADIENT.set(BATCHED_REVERSE_GRADIENT)
    try:
        with ekf.dot_products():
            yield
    finally:
        REVERSE_GRADIENT.reset(token)


def jit(fn, *, batched=False, compiler_options=None, **kwargs):
    """jax.jit with COMPILER_OPTIONS (and `compiler_options` on top). `batched=True` for a
    function that vmaps the step over many trials: it is traced inside `batched_tracing()`."""
    if batched:
        inner = fn

        @functools.wraps(inner)
        def fn(*args, **kw):
            with batched_tracing():
                return inner(*args, **kw)

    return jax.jit(fn, compiler_options={**COMPILER_OPTIONS, **(compiler_options or {})},
                   **kwargs)


class Entry:
    """A compiled function taking params at position `pos` (module docstring)."""

    def __init__(self, model, jitted, pos):
        self._model, self._jitted, self._pos = model, jitted, pos

    def _args(self, args):
        p = args[self._pos]
        if not isinstance(p, Packed):
            args = list(args)
            args[self._pos] = self._model.pack_params(p)
        return args

    def __call__(self, *args):
        if isinstance(args[self._pos], Packed):
            return self._jitted(*args)
        return self._jitted(*self._args(args))

    def lower(self, *args):
        return self._jitted.lower(*self._args(args))
