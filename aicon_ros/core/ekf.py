"""Extended Kalman filter pieces over the network's joint state: predict through the composed
forward models, and the implicit-constraint update used by every active interconnection.

The network keeps one mean per estimator and ONE joint covariance P over all of them (8 states
for the base model, 23 with three obstacles). An interconnection c(x_1..x_M, z) = 0 touches a
few estimators; with H = dc/dx (zero outside its estimators), G = dc/dz and R = diag(std^2):

    S = H P H^T + G R G^T,   K = P H^T S^-1,   x <- x - K c,
    P <- P - K (P H^T)^T      (= P - K S K^T; the Joseph form's value for this gain)

This is the exact EKF update of the stacked state: every estimator correlated with the touched
ones moves too, and information used once is never counted twice.

With `second_order` (a model's interconnection option) the update also counts the
constraint's linearisation error: G R G^T gets 1/2 tr(C_i P C_j P) added, C_i the Hessian of
residual i over the connected states (the second-order EKF's term), in the real update only
(the look-ahead, which only feeds the goal, stays first order).

Innovation check (outliers and manoeuvres). The constant-velocity and constant-size
assumptions of R1/R2 are wrong whenever a target manoeuvres, grows, or the robot is pushed.
Such a break shows as an innovation far outside its predicted spread: normalised innovation
squared NIS = c^T S^-1 c above `gate`. A single excess may be a bad measurement: it is
rejected. When the next innovation of the same interconnection exceeds the gate again with
the same sign (a break persists; noise, also sensor noise larger than reported, flips the
sign as often as not: then it is another outlier), or a single one exceeds `jump_gate` (far
beyond any sensor noise: a kick), the assumption broke:
the update then first adds manoeuvre noise to the connected
estimators, P <- P + beta Q_m (Q_m = diag(m^2) over their states, zero elsewhere; `m` is each
estimator's manoeuvre scale), with beta chosen so the inflated NIS equals the gate. Q_m spans
every way the assumption can break (a jump in bearing, distance, velocity or size), not only
the directions this interconnection sees: a target that starts to grow while the robot stands
still shows only in phi_dot, which alone cannot tell growth from approach, and the filter must
become unsure of both, so that the goal's uncertainty terms make the robot look (explore)
instead of settling on the first explanation. beta is reported per interconnection
(info["inflation"]).
"""

import contextlib
import contextvars

import jax
import jax.numpy as jnp
import numpy as np

from aicon_ros.core.fastmath import recip
from aicon_ros.core.gaussian import condition


_DOTS = contextvars.ContextVar("aicon_dot_products", default=False)


@contextlib.contextmanager
def dot_products():
    """While tracing inside this context, `mm` emits XLA dots. For functions that run vmapped
    over many trials (tracing.jit(fn, batched=True) sets it): there a dot is one vectorised
    kernel over the batch, while multiply-reduce loops over it element by element (base, 100
    trials x 300 steps with the world: 2.5 s -> 1.3 s). A ContextVar, so threads compiling
    other functions at the same time are not affected."""
    token = _DOTS.set(True)
    try:
        yield
    finally:
        _DOTS.reset(token)


# XLA on CPU runs every dot and LAPACK call as its own kernel (~0.5-2 us each for 5x5 matrices);
# broadcast-multiply-reduce fuses with its neighbours, which halves the time of a single step.
def mm(a, b):
    """a @ b for tiny matrices (and matrix @ vector)."""
    if _DOTS.get():
        return jnp.matmul(a, b)
    if b.ndim == 1:
        return jnp.sum(a * b[None, :], axis=1)
    return jnp.sum(a[:, :, None] * b[None, :, :], axis=1)


def take(x, idx, axis=0):
    """x[idx] along `axis` for static indices: a slice where they are contiguous (always, for
    estimators stored side by side). XLA on CPU runs a gather as its own kernel; a slice fuses
    with its neighbours."""
    idx = np.asarray(idx)
    if idx.size and np.all(np.diff(idx) == 1):
        return jax.lax.slice_in_dim(x, int(idx[0]), int(idx[-1]) + 1, axis=axis)
    return jnp.take(x, idx, axis=axis)


