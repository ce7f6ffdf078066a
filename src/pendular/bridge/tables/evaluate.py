"""The interpolant's numba kernels: stencil sums, the theta map, the S* weights, point evaluation.

Shared by the lookups (:mod:`pendular.bridge.tables.lookups`): input checks, the
mapped theta coordinate, p_hat and c_hat at a point (with or without their
derivatives), the S* field, and the test for the exact band (:func:`_needs_exact`).
"""

from __future__ import annotations

import math

import numpy as np

from pendular._jit import jit
from pendular.bridge._interp import dweights, stencil, weights
from pendular.bridge.tables.spec import _P_INF, _R_TOL, _TWO_PI_INV, _X_TOL, STATUS_OK, STATUS_RUPTURED, \
    STATUS_S_RANGE, STATUS_THETA_RANGE, STATUS_V_RANGE

# The stencil sums are unrolled by hand: indexing a weight tuple with a loop
# variable makes numba spill it to memory, which costs several times the arithmetic.

@jit
def _r2(a, i, k, w):
    return w[0] * a[i, k] + w[1] * a[i, k + 1] + w[2] * a[i, k + 2] + w[3] * a[i, k + 3]


@jit
def _r3(a, i, j, k, w):
    return w[0] * a[i, j, k] + w[1] * a[i, j, k + 1] + w[2] * a[i, j, k + 2] + w[3] * a[i, j, k + 3]


@jit
def _d4(w, r0, r1, r2, r3):
    return w[0] * r0 + w[1] * r1 + w[2] * r2 + w[3] * r3


@jit
def _sum2(a, ix, wx, dwx, it, wt, dwt):
    """Value, d/du_x, d/du_t, d2/du_x du_t of the 2-D stencil sum over ``a[ix:ix+4, it:it+4]``."""
    r0 = _r2(a, ix, it, wt)
    r1 = _r2(a, ix + 1, it, wt)
    r2 = _r2(a, ix + 2, it, wt)
    r3 = _r2(a, ix + 3, it, wt)
    s0 = _r2(a, ix, it, dwt)
    s1 = _r2(a, ix + 1, it, dwt)
    s2 = _r2(a, ix + 2, it, dwt)
    s3 = _r2(a, ix + 3, it, dwt)
    return (_d4(wx, r0, r1, r2, r3), _d4(dwx, r0, r1, r2, r3),
            _d4(wx, s0, s1, s2, s3), _d4(dwx, s0, s1, s2, s3))


@jit
def _sum2v(a, ix, wx, it, wt):
    """Value of the 2-D stencil sum (fast path, no derivatives)."""
    return _d4(wx, _r2(a, ix, it, wt), _r2(a, ix + 1, it, wt), _r2(a, ix + 2, it, wt), _r2(a, ix + 3, it, wt))


@jit
def _plane(a, i, iq, wq, dwq, it, wt, dwt):
    """Sums over (q, theta) at x-node i: (value, d/du_q, d/du_t)."""
    r0 = _r3(a, i, iq, it, wt)
    r1 = _r3(a, i, iq + 1, it, wt)
    r2 = _r3(a, i, iq + 2, it, wt)
    r3 = _r3(a, i, iq + 3, it, wt)
    s0 = _r3(a, i, iq, it, dwt)
    s1 = _r3(a, i, iq + 1, it, dwt)
    s2 = _r3(a, i, iq + 2, it, dwt)
    s3 = _r3(a, i, iq + 3, it, dwt)
    return _d4(wq, r0, r1, r2, r3), _d4(dwq, r0, r1, r2, r3), _d4(wq, s0, s1, s2, s3)


@jit
def _plane_v(a, i, iq, wq, it, wt):
    return _d4(wq, _r3(a, i, iq, it, wt), _r3(a, i, iq + 1, it, wt), _r3(a, i, iq + 2, it, wt),
               _r3(a, i, iq + 3, it, wt))


@jit
def _sum3v(a, ix, wx, iq, wq, it, wt):
    """Value of the 3-D stencil sum (no derivatives)."""
    return _d4(wx, _plane_v(a, ix, iq, wq, it, wt), _plane_v(a, ix + 1, iq, wq, it, wt),
               _plane_v(a, ix + 2, iq, wq, it, wt), _plane_v(a, ix + 3, iq, wq, it, wt))


