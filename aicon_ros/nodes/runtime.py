"""aicon_node's runtime, free of ROS: the model, its parameters on the host, the prior and the
compiled tick (process-wide JAX settings: :mod:`aicon_ros.jaxsetup`, before the first compile).

* **Parameters flow one way.** The runtime holds the model parameters as host values (a dict of
  numpy arrays, already validated by :mod:`aicon_ros.nodes.params`) and packs them ONCE into the
  core's single-leaf params at the device boundary. A runtime change replaces host values and
  packs again: same layout, so the compiled step is reused (no retrace).
* **One tick** (:meth:`TickRuntime.control`, the AICON model's and every baseline's): the
  compiled step on flat inputs, one device->host transfer, then the final guard
  (:func:`aicon_ros.nodes.command.safe_command`) with the limit groups of the current params.
  A non-finite command leaves a zero action in the state, a clipped one the clipped action.
* **Start-up** (:meth:`TickRuntime.warm_up`): compiles and runs the step twice on dummy
  data; :attr:`TickRuntime.recompiled` tells whether it was traced again afterwards.
  The prior is built on the host (``model.init_state(values, xp=np)``): eager JAX ops
  would each compile at start-up (about 15 of them, 0.3-0.6 s with an empty cache).
* **Install-time export** (:func:`export_tick`, run by :mod:`aicon_ros.tools.precompile`): the
  tick of each shipped model serialised with ``jax.export`` under :func:`export_dir`, keyed by
  :func:`export_key` (the model's merged YAML, the source of the core and of this module, the
  JAX/jaxlib versions). A node whose key matches loads it instead of tracing the step (the
  trace was ~2-3 s of a cold start); any other key, or any failure to load, traces as before.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import sys
import time
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from aicon_ros.nodes.command import safe_command


def process_age_s() -> float | None:
    """Seconds since this process started (Linux /proc; None elsewhere): start-up reporting."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])
        return time.clock_gettime(time.CLOCK_BOOTTIME) - start_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return None


def host_defaults(model) -> dict[str, np.ndarray]:
    """The model file's parameter values as host arrays (what ``default_params`` packs)."""
    return {k: np.asarray(v, dtype=np.float64) for k, v in model.spec.params.items()}


def channel_dicts(channels, z, var, valid):
    """The core's measurement and mask dicts from the tick's flat buffers: values `z` and
    variances `var` laid out channel after channel (`channels`: (name, size) pairs), one
    validity flag per channel. Traced inside the compiled tick."""
    from aicon_ros.core.measurements import VAR_SUFFIX

    meas, mask, offset = {}, {}, 0
    for i, (ch, n) in enumerate(channels):
        meas[ch] = z[offset] if n == 1 else z[offset:offset + n]
        meas[ch + VAR_SUFFIX] = var[offset] if n == 1 else var[offset:offset + n]
        mask[ch] = valid[i]
        offset += n
    return meas, mask

def dummy_inputs(model):
    """Plausible flat inputs (z, var, valid) for warm-up and export: 0.1 on every channel, no
    reported variances, every channel valid."""
    z = np.concatenate([np.full(n, 0.1) for n in model.channels.values()])
    return z, np.full(z.shape, np.nan), np.ones(len(model.channels), dtype=bool)


def export_dir() -> Path:
    return Path(sys.prefix) / "share" / "aicon_ros" / "exported"


def export_key(model_ref: str, contributions: bool = False) -> str:
    """What the traced tick depends on: the model's merged YAML (after `extends`), the source
    of aicon_ros.core and of this module, the JAX/jaxlib versions. Any change -> a new key."""
    import jax
    import jaxlib

    import aicon_ros.core
    from aicon_ros.core.models import load_raw

    h = hashlib.sha256()
    h.update(json.dumps(load_raw(model_ref), sort_keys=True, default=str).encode())
    core_dir = Path(aicon_ros.core.__file__).parent
    for f in sorted(core_dir.rglob("*.py")) + [Path(__file__)]:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    h.update(f"jax {jax.__version__} jaxlib {jaxlib.__version__} x64 "
             f"{jax.config.jax_enable_x64} contributions {contributions}".encode())
    return h.hexdigest()[:24]


def _export_paths(directory: Path, key: str) -> tuple[Path, Path]:
    return directory / f"tick-{key}.jaxexport", directory / f"tick-{key}.layout.pickle"