def embed(x, idx, n, axis=0):
    """A zero array of size n along `axis` holding x at the static indices idx (the inverse of
    `take`): a pad where they are contiguous (fuses), a scatter otherwise."""
    idx = np.asarray(idx)
    if idx.size and np.all(np.diff(idx) == 1):
        widths = [(0, 0)] * x.ndim
        widths[axis] = (int(idx[0]), n - int(idx[-1]) - 1)
        return jnp.pad(x, widths)
    shape = list(x.shape)
    shape[axis] = n
    where = [slice(None)] * x.ndim
    where[axis] = idx
    return jnp.zeros(shape, x.dtype).at[tuple(where)].set(x)


def put(x, idx, values):
    """x with x[idx] = values along axis 0 for static indices: a select of `embed`, which fuses,
    instead of a scatter kernel."""
    at = np.zeros(x.shape[0], bool)
    at[np.asarray(idx)] = True
    return jnp.where(at.reshape((-1,) + (1,) * (x.ndim - 1)), embed(values, idx, x.shape[0]), x)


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


def inv_spd(s):
    """S^-1 of a small symmetric positive definite S, computed once per update and reused by
    every product with it: m <= 3 by the adjugate (one division), up to 6 by the unrolled
    Cholesky, larger by LAPACK. On CPU each division or square root used by several consumers
    is its own XLA kernel, so re-solving S for every right-hand side cost more than the rest of
    a small update (docs/design.md, "Performance")."""
    m = s.shape[0]
    if m == 1:
        return recip(s)
    if m == 2:
        a, b, d = s[0, 0], 0.5 * (s[0, 1] + s[1, 0]), s[1, 1]
        inv_det = recip(a * d - b * b)
        return jnp.stack([jnp.stack([d, -b]), jnp.stack([-b, a])]) * inv_det
    if m == 3:
        q = 0.5 * (s + s.T)
        c00 = q[1, 1] * q[2, 2] - q[1, 2] * q[1, 2]
        c01 = q[0, 2] * q[1, 2] - q[0, 1] * q[2, 2]
        c02 = q[0, 1] * q[1, 2] - q[0, 2] * q[1, 1]
        c11 = q[0, 0] * q[2, 2] - q[0, 2] * q[0, 2]
        c12 = q[0, 1] * q[0, 2] - q[0, 0] * q[1, 2]
        c22 = q[0, 0] * q[1, 1] - q[0, 1] * q[0, 1]
        inv_det = recip(q[0, 0] * c00 + q[0, 1] * c01 + q[0, 2] * c02)
        adj = jnp.stack([jnp.stack([c00, c01, c02]), jnp.stack([c01, c11, c12]),
                         jnp.stack([c02, c12, c22])])
        return adj * inv_det
    if m > 6:
        return jnp.linalg.inv(s)
    out = solve_spd(s, jnp.eye(m, dtype=s.dtype))
    return 0.5 * (out + out.T)


def predict(mean, cov, forward, q_var, floor):
    """EKF predict of the joint state: x' = forward(x, w) at w = 0, with w the process noise
    (one entry per state, added to each estimator's own prediction, so an estimator that reads
    another's predicted state also receives that estimator's noise: the cross-covariance this
    creates is kept). P' = F_x P F_x^T + F_w diag(q_var) F_w^T, Jacobians by autodiff.
    `q_var` is the process noise variance of this step (density^2 * dt)."""
    w0 = jnp.zeros_like(mean)
    new = forward(mean, w0)
    jac_x, jac_w = jax.jacfwd(forward, argnums=(0, 1))(mean, w0)
    p = sandwich(jac_x, cov) + mm(jac_w * q_var[None, :], jac_w.T)
    return new, condition(p, floor)


def linearize_constraint(constraint, means, z, params):
    """Residual c, Jacobians H_i = dc/dx_i (tuple) and G = dc/dz at (means, z)."""

    means = tuple(means)

    def c(ms, zz):
        out = jnp.atleast_1d(constraint(ms, zz, params))
        return out, out

    # Reverse mode when the residual is smaller than the inputs (R3, R4, theta, phi: one row),
    # forward mode otherwise: the fewer passes, the fewer XLA kernels (each costs ~0.7 us on
    # CPU whatever its size; docs/design.md "Performance").
    m = jax.eval_shape(lambda: c(means, z)[0]).shape[0]
    n_in = sum(x.shape[0] for x in means) + z.shape[0]
    jac = jax.jacrev if m < n_in else jax.jacfwd
    (hs, g), res = jac(c, argnums=(0, 1), has_aux=True)(means, z)
    return res, hs, g