@jit
def _sum3(a, ix, wx, dwx, iq, wq, dwq, it, wt, dwt):
    """Value and the three partial derivatives (in local units) of the 3-D stencil sum."""
    v0, q0, t0 = _plane(a, ix, iq, wq, dwq, it, wt, dwt)
    v1, q1, t1 = _plane(a, ix + 1, iq, wq, dwq, it, wt, dwt)
    v2, q2, t2 = _plane(a, ix + 2, iq, wq, dwq, it, wt, dwt)
    v3, q3, t3 = _plane(a, ix + 3, iq, wq, dwq, it, wt, dwt)
    return (_d4(wx, v0, v1, v2, v3), _d4(dwx, v0, v1, v2, v3),
            _d4(wx, q0, q1, q2, q3), _d4(wx, t0, t1, t2, t3))


@jit
def _tmap(tab, theta):
    """Mapped theta coordinate phi(theta) [rad] (nodes uniform in phi) and dphi/dtheta.

    t = (theta - t0)/W = (1 - m) v + m v^2 (W = t_max - t0, m = ``tab.tm``), solved for
    v in closed form, then phi = t0 + W (1 + (y + a y^3)/(1 + a))/2, y = 2 v - 1
    (a = ``tab.tk``). t is a polynomial of v, so the quadratic adds no singularity to a
    function smooth in theta (v(phi), the cubic's inverse, is analytic with its
    nearest complex singularity at y = +-i/sqrt(3a)). The quadratic makes the nodes 1/(1 - m)
    times denser at theta = t0 than at 1/(1 + m) at t_max: close to rupture P(theta)
    has structure on a scale of a few degrees above theta = 0 (P - P(0) ~ theta^k
    with k drifting from 2 at 0.25 deg to 1.65 at 8 deg). The cubic puts the nodes
    closer together at both ends by 1 + 3a relative to the middle (the end of the
    symmetric family at large theta varies fastest). a = m = 0 is the uniform axis phi = theta. Only a square
    root and polynomials, no transcendental function: the S = 0 loops stay
    vectorisable (an exp here cost 40 % of their throughput).
    """
    w = tab.t_max - tab.t0
    t = (theta - tab.t0) / w
    m = tab.tm
    r = 1.0 - m
    d = math.sqrt(r * r + 4.0 * m * t)
    # root of m v^2 + r v - t = 0; (d - r)/(2m) cancels at small t, but only to an absolute
    # error ~ 1e-16 in v (what the stencil sees), and 0.5/m is loop-invariant (hoisted),
    # where the cancellation-free 2 t/(r + d) puts a division on every lookup
    v = (d - r) * (0.5 / m) if m > 0.0 else t
    y = 2.0 * v - 1.0
    c = 1.0 / (1.0 + tab.tk)
    return (tab.t0 + 0.5 * w * (1.0 + (y + tab.tk * y * y * y) * c),
            (1.0 + 3.0 * tab.tk * y * y) * c / d)


@jit
def _swx_consts(hx):
    """Loop invariants of :func:`_swx` for x-step ``hx``: (c = hx/3, rho, rho^2, rho^3, 1/den_0..3)."""
    c = hx / 3.0
    r1 = math.exp(c)
    r2 = r1 * r1
    r3 = r2 * r1
    d0 = 1.0 / ((1.0 - r1) * (1.0 - r2) * (1.0 - r3))
    d1 = 1.0 / ((r1 - 1.0) * (r1 - r2) * (r1 - r3))
    d2 = 1.0 / ((r2 - 1.0) * (r2 - r1) * (r2 - r3))
    d3 = 1.0 / ((r3 - 1.0) * (r3 - r1) * (r3 - r2))
    return c, r1, r2, r3, d0, d1, d2, d3


@jit
def _swx_w(k, z):
    """The four weights of :func:`_swx` at z = exp(c ux), from the constants ``k`` of :func:`_swx_consts`."""
    _, r1, r2, r3, d0, d1, d2, d3 = k
    a0 = z - 1.0
    a1 = z - r1
    a2 = z - r2
    a3 = z - r3
    return (a1 * a2 * a3 * d0, a0 * a2 * a3 * d1, a0 * a1 * a3 * d2, a0 * a1 * a2 * d3)


