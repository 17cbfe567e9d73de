"""A mapping stored as ONE flat float64 array (one pytree leaf).

Every leaf crossing a jit boundary costs ~1-2 us of dispatch on CPU; the base model's params
(~30 entries) and info (~13 entries) as plain dicts cost more than the filter itself. `Packed`
keeps the dict interface (`p["dt"]`, `p.items()`, nested values such as info["goal_terms"])
while jit sees a single array. The layout is static (pytree aux data): changing values never
retraces, vmap batches the flat array.
"""

from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np


class Layout:
    """Static description: key -> (treedef of the value, [(offset, shape, dtype), ...])."""

    def __init__(self, entries, size):
        self.entries = entries
        self.size = size
        self._key = tuple(
            (k, str(td), tuple((o, s, str(d)) for o, s, d in leaves))
            for k, (td, leaves) in entries.items()
        )
        self._hash = hash(self._key)

    def __eq__(self, other):
        return self is other or (isinstance(other, Layout) and self._key == other._key)

    def __hash__(self):
        return self._hash


@jax.tree_util.register_pytree_node_class
class Packed(Mapping):
    __slots__ = ("flat", "layout")

    def __init__(self, flat, layout: Layout):
        self.flat = flat
        self.layout = layout

    @classmethod
    def pack(cls, mapping, layout: Layout | None = None):
        """Pack a mapping of arrays (or nested dicts of arrays). Works inside jit."""
        if layout is None:
            layout = layout_of(mapping)
        parts = []
        for k, (_, leaves) in layout.entries.items():
            values = jax.tree.leaves(mapping[k])
            if len(values) != len(leaves):
                raise ValueError(f"entry {k!r}: structure differs from its layout")
            for v, (_, shape, _) in zip(values, leaves):
                if jnp.shape(v) != shape:
                    raise ValueError(f"entry {k!r}: shape {jnp.shape(v)}, expected {shape}")
                parts.append(jnp.ravel(jnp.asarray(v, dtype=jnp.float64)))
        flat = jnp.concatenate(parts) if parts else jnp.zeros(0)
        return cls(flat, layout)

    def tree_flatten(self):
        return (self.flat,), self.layout

    @classmethod
    def tree_unflatten(cls, layout, children):
        return cls(children[0], layout)

    def __getitem__(self, key):
        td, leaves = self.layout.entries[key]
        values = []
        for offset, shape, dtype in leaves:
            n = int(np.prod(shape, dtype=int))
            v = self.flat[..., offset : offset + n].reshape(self.flat.shape[:-1] + shape)
            values.append(v.astype(bool) if dtype == np.bool_ else v)
        return jax.tree.unflatten(td, values)

    def __contains__(self, key):
        return key in self.layout.entries

    def __iter__(self):
        return iter(self.layout.entries)

    def __len__(self):
        return len(self.layout.entries)

    def replace(self, **values):
        """A copy with some entries replaced (same shapes)."""
        merged = {k: values.get(k, self[k]) for k in self}
        unknown = set(values) - set(self.layout.entries)
        if unknown:
            raise KeyError(f"unknown entries {sorted(unknown)}")
        return Packed.pack(merged, self.layout)

    def to_dict(self):
        return {k: self[k] for k in self}

    def __repr__(self):
        return f"Packed({', '.join(self.layout.entries)})"


def layout_of(mapping):
    entries, offset = {}, 0
    for k, v in mapping.items():
        values, td = jax.tree.flatten(v)
        leaves = []
        for x in values:
            shape = tuple(jnp.shape(x))
            dtype = np.bool_ if jnp.asarray(x).dtype == jnp.bool_ else np.float64
            leaves.append((offset, shape, dtype))
            offset += int(np.prod(shape, dtype=int))
        entries[k] = (td, leaves)
    return Layout(entries, offset)
