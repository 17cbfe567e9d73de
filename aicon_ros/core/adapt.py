"""How the filter adapts to broken assumptions and to sensors noisier than they report.

Rules (departures from the paper; docs/design.md "Assumptions that break" and "Sensor noise
larger than reported"), applied once per tick after the update, on the named state
`state.Adapt`:

* Manoeuvre level (per estimator with `agility`): log variance multiplier of its agility noise,
  moved by `manoeuvre_adaptation` x (mean capped NIS/m - 1) of the interconnections that touched
  it, within [log manoeuvre_level_min, log manoeuvre_level_max]; the agility noise added to the
  process noise is (level - manoeuvre_level_min) x agility^2: none at the resting level.
* Jump shape (`manoeuvre`, `manoeuvre_repeat`): the std of each state's jump when an
  interconnection finds a broken assumption (ekf.update), blended in variance towards the
  repeat shape by the estimator's jump memory (1 at a jump, decaying with `jump_memory`).
* Noise level (per interconnection with `adapt_noise`): log variance multiplier of its
  reported noise, moved by `noise_adaptation` x (1 - rho) x (capped NIS/m - 1), rho the lag-1
  correlation of its signed normalised innovation (noise flips sign from tick to tick, a broken
  assumption does not), within [0, log noise_level_max]; an excess right after one of the other
  sign adds `noise_jump` at once. A rate channel (`noise_like`) uses its camera's level less
  `shared_noise_deadzone`.
* Matched floor (per interconnection with `match_floor`): log multiplier of its model-error
  floor's variance, innovation-based covariance matching (Mehra 1970, recursive as Sage-Husa):
  moved by `noise_adaptation` x (capped NIS/m - 1) within [log floor_level_min, 0]. The
  configured floor is the model error's upper bound: where the constraint holds better (a
  target at rest), the innovations say so and the floor falls; innovations larger than it
  predicts raise it back. No whiteness weight: model error is as often correlated as not. A
  broken assumption (an inflation of one of its estimators) or a reset restarts it at the
  bound.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from aicon_ros.core import ekf
from aicon_ros.core import fastmath as fm
from aicon_ros.core.state import Adapt


def chi2_gate(gate_1d, m):
    """The NIS threshold for an m-dimensional innovation at the tail probability that `gate_1d`
    has in one dimension (Wilson-Hilferty for m > 1; exact for m = 1)."""
    if m == 1:
        return gate_1d
    z = jnp.sqrt(gate_1d)
    c = 2.0 / (9.0 * m)
    return m * (1.0 - c + z * jnp.sqrt(c)) ** 3


class Adaptation:
    """The adaptation rules of one model (module docstring); static structure from its spec."""

    def __init__(self, spec):
        self.spec = spec
        self.estimators = tuple(spec.estimators)
        self.interconnections = tuple(spec.interconnections)
        self.names = tuple(e.name for e in spec.estimators)
        channels = dict(spec.channels)
        self.dims = [sum(channels[ch] for ch in ic.channels) for ic in spec.interconnections]
        names = [ic.name for ic in spec.interconnections]
        self.match_floor = np.asarray([ic.match_floor for ic in spec.interconnections], bool)
        self.noise_src = np.asarray([j if ic.noise_like is None else names.index(ic.noise_like)
                                     for j, ic in enumerate(spec.interconnections)],
                                    dtype=np.int32)

    @property
    def n(self):
        return len(self.estimators), len(self.interconnections)

    def initial(self, params, xp=jnp):
        """The adaptation state before the first tick (`xp=np`: on the host)."""
        lowest = params["manoeuvre_level_min"]
        return Adapt.initial(*self.n, np.asarray(lowest) if xp is np else lowest, xp=xp)

    def unpack(self, flat):
        return Adapt.unpack(flat, *self.n)

    def lowest_levels(self, params):
        return jnp.full(len(self.estimators), jnp.log(params["manoeuvre_level_min"]))

    # ---- what the filter uses this tick ---------------------------------------------------

    def floor_log(self, noise):
        """Per interconnection the log multiplier of its floor's variance (its own level where
        `match_floor`); None when no interconnection matches its floor (the configured ones)."""
        if not self.match_floor.any():
            return None
        return jnp.where(jnp.asarray(self.match_floor), noise, 0.0)

    def noise_scale(self, noise, params):
        """Per interconnection the log variance multiplier its update uses: its own level, or
        for a rate channel its sensor's level beyond a dead zone (the level's ordinary wander,
        up to ~0.7 on clean sensors, would cost the rates their information exactly where a
        fleeing target needs it)."""
        own = self.noise_src == np.arange(len(self.noise_src))
        if self.match_floor.any():  # a matched floor's level scales only its floor
            noise = jnp.where(jnp.asarray(self.match_floor), 0.0, noise)
        if np.all(own):
            return noise
        shared = jnp.maximum(ekf.take(noise, self.noise_src) - params["shared_noise_deadzone"],
                             0.0)
        return jnp.where(own, noise, shared)

    def agility_variance(self, k, params, level):
        """Variance density added to estimator k's process noise at its manoeuvre level (none
        at the resting level: a leak there, r_dot's random walk integrating into r, made resting
        beliefs under-confident; docs/design.md)."""
        e = self.estimators[k]
        rest = params["manoeuvre_level_min"]
        return (jnp.exp(level[k]) - rest) * jnp.asarray(params[e.agility]) ** 2

    def jump_std(self, ic, params, memory=None):
        """Jump std per state connected by `ic`: `manoeuvre`, blended towards
        `manoeuvre_repeat` (in variance) by the estimator's jump memory, so a break soon after
        another may also be what the first one left out."""
        parts = []
        for name in ic.estimators:
            k = self.names.index(name)
            e = self.estimators[k]
            n = len(e.labels)
            if e.manoeuvre is None:
                parts.append(jnp.zeros(n))
                continue
            first = jnp.broadcast_to(jnp.asarray(params[e.manoeuvre]), (n,))
            if e.manoeuvre_repeat is None or memory is None:
                parts.append(first)
                continue
            repeat = jnp.broadcast_to(jnp.asarray(params[e.manoeuvre_repeat]), (n,))
            extra = jnp.maximum(repeat * repeat - first * first, 0.0)
            parts.append(fm.sqrt(first * first + memory[k] * extra))
        return jnp.concatenate(parts)

    # ---- after the update ----------------------------------------------------------------

    def advance(self, ad: Adapt, nis, applied, exceeded, sign, beta, reset, params) -> Adapt:
        """The adaptation state after this tick's updates (per interconnection: nis, applied,
        whether the gate was exceeded, signed innovation, inflation; per estimator: reset)."""
        outlier = ad.outlier > 0.5
        flipped = exceeded & outlier & (sign * ad.prev < 0.0)
        noise, prev, c_lag, c_sq, _ = self._noise(
            ad.noise, sign, ad.prev, ad.c_lag, ad.c_sq, nis, applied | exceeded, flipped, params)
        if self.match_floor.any():
            noise = self._restart_floors(noise, beta, reset)
        level = self._levels(ad.level, nis, applied | exceeded, params)
        level = jnp.where(reset, self.lowest_levels(params), level)
        memory = self._jump_memory(ad.memory, beta, reset, params)
        return Adapt(level=level, outlier=exceeded.astype(jnp.float64), noise=noise, prev=prev,
                     c_lag=c_lag, c_sq=c_sq, memory=memory)

    def _restart_floors(self, noise, beta, reset):
        """A matched floor returns to its bound (level 0) at a tick where an interconnection
        sharing one of its estimators found a broken assumption (beta > 0) or one of them was
        reset: the innovations matched before the break no longer tell the constraint's error
        after it (the statistics restart at a detected change, as after a GLR alarm)."""
        out = []
        for j, ic in enumerate(self.interconnections):
            if not ic.match_floor:
                out.append(noise[j])
                continue
            near = [i for i, other in enumerate(self.interconnections)
                    if set(other.estimators) & set(ic.estimators)]
            est = [self.names.index(n) for n in ic.estimators]
            broke = (jnp.any(ekf.take(beta, np.asarray(near)) > 0.0)
                     | jnp.any(ekf.take(reset, np.asarray(est))))
            out.append(jnp.where(broke, 0.0, noise[j]))
        return jnp.stack(out)

    def _noise(self, noise, sign, prev, c_lag, c_sq, nis, measured, flipped, params):
        """Sensor noise larger than reported (e.g. a noisier camera) against a broken motion
        assumption: both raise the NIS, only the latter makes successive innovations agree in
        sign. Per interconnection, averages (rate `innovation_memory`) of s_t s_(t-1) and s_t^2
        of the signed normalised innovation s give rho = clip(mean lag product / mean square,
        0, 1); the uncorrelated share (1 - rho) of the excess (NIS/m - 1, NIS capped at the
        gate) moves the log noise level by `noise_adaptation`, within [0, log
        noise_level_max]: the measurement variance used is the reported one times
        exp(level), never less. `flipped`: an excess right after one of the other sign (below
        `jump_gate` the update's sign rule took it for another outlier, not a break; above it,
        a kick, it counts too); each adds `noise_jump` at once, since waiting for the averages
        let the first such ticks pass as breaks.
        Only interconnections with `adapt_noise` adapt. Returns (noise, prev, c_lag, c_sq,
        rho)."""
        mem = params["innovation_memory"]
        both = measured & (prev != 0.0)
        c_lag = jnp.where(both, (1.0 - mem) * c_lag + mem * sign * prev, c_lag)
        c_sq = jnp.where(measured, (1.0 - mem) * c_sq + mem * sign**2, c_sq)
        rho = jnp.clip(c_lag / jnp.maximum(c_sq, 1e-12), 0.0, 1.0)
        gates = jnp.stack([jnp.asarray(chi2_gate(params["innovation_gate"], m), jnp.float64)
                           for m in self.dims])
        excess = jnp.minimum(nis, gates) / jnp.asarray(self.dims, jnp.float64) - 1.0
        step = params["noise_adaptation"] * (1.0 - rho) * excess
        step = step + jnp.where(flipped, params["noise_jump"], 0.0)
        new = jnp.clip(noise + step, 0.0, jnp.log(params["noise_level_max"]))
        # Only interconnections marked adapt_noise: the excess of R3/R4 (rates of a moving
        # target) is model error, and that of the robot's velocity sensor is as often actuation
        # noise (process noise, as white as sensor noise: innovations cannot tell them apart).
        adapts = jnp.asarray([ic.adapt_noise for ic in self.interconnections])
        noise = jnp.where(measured & adapts, new, noise)
        if self.match_floor.any():
            matched = jnp.clip(noise + params["noise_adaptation"] * excess,
                               jnp.log(params["floor_level_min"]), 0.0)
            noise = jnp.where(measured & jnp.asarray(self.match_floor), matched, noise)
        prev = jnp.where(measured, sign, 0.0)
        return noise, prev, c_lag, c_sq, rho

    def _levels(self, level, nis, applied, params):
        """Manoeuvre level per estimator (log of a variance multiplier of its agility noise):
        moves by `manoeuvre_adaptation` times (mean NIS/m - 1) of the interconnections that
        touched it this tick (each NIS capped at the gate). Innovations larger than predicted,
        tick after tick (a target that keeps turning), raise the process noise until the
        filter's spread matches its errors; quiet ticks lower it to `manoeuvre_level_min`; at
        most `manoeuvre_level_max`."""
        out = []
        for k, e in enumerate(self.estimators):
            if e.agility is None:
                out.append(level[k])
                continue
            terms, used = [], []
            for j, ic in enumerate(self.interconnections):
                if e.name in ic.estimators:
                    m = self.dims[j]
                    gate = chi2_gate(params["innovation_gate"], m)
                    r = jnp.minimum(nis[j], gate) / m
                    terms.append(jnp.where(applied[j], r, 0.0))
                    used.append(applied[j])
            n = jnp.sum(jnp.stack(used))
            mean_nis = jnp.sum(jnp.stack(terms)) / jnp.maximum(n, 1)
            new = level[k] + params["manoeuvre_adaptation"] * (mean_nis - 1.0)
            new = jnp.clip(new, jnp.log(params["manoeuvre_level_min"]),
                           jnp.log(params["manoeuvre_level_max"]))
            out.append(jnp.where(n > 0, new, level[k]))
        return jnp.stack(out)

    def _jump_memory(self, memory, beta, reset, params):
        """1 for an estimator that an interconnection inflated this tick, else the old memory
        times exp(-dt / jump_memory); 0 after a reset. Only estimators with `manoeuvre_repeat`
        read it (`jump_std`), so only theirs is kept (the others stay 0)."""
        if not any(e.manoeuvre_repeat is not None for e in self.estimators):
            return memory
        decay = jnp.exp(-params["dt"] * fm.recip(params["jump_memory"]))
        out = []
        for k, e in enumerate(self.estimators):
            if e.manoeuvre_repeat is None:
                out.append(memory[k])
                continue
            hit = [j for j, ic in enumerate(self.interconnections) if e.name in ic.estimators]
            jumped = jnp.any(ekf.take(beta, np.asarray(hit)) > 0.0) if hit else False
            out.append(jnp.where(jumped, 1.0, memory[k] * decay))
        return jnp.where(reset, 0.0, jnp.stack(out))
