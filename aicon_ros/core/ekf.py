"""Extended Kalman filter pieces: predict through a differentiable forward model, and the
implicit-constraint update used by every active interconnection.

Cross-correlations: the network keeps one Gaussian per estimator and no cross-covariances.
An interconnection c(x_1..x_M, z) = 0 updates every connected estimator i with

    H_i = dc/dx_i,  G = dc/dz,  S = sum_j H_j P_j H_j^T + G R G^T,
    K_i = P_i H_i^T S^-1,  x_i <- x_i - K_i c,
    P_i <- (I - K_i H_i) P_i (I - K_i H_i)^T + K_i N_i K_i^T

with N_i = S - H_i P_i H_i^T (the other estimators' uncertainty plus sensor noise, as seen by
estimator i; Joseph form). Because S is the same for every i, this is exactly the joint EKF
update of the stacked state with a block-diagonal prior, after which the new cross-covariance
blocks (-K_i H_j P_j) are discarded. Dropping them makes estimators slightly over-confident
when the same information is reused by a later interconnection; it keeps every update local and
cheap, which is what AICON's modular network relies on.
"""

import jax
import jax.numpy as jnp

from aicon_ros.core.gaussian import Belief, condition


# XLA on CPU runs every dot and LAPACK call as its own kernel (~0.5-2 us each for 5x5 matrices);
# broadcast-multiply-reduce fuses with its neighbours, which halves the step time.
def mm(a, b):
    """a @ b for tiny matrices (and matrix @ vector)."""
    if b.ndim == 1:
        return jnp.sum(a * b[None, :], axis=1)
    return jnp.sum(a[:, :, None] * b[None, :, :], axis=1)


def sandwich(a, p):
    """a @ p @ a.T"""
    return mm(mm(a, p), a.T)


def solve_spd(s, b):
    """s^-1 b for a small symmetric positive definite s (m x m) by unrolled Cholesky; m = 1 is a
    division. Avoids LAPACK calls; S in an EKF update is at most a few rows."""
    m = s.shape[0]
    if m == 1:
        return b / s[0, 0]
    if m > 6:
        return jnp.linalg.solve(s, b)
    lower = [[None] * m for _ in range(m)]
    for i in range(m):
        for j in range(i + 1):
            acc = s[i, j] - sum(lower[i][k] * lower[j][k] for k in range(j))
            lower[i][j] = jnp.sqrt(acc) if i == j else acc / lower[j][j]
    y = []
    for i in range(m):
        y.append((b[i] - sum(lower[i][k] * y[k] for k in range(i))) / lower[i][i])
    x = [None] * m
    for i in reversed(range(m)):
        x[i] = (y[i] - sum(lower[k][i] * x[k] for k in range(i + 1, m))) / lower[i][i]
    return jnp.stack(x)


def predict(belief: Belief, forward, inputs, input_covs, q_std, params, floor):
    """EKF predict x' = f(x, inputs, params) with autodiff Jacobians.

    P' = F P F^T + sum_u F_u P_u F_u^T + diag(q_std^2) dt. Inputs that are other estimators'
    beliefs (input_covs[k] is not None) contribute their covariance as extra process noise (no
    cross-covariances are kept); the action enters deterministically. q_std is a noise density
    per sqrt(second), so the filter's behaviour does not change with dt.
    """

    def f(x, u):
        return forward(x, u, params)

    mean = f(belief.mean, tuple(inputs))
    jac_x, jac_u = jax.jacfwd(f, argnums=(0, 1))(belief.mean, tuple(inputs))
    cov = sandwich(jac_x, belief.cov) + jnp.diag(q_std**2) * params["dt"]
    for ju, pu in zip(jac_u, input_covs):
        if pu is not None:
            cov = cov + sandwich(ju, pu)
    return Belief(mean, condition(cov, floor))


def linearize_constraint(constraint, means, z, params):
    """Residual c, Jacobians H_i = dc/dx_i (tuple) and G = dc/dz at (means, z)."""

    means = tuple(means)

    def c(ms, zz):
        out = jnp.atleast_1d(constraint(ms, zz, params))
        return out, out

    # Reverse mode when the residual is smaller than the inputs (R3, R4, theta, phi: one row),
    # forward mode otherwise; either way no intermediate larger than a few hundred bytes
    # (network.COMPILER_OPTIONS explains why that matters on CPU).
    m = jax.eval_shape(lambda: c(means, z)[0]).shape[0]
    n_in = sum(x.shape[0] for x in means) + z.shape[0]
    jac = jax.jacrev if m < n_in else jax.jacfwd
    (hs, g), res = jac(c, argnums=(0, 1), has_aux=True)(means, z)
    return res, hs, g


def implicit_update(beliefs, constraint, z, noise_std, params, valid, floor, innovation=True):
    """Update all connected beliefs simultaneously from the same pre-update values.

    innovation=False is the look-ahead: the interconnection is fed the measurement it expects,
    so c = 0 and only the covariances change. For constraints affine in z (all of ours; required
    of any constraint, see docs/design.md) H_i does not depend on z, so this equals feeding the
    expected measurement explicitly (tested).

    The gain is stop-gradient'ed in the mean correction: differentiating K through c would let
    gradient descent pick actions that merely make the filter *believe* it is closer to the goal
    (the authors' framework does the same). With expected measurements c is zero anyway.
    Returns (new beliefs tuple, applied flag).
    """
    means = tuple(b.mean for b in beliefs)
    res, hs, g = linearize_constraint(constraint, means, z, params)
    m = res.shape[0]
    ph = [mm(b.cov, h.T) for h, b in zip(hs, beliefs)]  # P_i H_i^T
    hph = [mm(h, u) for h, u in zip(hs, ph)]
    s = sum(hph) + mm(g * noise_std**2, g.T)
    s = 0.5 * (s + s.T)
    # An innovation variance this small means a degenerate belief with no sensor noise: refuse.
    s_ok = jnp.all(jnp.isfinite(s)) & jnp.all(jnp.diagonal(s) > 1e-30)
    if not innovation:
        # Look-ahead: P_i - U_i S^-1 U_i^T with U_i = P_i H_i^T. Equal to the Joseph form for the
        # optimal gain, half the matrix products; the result only feeds the goal, never the
        # stored belief, so the Joseph form's robustness is not needed here.
        valid = valid & s_ok
        s = jnp.where(valid, s, jnp.eye(m))
        out = []
        for b, u in zip(beliefs, ph):
            cov = b.cov - mm(u, solve_spd(s, u.T))
            cov = condition(cov, floor)
            out.append(Belief(b.mean, jnp.where(valid, cov, b.cov)))
        return tuple(out), valid
    valid = valid & s_ok & jnp.all(jnp.isfinite(res))
    # Where the update is skipped, compute on a harmless S so no NaN leaks into gradients.
    s = jnp.where(valid, s, jnp.eye(m))
    res = jnp.where(valid, res, 0.0)
    out = []
    for h, b, hp, u in zip(hs, beliefs, hph, ph):
        gain = solve_spd(s, u.T).T  # P H^T S^-1 (S symmetric)
        n = b.mean.shape[0]
        mean = b.mean - mm(jax.lax.stop_gradient(gain), res)
        a = jnp.eye(n) - mm(gain, h)
        cov = sandwich(a, b.cov) + sandwich(gain, s - hp)
        cov = condition(cov, floor)
        out.append(Belief(jnp.where(valid, mean, b.mean), jnp.where(valid, cov, b.cov)))
    return tuple(out), valid