@jit
def _swx(hx, ux):
    """x-weights of the S* field: cubic Lagrange in z = V^(1/3) on the stencil's 4 x-nodes.

    ``ux`` is the local coordinate of :func:`stencil` (x = ln V, step ``hx``); returns
    the four weights and their d/du. s_hat = S*/V^(1/3) is close to a low-order
    polynomial in V^(1/3) (the small-bridge expansion), not in ln V: in z its
    interpolation error is 10 - 70 times smaller at V > 1e-2, and near the fold an
    error d in S* costs ~sqrt(d) in P. Nodes are z = rho^k (k = 0..3, rho = e^(hx/3))
    relative to the first; the denominators are loop-invariant (:func:`_swx_consts`).
    """
    k = _swx_consts(hx)
    c = k[0]
    z = math.exp(c * ux)
    a0 = z - 1.0
    a1 = z - k[1]
    a2 = z - k[2]
    a3 = z - k[3]
    d0, d1, d2, d3 = k[4], k[5], k[6], k[7]
    zu = c * z  # dz/du
    return (_swx_w(k, z),
            ((a2 * a3 + a1 * a3 + a1 * a2) * zu * d0, (a2 * a3 + a0 * a3 + a0 * a2) * zu * d1,
             (a1 * a3 + a0 * a3 + a0 * a1) * zu * d2, (a1 * a2 + a0 * a2 + a0 * a1) * zu * d3))


@jit
def _check_inputs(tab, V, S, theta):
    """Status of (V, S, theta) before any lookup; NaN fails every comparison."""
    if not (V > 0.0) or not (V < np.inf):
        return STATUS_V_RANGE
    if not (S >= 0.0) or not (S < np.inf):
        return STATUS_S_RANGE
    if not (theta >= tab.t0) or not (theta <= tab.t_max):
        return STATUS_THETA_RANGE
    x = math.log(V)
    slack = _X_TOL * (1.0 + abs(tab.x_max))
    if x > tab.x_max + slack:
        return STATUS_V_RANGE
    if x < tab.x0 - slack and S != 0.0:
        return STATUS_V_RANGE
    return STATUS_OK


@jit
def _s0_eval(tab, x, theta):
    """S = 0: (p_hat, c_hat, dp/dx, dc/dx, dp/dtheta, dc/dtheta), small-V continuation below x0."""
    nx = tab.p0.shape[0]
    nt = tab.p0.shape[1]
    ph, ph_t = _tmap(tab, theta)
    it, ut = stencil(ph, tab.t0, tab.ht, nt)
    wt = weights(ut)
    dwt = dweights(ut)
    xe = x if x > tab.x0 else tab.x0
    ix, ux = stencil(xe, tab.x0, tab.hx, nx)
    wx = weights(ux)
    dwx = dweights(ux)
    pv, px, pt, pxt = _sum2(tab.p0, ix, wx, dwx, it, wt, dwt)
    bv, bx, bt, bxt = _sum2(tab.b0, ix, wx, dwx, it, wt, dwt)
    px /= tab.hx
    bx /= tab.hx
    pt *= ph_t / tab.ht
    bt *= ph_t / tab.ht
    if x >= tab.x0:
        return pv, bv, px, bx, pt, bt
    pxt *= ph_t / (tab.hx * tab.ht)
    bxt *= ph_t / (tab.hx * tab.ht)
    # y = y_inf + c1 e + c2 e^2 with e = (V/V_min)^(1/4): value and slope matched at V_min.
    e = math.exp(0.25 * (x - tab.x0))
    c = math.cos(theta)
    sn = math.sin(theta)
    p_inf = -c * _P_INF
    p_inf_t = sn * _P_INF
    dp = pv - p_inf
    c2p = 4.0 * px - dp
    c1p = 2.0 * dp - 4.0 * px
    dp_t = pt - p_inf_t
    c2p_t = 4.0 * pxt - dp_t
    c1p_t = 2.0 * dp_t - 4.0 * pxt
    e2 = e * e
    # beta = beta_ref (1 + V^(1/4) c_hat): the same two-term series means c_hat linear in e
    return (p_inf + c1p * e + c2p * e2, bv + 4.0 * bx * (e - 1.0),
            0.25 * c1p * e + 0.5 * c2p * e2, bx * e,
            p_inf_t + c1p_t * e + c2p_t * e2, bt + 4.0 * bxt * (e - 1.0))