def export_tick(runtime: "ControllerRuntime", model_ref: str, directory: Path) -> Path:
    """Serialise the runtime's tick (traced on its prior and params) for `model_ref`; compile
    the loaded export once, so the compilation cache in use gets the entry a node will ask
    for. Returns the file written."""
    import jax

    tick = runtime.tick
    args = (runtime.prior, *dummy_inputs(runtime.model), runtime.params)
    leaves, tree = jax.tree.flatten(args)

    def flat(*lv):
        new_state, out = tick._tick(*jax.tree.unflatten(tree, lv))
        return tuple(jax.tree.leaves(new_state)) + (out,)

    from aicon_ros.core.tracing import jit

    exported = jax.export.export(jit(flat))(*leaves)
    directory.mkdir(parents=True, exist_ok=True)
    blob, layout = _export_paths(directory, export_key(model_ref, tick.contributions))
    for path, data in ((blob, bytes(exported.serialize())),
                       (layout, pickle.dumps(tick.info_layout))):
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_bytes(data)
        os.replace(tmp, path)
    loaded = CompiledTick(runtime.model, tick.contributions, model_ref=model_ref,
                          export_from=directory)
    if loaded.source != "export":
        raise RuntimeError(f"the export just written does not load: {loaded.source}")
    loaded(*args)
    return blob


class CompiledTick:
    """The node's compiled control step: flat inputs, ONE flat output fetched with one transfer.

    ``tick(state, z, var, valid, params) -> (new_state, out)`` wraps the core's step (the
    documented way: ``jax.jit`` with the core's compiler options around ``model.step_fn``):
    ``z`` / ``var`` / ``valid`` are a :class:`~aicon_ros.nodes.inputs.MeasurementSet`'s arrays
    (3 leaves instead of 3 per channel),
    ``new_state`` stays on the device for the next tick and ``out`` packs the action first, then
    the step's info and the posterior joint belief. :meth:`unpack` reads a host copy of ``out``.
    Measured: per-leaf transfers and dispatch were a third of the node's tick.
    """

    def __init__(self, model, contributions: bool, model_ref: str | None = None,
                 export_from: Path | None = None):
        from aicon_ros.core.tracing import jit

        self.model = model
        self.contributions = contributions
        self.channels = [(ch, n) for ch, n in model.channels.items()]
        self.n_action = len(model.action_labels)
        self.info_layout = None  # set while tracing (the layout is static)
        self._fn = jit(self._tick)
        self._exported = None
        # "traced", "export" (install-time export loaded), or why the export was not used
        self.source = "traced"
        if model_ref is not None:
            self._load_export(model_ref, export_dir() if export_from is None else export_from)

    def _load_export(self, model_ref, directory):
        import jax

        from aicon_ros.core.tracing import jit

        try:
            blob, layout = _export_paths(directory, export_key(model_ref, self.contributions))
            if not blob.is_file():
                self.source = "traced (no install-time export for this model and core)"
                return
            exported = jax.export.deserialize(bytearray(blob.read_bytes()))
            self.info_layout = pickle.loads(layout.read_bytes())
        except Exception as exc:  # a broken or foreign file only costs the trace
            self.drop_export(f"install-time export unusable: {exc}")
            return
        self._exported = jit(exported.call)
        self.source = "export"

    def drop_export(self, why: str) -> None:
        """Trace the step from now on (`source` says why)."""
        self._exported = None
        self.info_layout = None
        self.source = f"traced ({why})"

    def _tick(self, state, z, var, valid, params):
        import jax.numpy as jnp

        meas, mask = channel_dicts(self.channels, z, var, valid)
        new_state, action, info = self.model.step_fn(state, meas, mask, params,
                                                     contributions=self.contributions)
        self.info_layout = info.layout
        parts = [jnp.ravel(action), info.flat, new_state.mean, jnp.ravel(new_state.cov)]
        return new_state, jnp.concatenate(parts)

    def __call__(self, state, z, var, valid, params):
        if self._exported is None:
            return self._fn(state, z, var, valid, params)
        import jax

        leaves, tree = jax.tree.flatten(state)
        res = self._exported(*leaves, z, var, valid, *jax.tree.leaves(params))
        return jax.tree.unflatten(tree, res[:-1]), res[-1]

    def unpack(self, host):
        """(action, info as a numpy-backed Packed mapping, {estimator: (mean, cov)} marginal
        beliefs, joint covariance)."""
        from aicon_ros.core.packed import Packed

        n_a = self.n_action
        n_info = self.info_layout.size
        info = Packed(host[n_a:n_a + n_info], self.info_layout)
        base = n_a + n_info
        n = self.model.n_state
        mean = host[base:base + n]
        cov = host[base + n:base + n + n * n].reshape(n, n)
        beliefs = {name: (mean[s:s + k], cov[s:s + k, s:s + k])
                   for name, (s, k) in self.model.slices.items()}
        return host[:n_a], info, beliefs, cov