_STEPS = (1.0, 0.5, 0.25, 0.125)  # Gauss-Newton step lengths tried (line search)


def _damped_step(mean, idx, sizes, constraint, params, z, k, r_lin, a, s_inv, b_inv, valid):
    """mean + t * Delta with Delta = -K r_lin the Gauss-Newton step from the prior and t the
    step length of _STEPS that minimises the posterior cost
        J(t) = (t Delta)^T P^-1 (t Delta) + c(mean + t Delta)^T B^-1 c(mean + t Delta),
    B = G R G^T, where the prior term needs no inverse: it is
    t^2 r_lin^T S^-1 A S^-1 r_lin (A = H P H^T). From a broad prior a full step can leave the
    constraint's domain (phi = 2 asin(r/d) with r > d) and make things worse; a shorter one is
    then taken. The candidates are evaluated in one batch. `s_inv`, `b_inv`: S^-1 and B^-1."""
    delta = -mm(jax.lax.stop_gradient(k), r_lin)
    w = mm(s_inv, r_lin)
    prior_cost = jnp.sum(w * mm(a, w))
    steps = jnp.asarray(_STEPS)

    def cost(t):
        x = mean + t * delta
        parts, start = [], 0
        for n in sizes:
            parts.append(take(x, idx[start:start + n]))
            start += n
        c = jnp.atleast_1d(constraint(tuple(parts), z, params))
        j = t * t * prior_cost + jnp.sum(c * mm(b_inv, c))
        return jnp.where(jnp.isfinite(j), j, jnp.inf)

    costs = jax.vmap(cost)(steps)
    t = steps[jnp.argmin(costs)]
    return jnp.where(valid, mean + jax.lax.stop_gradient(t) * delta, mean)


def _linearisation_noise(constraint, mean, cov, idx, sizes, z, params):
    """1/2 tr(C_i P C_j P) over the connected states (C_i: Hessian of residual i; the
    second-order EKF's term), m x m; zero where it is not finite."""

    def c(xc):
        parts, start = [], 0
        for n in sizes:
            parts.append(xc[start:start + n])
            start += n
        return jnp.atleast_1d(constraint(tuple(parts), z, params))

    hess = jax.jacfwd(jax.jacrev(c))(take(mean, idx))  # m x nc x nc
    cp = jnp.einsum("iab,bc->iac", hess, take(take(cov, idx, 0), idx, 1))
    extra = 0.5 * jnp.einsum("iab,jba->ij", cp, cp)
    extra = 0.5 * (extra + extra.T)
    return jnp.where(jnp.all(jnp.isfinite(extra)), extra, 0.0)