@jit
def _sstar_eval(tab, x, theta):
    """(s_hat, ds_hat/dx, ds_hat/dtheta) with s_hat = S*/V^(1/3); x inside the table."""
    nx = tab.s.shape[0]
    nt = tab.s.shape[1]
    ix, ux = stencil(x, tab.x0, tab.hxs, nx)
    ph, ph_t = _tmap(tab, theta)
    it, ut = stencil(ph, tab.t0, tab.hts, nt)
    wsx, dwsx = _swx(tab.hxs, ux)
    v, vx, vt, _ = _sum2(tab.s, ix, wsx, dwsx, it, weights(ut), dweights(ut))
    return v, vx / tab.hxs, vt * ph_t / tab.hts


@jit
def _sstar_value(tab, x, ph):
    """s_hat = S*/V^(1/3) only, at x inside the table and mapped theta coordinate ph (its own
    stencils: S* lives on a finer grid than p, b)."""
    swc = _swx_consts(tab.hxs)
    ix, ux = stencil(x, tab.x0, tab.hxs, tab.s.shape[0])
    it, ut = stencil(ph, tab.t0, tab.hts, tab.s.shape[1])
    return _sum2v(tab.s, ix, _swx_w(swc, math.exp(swc[0] * ux)), it, weights(ut))


@jit
def _eval(tab, x, S, theta):
    """General point: (status, p_hat, c_hat, dp/dx, dc/dx, dp/dtheta, dc/dtheta), derivatives at fixed S."""
    if S == 0.0:
        pv, bv, px, bx, pt, bt = _s0_eval(tab, x, theta)
        return STATUS_OK, pv, bv, px, bx, pt, bt
    sh, sh_x, sh_t = _sstar_eval(tab, x, theta)
    # q(S; x, theta) and its derivatives, module docstring for the mapping.
    ex = math.exp(-0.5 * x)
    sig = S * ex
    T = math.log1p(sig)
    T_x = -0.5 * sig / (1.0 + sig)
    sig_s = sh * math.exp(x / 3.0) * ex
    T_s = math.log1p(sig_s)
    T_s_x = sig_s * (sh_x / sh - 1.0 / 6.0) / (1.0 + sig_s)
    T_s_t = sig_s * (sh_t / sh) / (1.0 + sig_s)
    r = T / T_s
    if r > 1.0:
        # S == S* evaluates to r = 1 + O(eps) from round-off: accept that much
        if r > 1.0 + _R_TOL:
            return STATUS_RUPTURED, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        r = 1.0
    w = math.sqrt(1.0 - r)
    q = 1.0 - w
    wd = w if w > 1e-12 else 1e-12  # dq/dS is infinite at the fold itself; keep it finite
    q_x = (T_x - r * T_s_x) / T_s / (2.0 * wd)
    q_t = -r * T_s_t / T_s / (2.0 * wd)
    nx = tab.p.shape[0]
    nq = tab.p.shape[1]
    nt = tab.p.shape[2]
    ix, ux = stencil(x, tab.x0, tab.hx, nx)
    iq, uq = stencil(q, 0.0, tab.hq, nq)
    ph, ph_t = _tmap(tab, theta)
    it, ut = stencil(ph, tab.t0, tab.ht, nt)
    wx = weights(ux)
    dwx = dweights(ux)
    wq = weights(uq)
    dwq = dweights(uq)
    wt = weights(ut)
    dwt = dweights(ut)
    pv, px, pq, pt = _sum3(tab.p, ix, wx, dwx, iq, wq, dwq, it, wt, dwt)
    bv, bx, bq, bt = _sum3(tab.b, ix, wx, dwx, iq, wq, dwq, it, wt, dwt)
    px /= tab.hx
    bx /= tab.hx
    pq /= tab.hq
    bq /= tab.hq
    pt *= ph_t / tab.ht
    bt *= ph_t / tab.ht
    return STATUS_OK, pv, bv, px + pq * q_x, bx + bq * q_x, pt + pq * q_t, bt + bq * q_t


