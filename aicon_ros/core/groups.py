"""Runs of interconnections that are applied as one `lax.scan`, so they are traced and
compiled once (E6's obstacles: theta, phi, R3, R4 of obstacles 0-2).

A run is consecutive interconnections that differ only in one estimator, which steps through K
consecutive, equally sized estimators (what `foreach` generates). Member j of the run updates
the state with the run's estimators rotated by j blocks, so the scan body is member 0's update:
the same order and result as one after the other (tested to 1e-9), compiled once per run.
"""

import jax
import jax.numpy as jnp


def roll_block(x, r0, r1, blk):
    """x with the states [r0, r1) rotated by one block of `blk` (block 1 first, block 0 last),
    along every axis of size n: slices and a concatenation, which fuse."""
    for axis in range(x.ndim):
        parts = [jax.lax.slice_in_dim(x, a, b, axis=axis)
                 for a, b in ((0, r0), (r0 + blk, r1), (r0, r0 + blk), (r1, x.shape[axis]))
                 if b > a]
        x = jnp.concatenate(parts, axis=axis)
    return x


def update_groups(spec, slices):
    """Runs (first index, length K >= 2, r0, r1, block size) of consecutive interconnections
    that differ only in one estimator, which steps through K consecutive, equally sized
    estimators stored in [r0, r1), with the same constraint, channel sizes, noise parameters
    and manoeuvre scale (what `foreach` generates for obstacles), and no other estimator in
    [r0, r1). Applying member j to the state rolled j blocks is then member 0's update."""
    ics, est = spec.interconnections, {e.name: e for e in spec.estimators}
    order = [e.name for e in spec.estimators]
    chan = dict(spec.channels)

    def key(ic):
        return (ic.constraint, tuple(chan[c] for c in ic.channels), ic.noise, ic.floor,
                ic.weight is None, ic.adapt_noise, ic.match_floor, ic.second_order,
                len(ic.estimators))

    def member(first, ic, j):
        """Whether ic is member j of a run that starts with `first` (and where it varies)."""
        if key(ic) != key(first) or first.weight is not None:
            return None
        diff = [p for p, (a, b) in enumerate(zip(first.estimators, ic.estimators)) if a != b]
        if len(diff) != 1:
            return None
        p = diff[0]
        a, b = est[first.estimators[p]], est[ic.estimators[p]]
        if (order.index(b.name) != order.index(a.name) + j or len(b.labels) != len(a.labels)
                or b.manoeuvre != a.manoeuvre or a.manoeuvre_repeat or b.manoeuvre_repeat):
            return None
        return p

    groups, k = [], 0
    while k < len(ics):
        size, pos = 1, None
        while k + size < len(ics):
            p = member(ics[k], ics[k + size], size)
            if p is None or (pos is not None and p != pos):
                break
            pos, size = p, size + 1
        if size >= 2:
            first = est[ics[k].estimators[pos]]
            blk = len(first.labels)
            r0 = slices[first.name][0]
            r1 = r0 + size * blk
            others = [slices[n] for q, n in enumerate(ics[k].estimators) if q != pos]
            if all(s + n <= r0 or s >= r1 for s, n in others):
                groups.append((k, size, r0, r1, blk))
                k += size
                continue
        k += 1
    return groups