def update(mean, cov, index, constraint, params, z, noise_std, valid, floor, *,
           innovation=True, gate=None, manoeuvre=None, inflation_max=0.0, iterations=1,
           persistent=None, jump_gate=None, signed=False, second_order=False,
           break_nis=None, covariance_at="last"):
    """One interconnection on the joint state.

    `index`: (joint indices of the connected estimators' states in the constraint's order,
    sizes per estimator), static. `manoeuvre`: per connected state, the manoeuvre noise std
    (innovation check above; None or gate None: no check). `persistent`: this
    interconnection's previous signed innovation statistic (below) where it exceeded the gate
    too, 0 where not; a first excess below `jump_gate` is taken for an outlier and the
    measurement is rejected (not applied), a second one in a row with the same sign, or one
    above `jump_gate` (far beyond what sensor noise produces: a kick), for a manoeuvre (None:
    every excess is a manoeuvre). Returns
    (mean, cov, applied, nis, beta, information) with `information` = H^T (G R G^T)^-1 H, the
    Fisher information this measurement carries about the joint state (zero when skipped and
    in the look-ahead), which aicon_ros.diagnosis accumulates to find unseen directions.

    innovation=False is the look-ahead: the interconnection is fed the measurement it expects,
    so c = 0 and only the covariance changes (P - U S^-1 U^T). For constraints affine in z (all
    of ours; required of any constraint, see docs/design.md) H does not depend on z, so this
    equals feeding the expected measurement explicitly (tested).

    iterations > 1: iterated EKF (Gauss-Newton on the posterior mode, relinearising the
    constraint at each new estimate). A broad prior (the first seconds of an episode: distance
    known to +-10 m) linearised at its mean gives a wrong and over-confident posterior;
    relinearising removes most of that error. `covariance_at` (static): the linearisation the
    covariance (and the reported information) uses, "last" (the last iterate's, the textbook
    IEKF) or "prior" (the prior mean's, as a one-step update's) with the iterated mean. On a
    robot whose velocity lags its commands the last iterate's covariance grew sure of a wrong
    distance (docs/design.md "Iterated EKF with a line search").

    second_order=True adds the linearisation error to the noise (module docstring).

    `break_nis` (static): the NIS per dimension that the inflation at a break leaves, at most
    the gate (None: the gate, the smallest jump that passes it). 1 explains the innovation by
    the jump (its maximum-likelihood size along the manoeuvre shape, as a GLR test's jump
    estimate).

    signed=True appends the signed normalised innovation sum_i c_i / sqrt(S_ii) / sqrt(m) (0 when
    not measured), whose correlation from tick to tick tells a sustained error (manoeuvre,
    bias: same sign) from sensor noise (no correlation); see adapt.py, noise adaptation.

    The gain is stop-gradient'ed in the mean correction: differentiating K through c would let
    gradient descent pick actions that merely make the filter *believe* it is closer to the goal
    (the authors' framework does the same). With expected measurements c is zero anyway.
    """
    idx, sizes = index
    # A constant Jacobian makes the first Gauss-Newton step exact: no iterations, no line search.
    affine = getattr(constraint, "affine_in_states", False)
    if affine:
        iterations = 1

    def lin(x):
        parts, start = [], 0
        for n in sizes:
            parts.append(take(x, idx[start:start + n]))
            start += n
        res, hs, g = linearize_constraint(constraint, parts, z, params)
        return res, jnp.concatenate(hs, axis=1), g

    res, h, g = lin(mean)
    m = res.shape[0]
    u = mm(take(cov, idx, 1), h.T)  # P H^T, N x m
    a = mm(h, take(u, idx))  # H P H^T
    a = 0.5 * (a + a.T)
    b = mm(g * noise_std**2, g.T)  # G R G^T
    b = 0.5 * (b + b.T)
    extra = None
    if innovation and second_order:
        extra = _linearisation_noise(constraint, mean, cov, idx, sizes, z, params)
        b = b + extra
    s = a + b
    # An innovation variance this small means a degenerate belief with no sensor noise: refuse.
    s_ok = jnp.all(jnp.isfinite(s)) & jnp.all(jnp.diagonal(s) > 1e-30)
    zero = jnp.zeros(())
    n = mean.shape[0]
    if not innovation:
        valid = valid & s_ok
        s = jnp.where(valid, s, jnp.eye(m))
        p = cov - mm(mm(u, inv_spd(s)), u.T)
        out = (mean, jnp.where(valid, condition(p, floor), cov), valid, zero, zero,
               jnp.zeros((n, n)))
        return out + (zero,) if signed else out
    valid = valid & s_ok & jnp.all(jnp.isfinite(res))
    # Where the update is skipped, compute on a harmless S so no NaN leaks into gradients.
    s = jnp.where(valid, s, jnp.eye(m))
    res = jnp.where(valid, res, 0.0)
    s_inv = inv_spd(s)
    nis = jnp.sum(res * mm(s_inv, res))
    sign_stat = jnp.where(valid, jnp.sum(res / jnp.sqrt(jnp.diagonal(s))) / jnp.sqrt(m), 0.0)
    beta = zero
    measured = valid  # the NIS is reported even for a rejected measurement
    if gate is not None and persistent is not None:
        # a break persists with the same sign, noise flips it (then it is another outlier)
        persistent = persistent * sign_stat > 0.0
        # outlier: a first excess is not applied
        valid = valid & ~((nis > gate) & (nis < jump_gate) & ~persistent)
    if gate is not None and manoeuvre is not None:
        qm = jnp.asarray(manoeuvre) ** 2

        def inflate(ops):
            cov, u, s, s_inv = ops
            c = mm(h * qm[None, :], h.T)  # H Q_m H^T
            tc, ts = jnp.trace(c), jnp.trace(s)
            # S + beta C has the target NIS when C is proportional to S (exact for m = 1).
            target = gate if break_nis is None else jnp.minimum(break_nis * m, gate)
            wanted = (nis / target - 1.0) * ts / jnp.where(tc > 1e-300, tc, 1.0)
            beta = jnp.where(tc > 1e-300, jnp.clip(wanted, 0.0, inflation_max), 0.0)
            cov = cov + jnp.diag(embed(beta * qm, idx, n))
            s = s + beta * c
            return beta, cov, mm(take(cov, idx, 1), h.T), s, inv_spd(s)

        # Most ticks have no excess: as a conditional their step skips the inflation's kernels
        # (under vmap both branches run; the result is the same).
        beta, cov, u, s, s_inv = jax.lax.cond(
            valid & (nis > gate), inflate, lambda ops: (zero,) + ops, (cov, u, s, s_inv))
    k = mm(u, s_inv)  # P H^T S^-1
    b_safe = jnp.where(valid, b, jnp.eye(m))
    b_inv = inv_spd(b_safe)
    if affine:
        new_mean = jnp.where(valid, mean - mm(jax.lax.stop_gradient(k), res), mean)
    else:
        new_mean = _damped_step(mean, idx, sizes, constraint, params, z, k, res, a, s_inv, b_inv,
                                valid)
    k0, u0, h0, b_inv0 = k, u, h, b_inv
    for _ in range(iterations - 1):
        # Constraint linearised at the current estimate x_i, evaluated at the prior mean:
        # c(x_i) + H_i (mean - x_i); Gauss-Newton step from the prior.
        res_i, h_i, g_i = lin(new_mean)
        r_lin = res_i + mm(h_i, take(mean - new_mean, idx))
        u_i = mm(take(cov, idx, 1), h_i.T)
        a_i = mm(h_i, take(u_i, idx))
        a_i = 0.5 * (a_i + a_i.T)
        b_i = mm(g_i * noise_std**2, g_i.T)
        b_i = 0.5 * (b_i + b_i.T)
        if extra is not None:  # the second-order term of the prior's linearisation
            b_i = b_i + extra
        s_i = a_i + b_i
        good = (valid & jnp.all(jnp.isfinite(r_lin)) & jnp.all(jnp.isfinite(s_i))
                & jnp.all(jnp.diagonal(s_i) > 1e-30))
        s_i = jnp.where(good, s_i, jnp.eye(m))
        s_i_inv = inv_spd(s_i)
        b_i_inv = inv_spd(jnp.where(good, b_i, jnp.eye(m)))
        k_i = mm(jnp.where(good, u_i, 0.0), s_i_inv)
        cand = _damped_step(mean, idx, sizes, constraint, params, z, k_i,
                            jnp.where(good, r_lin, 0.0), a_i, s_i_inv, b_i_inv, good)
        good = good & jnp.all(jnp.isfinite(cand))
        new_mean = jnp.where(good, cand, new_mean)
        h = jnp.where(good, h_i, h)
        u = jnp.where(good, u_i, u)
        k = jnp.where(good, k_i, k)
        b_inv = jnp.where(good, b_i_inv, b_inv)
    if covariance_at == "prior":
        k, u, h, b_inv = k0, u0, h0, b_inv0
    h_full = embed(h, idx, n, axis=1)
    # P - K S K^T = P - K U^T with K = U S^-1 of that linearisation: the Joseph form's
    # value for this (optimal) gain, in one product instead of four (condition symmetrises it)
    p = condition(cov - mm(k, u.T), floor)
    ok = valid & jnp.all(jnp.isfinite(new_mean))
    information = jnp.where(ok, mm(h_full.T, mm(b_inv, h_full)), 0.0)
    out = (jnp.where(ok, new_mean, mean), jnp.where(ok, p, cov), ok,
           jnp.where(measured, nis, 0.0), beta, information)
    return out + (sign_stat,) if signed else out