@jit
def _eval_values(tab, x, S, theta):
    """(status, p_hat, c_hat) only; the S = 0 inside-table case is the 16-point fast path."""
    if S == 0.0 and x >= tab.x0:
        nx = tab.p0.shape[0]
        nt = tab.p0.shape[1]
        ix, ux = stencil(x, tab.x0, tab.hx, nx)
        ph, _ = _tmap(tab, theta)
        it, ut = stencil(ph, tab.t0, tab.ht, nt)
        wx = weights(ux)
        wt = weights(ut)
        return STATUS_OK, _sum2v(tab.p0, ix, wx, it, wt), _sum2v(tab.b0, ix, wx, it, wt)
    if S == 0.0:
        st, pv, bv, _, _, _, _ = _eval(tab, x, S, theta)  # small-volume continuation
        return st, pv, bv
    # general S without derivatives (the same interpolant as _eval, a third of the work)
    nx = tab.p.shape[0]
    nq = tab.p.shape[1]
    nt = tab.p.shape[2]
    ix, ux = stencil(x, tab.x0, tab.hx, nx)
    ph, _ = _tmap(tab, theta)
    it, ut = stencil(ph, tab.t0, tab.ht, nt)
    wx = weights(ux)
    wt = weights(ut)
    sh = _sstar_value(tab, x, ph)
    ex = math.exp(-0.5 * x)
    r = math.log1p(S * ex) / math.log1p(sh * math.exp(x / 3.0) * ex)
    if r > 1.0:
        if r > 1.0 + _R_TOL:
            return STATUS_RUPTURED, 0.0, 0.0
        r = 1.0
    q = 1.0 - math.sqrt(1.0 - r)
    iq, uq = stencil(q, 0.0, tab.hq, nq)
    wq = weights(uq)
    return STATUS_OK, _sum3v(tab.p, ix, wx, iq, wq, it, wt), _sum3v(tab.b, ix, wx, iq, wq, it, wt)


@jit
def _beta_ref(V, S):
    """theta-free small-bridge filling angle [rad]: r^2 = sqrt(S^2 + 2V/pi) - S (cancellation-free form)."""
    a = _TWO_PI_INV * V
    return math.sqrt(a / (math.sqrt(S * S + a) + S))


@jit
def _pscale(V, S):
    """D = sqrt(S^2 + 2V/pi) [R]: -2 cos(theta)/D is the thin-gap small-bridge pressure."""
    return math.sqrt(S * S + _TWO_PI_INV * V)


@jit
def _dln_beta_ref_dx(V, S):
    """d ln(beta_ref)/d ln V at fixed S (1/4 at S = 0)."""
    a = _TWO_PI_INV * V
    d = math.sqrt(S * S + a)
    r2 = a / (d + S)
    return 0.5 * (1.0 - 0.5 * r2 / d)


@jit
def _in_band(tab, x, ph):
    """Whether (x = ln V, phi = mapped theta) lies in the exact band around the branch crossing.

    Along theta_c(V) the rupture gap S*(V, theta) jumps (the stable branch switches
    between two branches that cross there, see ``profile._fold``), so P at fixed q
    is discontinuous in theta and no smooth interpolant reaches the table's
    accuracy within a few cells of it. The band is where any interpolation stencil
    touches the crossing, widened by ``TableSpec.band_margin_deg`` (``_crossing_band``).
    """
    n = tab.band_lo.shape[0]
    if n == 0:
        return False
    c = int((x - tab.x0) / tab.hx)
    if c < 0:
        c = 0
    if c > n - 1:
        c = n - 1
    return tab.band_lo[c] <= ph <= tab.band_hi[c]


@jit
def _needs_exact(tab, x, S, theta):
    """Whether a lookup at S > 0 goes to the exact solver: inside the band around the branch
    crossing, or (tables with ``q_exact`` < 1) within the fold layer q > q_exact, or beyond
    the tabulated S* (so that the exact solver decides rupture there as well)."""
    if not (S > 0.0):
        return False
    ph = _tmap(tab, theta)[0]
    if _in_band(tab, x, ph):
        return True
    if tab.r_exact > 1.0:
        return False
    xe = x if x > tab.x0 else tab.x0
    ex = math.exp(-0.5 * xe)
    r = math.log1p(S * ex) / math.log1p(_sstar_value(tab, xe, ph) * math.exp(xe / 3.0) * ex)
    return r > tab.r_exact
