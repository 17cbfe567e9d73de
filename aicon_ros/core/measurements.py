"""One tick's measurements, as the interconnections take them.

The step consumes a dict of named measurement channels and a dict of boolean masks with the
same keys (True = valid this step; docs/design.md "Interface between world and core"). A
channel may carry its per-step noise variance under "<channel>:var" (VAR_SUFFIX, same shape:
what the message reports), used where finite and > 0, else the interconnection's configured
std. A channel is valid where its mask is set and every value is finite and below
`measurement_bound`; an invalid channel is zeroed, and an interconnection runs only where all
its channels are valid.
"""

import jax
import jax.numpy as jnp

VAR_SUFFIX = ":var"  # measurement key suffix of a channel's per-step noise variance


class Observed:
    """What the filter made of one tick's measurements, as the look-ahead reuses it: per
    interconnection the safe measurement vector `z` (invalid channels zeroed) and the noise std
    `std` its update used (reported or configured, model-error floor and noise scale included;
    the visibility weight is applied where the belief is). A pytree."""

    def __init__(self, z, std):
        self.z, self.std = tuple(z), tuple(std)

    def scaled(self, log_variance):
        """The same with each interconnection's std times exp(log_variance[k] / 2)."""
        return Observed(self.z, [s * jnp.exp(0.5 * log_variance[k])
                                 for k, s in enumerate(self.std)])

    def tree_flatten(self):
        return (self.z, self.std), None

    @classmethod
    def tree_unflatten(cls, aux, children):
        return cls(*children)


jax.tree_util.register_pytree_node_class(Observed)


def observe(model_name, channels, interconnections, meas, mask, params, floor_log=None):
    """(Observed, enabled per interconnection) of one tick (module docstring). `floor_log`:
    per interconnection a log multiplier of its floor's variance (a matched floor, adapt.py;
    None: the configured floors). Raises ValueError for a missing channel or a wrong size
    (shapes are static: a trace-time error)."""
    zs, valid, reported = {}, {}, {}
    for ch, n in channels.items():
        if ch not in meas or ch not in mask:
            raise ValueError(
                f"model {model_name!r}: channel {ch!r} missing from measurements/mask"
            )
        z = jnp.ravel(jnp.asarray(meas[ch], dtype=jnp.float64))
        if z.size != n:
            raise ValueError(f"channel {ch!r}: size {z.size}, expected {n}")
        ok = (
            jnp.asarray(mask[ch], dtype=bool)
            & jnp.all(jnp.isfinite(z))
            & jnp.all(jnp.abs(z) < params["measurement_bound"])
        )
        valid[ch] = ok
        zs[ch] = jnp.where(ok, z, 0.0)
        var = meas.get(ch + VAR_SUFFIX)
        if var is None:
            reported[ch] = jnp.full((n,), jnp.nan)
        else:
            var = jnp.ravel(jnp.asarray(var, dtype=jnp.float64))
            if var.size != n:
                raise ValueError(f"channel {ch + VAR_SUFFIX!r}: size {var.size}, expected {n}")
            good = jnp.isfinite(var) & (var > 0.0) & (var < params["measurement_bound"])
            reported[ch] = jnp.where(good, jnp.sqrt(jnp.where(good, var, 1.0)), jnp.nan)
    z_ic, std_ic = [], []
    for k, ic in enumerate(interconnections):
        z_ic.append(jnp.concatenate([zs[ch] for ch in ic.channels]))
        rep = jnp.concatenate([reported[ch] for ch in ic.channels])
        configured = jnp.broadcast_to(jnp.asarray(params[ic.noise]), rep.shape)
        std = jnp.where(jnp.isfinite(rep), rep, configured)
        if ic.floor is not None:
            floor_var = jnp.asarray(params[ic.floor]) ** 2
            if floor_log is not None and ic.match_floor:
                floor_var = floor_var * jnp.exp(floor_log[k])
            std = jnp.sqrt(std**2 + floor_var)
        std_ic.append(std)
    enabled = jnp.stack([jnp.all(jnp.stack([valid[ch] for ch in ic.channels]))
                         for ic in interconnections])
    return Observed(z_ic, std_ic), enabled


def empty(channels):
    """Zero measurements and an all-False mask with the model's channel keys and shapes."""
    meas = {ch: jnp.zeros(()) if n == 1 else jnp.zeros(n) for ch, n in channels.items()}
    return meas, {ch: jnp.asarray(False) for ch in channels}