class TickRuntime(ABC):
    """What aicon_node runs for any controller (the AICON model or a baseline): its model, the
    host-side params, the prior, a compiled tick and the current state; the guard after every
    step. A controller's runtime says how host values become the device params and the prior
    (:meth:`_pack`), where its state keeps the action it commanded (:meth:`_with_action`) and
    how traces of its tick are counted (:meth:`_trace_count`)."""

    def __init__(self, model, values: dict, tick):
        self.model = model
        self.n_action = len(model.action_labels)
        self.values = {k: np.asarray(v, dtype=np.float64) for k, v in values.items()}
        self.tick = tick
        self._limit_params = [(tuple(lim.indices), lim.param) for lim in model.spec.limits]
        self._to_device()
        self.state = self.prior
        self.traces_after_warmup = None

    @abstractmethod
    def _pack(self, values: dict) -> tuple:
        """(device params, prior state) from validated host values."""

    @abstractmethod
    def _with_action(self, state, action):
        """``state`` with ``action`` as the command the controller predicts with."""

    @abstractmethod
    def _trace_count(self) -> int:
        """How often the tick was traced so far."""

    def _to_device(self) -> None:
        """The device boundary: pack the host values once; derive what depends on them."""
        self.params, self.prior = self._pack(self.values)  # the prior: reused on every reset
        self.limit_groups = [(idx, float(self.values[key])) for idx, key in self._limit_params]

    def set_values(self, changed: dict) -> None:
        """Replace validated host values (same shapes: the compiled step is reused)."""
        self.values.update({k: np.asarray(v, dtype=np.float64) for k, v in changed.items()})
        self._to_device()

    def _warm_call(self):
        return self.tick(self.prior, *dummy_inputs(self.model), self.params)[1]

    def warm_up(self, runs: int = 2) -> None:
        """Compile and run the step on plausible dummy data (nothing of it is kept)."""
        for _ in range(runs):
            self.tick.unpack(np.asarray(self._warm_call()))
        self.traces_after_warmup = self._trace_count()

    @property
    def recompiled(self) -> bool:
        return self.traces_after_warmup is not None and (
            self._trace_count() != self.traces_after_warmup)

    def reset(self) -> None:
        """Back to the prior (source restarted its clock)."""
        self.state = self.prior

    def zero_action(self) -> None:
        """Forget the previous action (after zero commands, when control resumes)."""
        self.state = self._with_action(self.state, np.zeros(self.n_action))

    def control(self, z, var, valid):
        """One tick: (command, guard event, host copy of the tick's output, step time in s)."""
        t0 = time.perf_counter()
        state, out = self.tick(self.state, z, var, valid, self.params)
        host = np.asarray(out)  # the one device->host transfer of the tick
        step_time = time.perf_counter() - t0
        cmd, event = safe_command(host[:self.n_action], self.n_action, self.limit_groups)
        if event != "ok":  # the controller predicts with what was published: zero or clipped
            state = self._with_action(state, cmd)
        self.state = state
        return cmd, event, host, step_time


class ControllerRuntime(TickRuntime):
    """The AICON model's runtime: its compiled tick, possibly loaded from the install-time
    export, on the model's params and NetworkState."""

    def __init__(self, model, values: dict, contributions: bool = False,
                 model_ref: str | None = None, export_from: Path | None = None):
        """`model_ref` (the name or path the model was loaded from): use the install-time
        export of its tick when its key matches (`tick.source` says which was used)."""
        super().__init__(model, values, CompiledTick(model, contributions, model_ref=model_ref,
                                                     export_from=export_from))

    def _pack(self, values):
        import jax

        # Committed to the device like the step's own output: a compiled call specialises on
        # that, and an uncommitted first state made the second tick compile again (5 s,
        # measured with the export)
        prior = jax.device_put(self.model.init_state(values, xp=np), jax.devices()[0])
        return self.model.pack_params(values), prior

    def _with_action(self, state, action):
        return state._replace(action=action)

    def _trace_count(self) -> int:
        return self.model.trace_count

    def _warm_call(self):
        try:
            return super()._warm_call()
        except Exception as exc:  # an export that loads but does not run: trace instead
            if self.tick.source != "export":
                raise
            self.tick.drop_export(f"install-time export failed to run: {exc}")
            return super()._warm_call()
