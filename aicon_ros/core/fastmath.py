"""Elementary functions whose derivatives reuse their own values (no new divisions).

The action gradient differentiates the filter twice (Jacobians inside, jacfwd outside). JAX's
derivative rules for `/`, `sqrt`, `arctan2` and `arcsin` each bring new divisions (d(1/x) has
`1/x²`, d sqrt has `1/(2 sqrt)`, ...), and on CPU every division or square root used by more
than one consumer is an XLA kernel of its own (docs/design.md, "Performance"). Here every
derivative, at any order, is written with the function's own output, so XLA's common
subexpression elimination leaves one division per denominator. Values equal jnp's to rounding.
"""

import jax
import jax.numpy as jnp


def _own_derivative(fn, tangent, doc):
    """fn as a custom_jvp whose tangent is tangent(value, *primals, *tangents): the rule
    receives fn's own output, so it needs no division of its own."""
    f = jax.custom_jvp(fn)

    @f.defjvp
    def _jvp(primals, tangents):
        value = f(*primals)
        return value, tangent(value, *primals, *tangents)

    f.__doc__ = doc
    return f


recip = _own_derivative(lambda x: 1.0 / x, lambda r, x, dx: -dx * r * r,
                        "1 / x;  d(1/x) = -dx (1/x)².")


def div(a, b):
    """a / b as a · recip(b)."""
    return a * recip(b)


sqrt = _own_derivative(jnp.sqrt, lambda s, x, dx: 0.5 * dx * recip(s),
                       "√x;  d√x = dx / (2 √x).")
atan2 = _own_derivative(jnp.arctan2,
                        lambda v, y, x, dy, dx: (x * dy - y * dx) * recip(x * x + y * y),
                        "arctan2(y, x);  d = (x dy − y dx) / (x² + y²).")
arcsin = _own_derivative(jnp.arcsin, lambda v, u, du: du * recip(sqrt(1.0 - u * u)),
                         "arcsin(u);  d = du / √(1 − u²).")


# jnp.maximum / minimum / clip differentiate through lax.max's tie rule, which divides by 1
# or 2 (one more division kernel per use and order); a select has derivative 1 or 0.
def maximum(x, lo):
    """max(x, lo), derivative 1 where x > lo, else 0."""
    return jnp.where(x > lo, x, lo)


def minimum(x, hi):
    """min(x, hi), derivative 1 where x < hi, else 0."""
    return jnp.where(x < hi, x, hi)


def clip(x, lo, hi):
    """min(max(x, lo), hi) by selects."""
    return minimum(maximum(x, lo), hi)
