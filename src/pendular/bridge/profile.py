"""Numba core of the exact Young-Laplace solver: arc-length shooting between two equal spheres.

Geometry (lengths in units of the sphere radius R = 1): sphere centres at
z = +-(1 + S/2), mid-plane z = 0, the bridge is mirror-symmetric about the
mid-plane, so only the upper half is integrated.  The meridian is written in arc
length s with the tangent angle a measured from the z axis:

    dz/ds = cos a,   dr/ds = sin a,   da/ds = cos(a)/r - P,   dI/ds = pi r^2 cos a

starting at the mid-plane (z, r, a, I) = (0, r0, 0, 0).  P = k1 + k2 is the
capillary pressure in gamma/R (cylinder of radius c: P = 1/c; catenoid: P = 0;
concave small bridges: P < 0).  The integration stops where the meridian meets
the sphere r^2 + (z - zc)^2 = 1, zc = 1 + S/2; there the filling angle is
beta = atan2(r, zc - z) and the contact angle theta (through the liquid) is
theta = pi/2 - beta - a.  The volume of the whole bridge is
V = 2 (I - V_cap),  V_cap = pi h^2 (3 - h)/3,  h = 1 - cos beta.

The integrator is the explicit Dormand-Prince 8(5,3) pair (DOP853, Hairer,
Norsett & Wanner, Solving ODEs I, 2nd ed., Springer 1993, sec. II.10) with the
error estimator of that code, written as a numba kernel.  The variational
equations for d(state)/d(r0) and d(state)/d(P) are integrated alongside, so every
shot also yields the exact Jacobian of (theta, beta, V) with respect to
(r0, P, S); the contact event is located by Newton iteration on single DOP853
steps from the last accepted point (no interpolation error).  Tolerances are
scaled with the bridge size (lengths by min(r0, 1/|P|), the volume integral by
V), so tiny bridges (V ~ 1e-10 at S = 0) are as accurate, relatively, as big ones.

Solvers on top of the shot (damped Newton iterations with this exact Jacobian):
sliding (V, S, theta -> r0, P), pinned (V, S, beta -> r0, P), and the
rupture gap S*(V, theta): the end of the stable constant-volume sliding family,
followed from S = 0 by pseudo-arclength continuation in (r0, P, S) up to the
first zero of det d(angle, volume)/d(r0, P) (the fold; see :func:`_fold`);
and, from a nearby fold point, the same fold by Newton iteration on the extended
system (:func:`fold_from_nb`, which fills the table's S* grid along theta).
Small contact angles (theta < THETA_SWITCH) stop the sliding shot on the
tangent-angle event and pinned shots stop on the ray at the filling angle, so
that a nearly tangential contact (theta -> 0) stays well conditioned.

Kernels return a float64 array ``out = [status, P, beta, theta, r_neck, force, V]``
(see docs/DESIGN.md, "Exact solver core"); status 0 is success and then every
entry is finite.
"""

import math

import numpy as np

from pendular._jit import jit

SOLVER_VERSION = "4"
"""Changes whenever a change in this module can change solver output (table cache key)."""

TOL = 1e-11
"""Default local error tolerance of the ODE integration (scaled, see module docstring)."""

# Status codes of ``out[0]``.
OK = 0
NOT_CONVERGED = 1
BEYOND_RUPTURE = 2
BAD_INPUT = 3
UNSTABLE_BRANCH = 4

# Layout of the shot result array (internal).
_R_STATUS, _R_BETA, _R_A, _R_V, _R_Z, _R_R = 0, 1, 2, 3, 4, 5
_R_DANG = 6    # 6, 7, 8: d(a + beta)/d(r0, P, S)
_R_DBETA = 9   # 9, 10, 11: dbeta/d(r0, P, S)
_R_DV = 12     # 12, 13, 14: dV/d(r0, P, S)
_R_DRIFT = 15  # first-integral drift, relative
_R_S = 16      # arc length of the half profile
_R_G = 17      # G = g/2 at the event (signed gap to the sphere; 0 for the sphere event)
_R_DG = 18     # 18, 19, 20: dG/d(r0, P, S)
_R_NSTEP = 21  # accepted + rejected integration steps (diagnostic)
_R_NEV = 22    # iterations of the event location (diagnostic)
_R_N = 23
_NY = 12
_HALF_PI = 0.5 * math.pi
_A_MAX = 0.95 * math.pi
_MAX_STEPS = 400  # a bridge profile takes 3-60 steps; more means a wandering trial profile

# DOP853 tableau, 12 stages (values as in scipy.integrate._ivp.dop853_coefficients,
# from Hairer's dop853.f).  Rows of _A above the diagonal are zero.
_C = np.array([0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0])
_B = np.array([0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259])
_E3 = np.array([-0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034, 0.02265179219836082])
_E5 = np.array([0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502, 1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571, -0.022355307863886294])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.05260015195876773, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0197250569845379, 0.0591751709536137, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.02958758547680685, 0.0, 0.08876275643042054, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402, 0.008273789163814023, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671, 20.154067550477894, -43.48988418106996, 0.0, 0.0, 0.0, 0.0],
    [0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627, 0.0, 0.0, 0.0],
    [-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196, 0.0, 0.0],
    [2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636, 0.0]])


@jit
def _rhs(y, P, f):
    """Right-hand side of the meridian ODE and of its variational equations (12 components)."""
    r = y[1]
    a = y[2]
    ca = math.cos(a)
    sa = math.sin(a)
    f[0] = ca
    f[1] = sa
    f[2] = ca / r - P
    f[3] = math.pi * r * r * ca
    # Jacobian entries of (z, r, a, I)' with respect to (r, a); z and I do not feed back.
    j_ar = -ca / (r * r)
    j_aa = -sa / r
    j_ir = 2.0 * math.pi * r * ca
    j_ia = -math.pi * r * r * sa
    for k in (4, 8):
        yr = y[k + 1]
        ya = y[k + 2]
        f[k] = -sa * ya
        f[k + 1] = ca * ya
        f[k + 2] = j_ar * yr + j_aa * ya
        f[k + 3] = j_ir * yr + j_ia * ya
    f[10] -= 1.0  # d/dP of da/ds


@jit
def _step(y, k0, h, P, K, ytmp, ynew):
    """One DOP853 step of size h from y (k0 = f(y)); fills the stages K (12 x 12) and ynew."""
    for j in range(_NY):
        K[0, j] = k0[j]
    for i in range(1, 12):
        for j in range(_NY):
            acc = 0.0
            for m in range(i):
                acc += _A[i, m] * K[m, j]
            ytmp[j] = y[j] + h * acc
        _rhs(ytmp, P, K[i])
    for j in range(_NY):
        acc = 0.0
        for m in range(12):
            acc += _B[m] * K[m, j]
        ynew[j] = y[j] + h * acc


@jit
def _err_norm(K, h, scale):
    """DOP853 error estimate (Hairer's combination of the 5th and 3rd order estimators).

    Only the geometric state (z, r, a, I) enters; scale holds the absolute tolerances.
    """
    e5 = 0.0
    e3 = 0.0
    for j in range(4):
        s5 = 0.0
        s3 = 0.0
        for m in range(12):
            s5 += _E5[m] * K[m, j]
            s3 += _E3[m] * K[m, j]
        e5 += (s5 / scale[j]) ** 2
        e3 += (s3 / scale[j]) ** 2
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * 4.0)


@jit
def _event_fn(event, z, r, a, P, S, target):
    """Event function along the meridian and its arc-length derivative.

    event 0: the sphere, g = r^2 + (zc - z)^2 - 1 (written without cancellation);
    event 1: the tangent angle, psi = a + beta(z, r) - target, beta = atan2(r, zc - z);
    event 2: the polar angle seen from the sphere centre, chi = beta(z, r) - target.
    """
    w = 1.0 + 0.5 * S - z
    ca = math.cos(a)
    sa = math.sin(a)
    if event == 0:
        u = 0.5 * S - z
        return r * r + u * (2.0 + u), 2.0 * r * sa - 2.0 * w * ca
    rw2 = r * r + w * w
    if event == 2:
        return math.atan2(r, w) - target, (r * ca + w * sa) / rw2
    return a + math.atan2(r, w) - target, ca / r - P + (r * ca + w * sa) / rw2


@jit
def shoot(r0, P, S, tol, Ls, Vs, res, event=0, target=0.0):
    """Integrate the half meridian from the mid-plane to an event and differentiate the result.

    r0: mid-plane radius [R]; P: capillary pressure [gamma/R]; S: gap [R];
    tol: local error tolerance; Ls [R] and Vs [R^3]: length and volume scales of
    the error norm.  event 0 stops on the sphere (the contact line); event 1 stops
    where the tangent makes the angle ``target`` = pi/2 - theta with the sphere's
    meridian direction seen from its centre (a + beta = target), which stays
    transversal when the solution touches the sphere tangentially (theta -> 0);
    event 2 stops on the ray at polar angle beta = ``target`` from the sphere centre.
    res (float64, length _R_N) receives status (0 ok, 1 the profile reached the
    axis, 2 it turned back (|a| >= 0.95 pi), 3 too long, 4 step-size underflow,
    5 a non-finite result), beta, the tangent angle a, V = 2 (I - V_cap(beta)),
    z and r at the event, the derivatives of a + beta, beta and V with respect to
    (r0, P, S), the relative drift of the first integral r cos a - P r^2/2, the
    half arc length, and G = g/2 (signed distance-like gap to the sphere, zero for
    event 0) with its derivatives.
    """
    for i in range(_R_N):
        res[i] = 0.0
    y = np.zeros(_NY)
    ynew = np.empty(_NY)
    ytmp = np.empty(_NY)
    yev = np.empty(_NY)
    k0 = np.empty(_NY)
    K = np.empty((12, _NY))
    scale = np.empty(4)
    scale[0] = tol * Ls
    scale[1] = tol * Ls
    scale[2] = tol
    scale[3] = tol * Vs
    y[1] = r0
    y[5] = 1.0  # dr/dr0 at s = 0
    _rhs(y, P, k0)
    # The step cap keeps a step from jumping over a grazing double crossing of the sphere.
    hmax = 0.5 * r0
    if P != 0.0 and 0.5 / abs(P) < hmax:
        hmax = 0.5 / abs(P)
    h = 0.05 * min(Ls, hmax)
    smax = 2.5 + S  # a half meridian of any bridge in the domain is shorter than S/2 + pi/2
    s = 0.0
    g, _d = _event_fn(event, 0.0, r0, 0.0, P, S, target)
    if event != 0 and g >= 0.0:
        res[_R_STATUS] = 2  # the angle condition already holds at the mid-plane: no such profile
        return
    gsign = 1.0 if event == 0 else -1.0  # the event function starts positive (0) / negative (1, 2)
    g *= gsign
    found = False
    nstep = 0
    for _ in range(_MAX_STEPS):
        nstep += 1
        _step(y, k0, h, P, K, ytmp, ynew)
        err = _err_norm(K, h, scale)
        if not (err <= 1.0):  # also catches NaN from r <= 0 inside a stage
            if err == err and err < 1e300:
                h *= max(0.2, 0.9 * err ** (-0.125))
            else:
                h *= 0.2
            if h < 1e-13 * Ls:
                res[_R_STATUS] = 4
                return
            continue
        gnew, _d = _event_fn(event, ynew[0], ynew[1], ynew[2], P, S, target)
        gnew *= gsign
        if gnew <= 0.0:
            found = True
            break
        if ynew[1] <= 0.0:
            res[_R_STATUS] = 1
            return
        # The meridian may turn past pi/2 for iterates far from a solution; it still meets the
        # sphere and the residuals stay smooth, so only a nearly reversed tangent is an error.
        if abs(ynew[2]) >= _A_MAX:
            res[_R_STATUS] = 2
            return
        # Past the sphere's equator or far outside it: this profile cannot make a bridge.
        if ynew[0] > 1.0 + 0.5 * S or ynew[1] > 2.0:
            res[_R_STATUS] = 3
            return
        s += h
        for j in range(_NY):
            y[j] = ynew[j]
        g = gnew
        _rhs(y, P, k0)
        if s > smax:
            res[_R_STATUS] = 3
            return
        fac = 10.0 if err == 0.0 else min(10.0, max(0.2, 0.9 * err ** (-0.125)))
        h = min(h * fac, hmax)
    if not found:
        res[_R_STATUS] = 3
        return
    # Event: Newton on the length tau of a single step from y, safeguarded by bisection.
    lo = 0.0
    hi = h
    tau = h * g / (g - gnew)
    nev = 0
    for _ in range(60):
        nev += 1
        _step(y, k0, tau, P, K, ytmp, yev)
        gt, dg = _event_fn(event, yev[0], yev[1], yev[2], P, S, target)
        gt *= gsign
        dg *= gsign
        if gt > 0.0:
            lo = tau
        else:
            hi = tau
        tn = tau - gt / dg if dg != 0.0 else 0.5 * (lo + hi)
        if not (lo < tn < hi):
            tn = 0.5 * (lo + hi)
        if abs(tn - tau) <= 1e-15 * (s + tau) + 1e-16 * Ls or hi - lo <= 1e-15 * (s + tau):
            break
        tau = tn
    s += tau
    z = yev[0]
    r = yev[1]
    a = yev[2]
    if r <= 0.0 or abs(a) >= _A_MAX:
        res[_R_STATUS] = 2
        return
    fc = ytmp  # reuse as f(event point)
    _rhs(yev, P, fc)
    w = 1.0 + 0.5 * S - z
    rw2 = r * r + w * w
    # gradient of the event function in (z, r, a) and its partial derivative in S
    if event == 0:
        ez = -2.0 * w
        er = 2.0 * r
        ea = 0.0
        es = w
    else:
        ez = r / rw2
        er = w / rw2
        ea = 1.0 if event == 1 else 0.0
        es = -0.5 * r / rw2
    edot = ez * fc[0] + er * fc[1] + ea * fc[2]
    if edot == 0.0:
        res[_R_STATUS] = 5
        return
    beta = math.atan2(r, w)
    hcap = 2.0 * math.sin(0.5 * beta) ** 2
    cap = math.pi * hcap * hcap * (3.0 - hcap) / 3.0
    dcap = math.pi * hcap * (2.0 - hcap) * math.sin(beta)
    res[_R_BETA] = beta
    res[_R_A] = a
    res[_R_V] = 2.0 * (yev[3] - cap)
    res[_R_Z] = z
    res[_R_R] = r
    u = 0.5 * S - z
    res[_R_G] = 0.5 * (r * r + u * (2.0 + u))
    for p in range(3):
        if p < 2:
            k = 4 + 4 * p
            dsdp = -(ez * yev[k] + er * yev[k + 1] + ea * yev[k + 2]) / edot
            dz = yev[k] + fc[0] * dsdp
            dr = yev[k + 1] + fc[1] * dsdp
            da = yev[k + 2] + fc[2] * dsdp
            di = yev[k + 3] + fc[3] * dsdp
            dw = -dz
            dgp = 0.0
        else:  # S moves only the sphere
            dsdp = -es / edot
            dz = fc[0] * dsdp
            dr = fc[1] * dsdp
            da = fc[2] * dsdp
            di = fc[3] * dsdp
            dw = 0.5 - dz
            dgp = w  # partial of g in S at a fixed point
        db = (w * dr - r * dw) / rw2
        res[_R_DANG + p] = da + db
        res[_R_DBETA + p] = db
        res[_R_DV + p] = 2.0 * (di - dcap * db)
        res[_R_DG + p] = 0.5 * (-2.0 * w * dz + 2.0 * r * dr + dgp)
        if event == 0:
            res[_R_DG + p] = 0.0
    if event == 0:
        res[_R_G] = 0.0
    c0 = r0 - 0.5 * P * r0 * r0
    c1 = r * math.cos(a) - 0.5 * P * r * r
    res[_R_DRIFT] = (c1 - c0) / r0
    res[_R_S] = s
    res[_R_NSTEP] = nstep
    res[_R_NEV] = nev
    for i in range(_R_N):
        if not (abs(res[i]) < 1e300):
            res[_R_STATUS] = 5
            return
    res[_R_STATUS] = 0


@jit
def _length_scale(r0, P):
    """Length scale of a bridge for the error norm: the smaller of neck radius and 1/|P|."""
    if P != 0.0 and 1.0 / abs(P) < r0:
        return 1.0 / abs(P)
    return r0


@jit
def _event_of(mode, ang):
    """Event type and target of the shot used by a solver mode (see :func:`_residuals`)."""
    if mode == 2:
        return 1, _HALF_PI - ang
    if mode == 1:
        return 2, ang
    return 0, 0.0


@jit
def _residuals(mode, ang, V, Ls, res, F):
    """Residuals of the two conditions on a shot.

    mode 0, sliding on the sphere event: F[0] = a + beta + theta - pi/2;
    mode 1, pinned, stopping on the ray at polar angle beta_t from the sphere centre, and
    mode 2, sliding on the tangent-angle event: F[0] = G/Ls (the event point lies on the sphere).
    Modes 1 and 2 stay well conditioned when the meridian touches the sphere tangentially.
    F[1] = V/V_t - 1 always.
    """
    if mode == 0:
        F[0] = res[_R_A] + res[_R_BETA] + ang - _HALF_PI
    else:
        F[0] = res[_R_G] / Ls
    F[1] = res[_R_V] / V - 1.0


@jit
def _jac_col(mode, V, Ls, res, p, col):
    """Column p (0 = r0, 1 = P, 2 = S) of the Jacobian of :func:`_residuals`."""
    if mode == 0:
        col[0] = res[_R_DANG + p]
    else:
        col[0] = res[_R_DG + p] / Ls
    col[1] = res[_R_DV + p] / V


@jit
def _newton(mode, V, ang, x, free0, free1, tol, Ls, res, maxit):
    """Damped Newton iteration on two of the three unknowns x = [r0, P, S] (indices free0, free1).

    mode as in :func:`_residuals` (ang = theta for sliding, beta for pinned).  x is
    updated in place; res holds the shot at the final x.  Returns True on convergence.
    """
    event, target = _event_of(mode, ang)
    F = np.empty(2)
    Fn = np.empty(2)
    c0 = np.empty(2)
    c1 = np.empty(2)
    xt = np.empty(3)
    shoot(x[0], x[1], x[2], tol, Ls, V, res, event, target)
    for _ in range(8):
        if res[_R_STATUS] == 0:
            break
        # A starting guess whose meridian misses the event: relax the curvature towards 1/r0.
        x[1] = 0.8 * x[1] + 0.2 / x[0]
        shoot(x[0], x[1], x[2], tol, Ls, V, res, event, target)
    if res[_R_STATUS] != 0:
        return False
    _residuals(mode, ang, V, Ls, res, F)
    nF = max(abs(F[0]), abs(F[1]))
    nFn = nF
    for _ in range(maxit):
        if nF < 1e-13:
            return True
        _jac_col(mode, V, Ls, res, free0, c0)
        _jac_col(mode, V, Ls, res, free1, c1)
        det = c0[0] * c1[1] - c1[0] * c0[1]
        if det == 0.0 or det != det:
            return False
        d0 = -(F[0] * c1[1] - c1[0] * F[1]) / det
        d1 = -(c0[0] * F[1] - F[0] * c0[1]) / det
        # Trust region: the neck radius stays positive, P and S move by at most a scale.
        lam = 1.0
        if free0 == 0 and abs(d0) > 0.5 * x[0]:
            lam = 0.5 * x[0] / abs(d0)
        pscale = abs(x[1]) + 1.0 / x[0]
        if free1 == 1 and abs(d1) * lam > pscale:
            lam = pscale / abs(d1)
        if free0 == 1 and abs(d0) * lam > pscale:
            lam = pscale / abs(d0)
        if free1 == 2:
            sscale = 0.5 * x[0] + 0.5 * x[2]
            if abs(d1) * lam > sscale:
                lam = sscale / abs(d1)
        accepted = False
        for _ls in range(10):
            for i in range(3):
                xt[i] = x[i]
            xt[free0] = x[free0] + lam * d0
            xt[free1] = x[free1] + lam * d1
            if xt[0] > 0.0 and xt[2] >= 0.0:
                shoot(xt[0], xt[1], xt[2], tol, Ls, V, res, event, target)
                if res[_R_STATUS] == 0:
                    _residuals(mode, ang, V, Ls, res, Fn)
                    nFn = max(abs(Fn[0]), abs(Fn[1]))
                    if nFn < nF or (nF < 1e-9 and nFn < 1e-9):
                        accepted = True
                        break
            lam *= 0.5
        if not accepted:
            # At the noise floor of the integration no step decreases the residual: converged.
            shoot(x[0], x[1], x[2], tol, Ls, V, res, event, target)
            return nF < 1e-10
        small = abs(xt[free0] - x[free0]) <= 1e-14 * (abs(x[free0]) + 1e-300) and \
            abs(xt[free1] - x[free1]) <= 1e-14 * (abs(x[free1]) + 1e-300)
        for i in range(3):
            x[i] = xt[i]
        F[0] = Fn[0]
        F[1] = Fn[1]
        nF = nFn
        if small and nF < 1e-10:
            return True
    return nF < 1e-10


THETA_SWITCH = 0.35
"""Below this contact angle [rad] sliding shots stop on the tangent-angle event (see :func:`shoot`)."""


@jit
def _sliding_mode(theta):
    """Solver mode for a sliding bridge: the tangent-angle event for small theta (near-tangent contact)."""
    return 2 if theta < THETA_SWITCH else 0


# Gauss-Legendre nodes on [0, 1] for the toroidal volume (only used for starting guesses).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


@jit
def toroidal(beta, S, theta):
    """Toroidal (circular meridian) approximation: (r_neck, P, V) for filling angle beta, gap S, angle theta.

    The meridian is a circle arc meeting the mid-plane at right angles and the
    sphere at angle theta (Fisher 1926; Lian, Thornton & Adams, J. Colloid
    Interface Sci. 161, 138 (1993)).  Used only as a starting guess; r_neck <= 0
    means the approximation has no bridge.
    """
    x = beta + theta
    d = 0.5 * S + 2.0 * math.sin(0.5 * beta) ** 2  # height of the contact line above the mid-plane
    kap = math.cos(x) / d                           # meridian curvature (signed, > 0 concave)
    rho2 = math.sin(beta) - d * math.cos(x) / (1.0 + math.sin(x))
    if not (rho2 > 0.0):
        return -1.0, 0.0, 0.0
    P = 1.0 / rho2 - kap
    vol = 0.0
    for i in range(_GL_X.size):
        z = d * _GL_X[i]
        q = z * kap
        rr = rho2 + z * z * kap / (1.0 + math.sqrt(max(0.0, 1.0 - q * q)))
        vol += _GL_W[i] * rr * rr
    vol *= math.pi * d
    hcap = 2.0 * math.sin(0.5 * beta) ** 2
    cap = math.pi * hcap * hcap * (3.0 - hcap) / 3.0
    return rho2, P, 2.0 * (vol - cap)


@jit
def _sliding_guess(V, S, theta):
    """Starting (r0, P) for a sliding bridge from the toroidal approximation (upper, stable branch)."""
    b_prev = 1.45
    r_prev, p_prev, v_prev = toroidal(b_prev, S, theta)
    if r_prev > 0.0 and v_prev <= V:
        return r_prev, p_prev
    b = b_prev
    found = False
    for _ in range(200):
        b = b_prev * 0.85
        if b < 1e-6:
            break
        r1, p1, v1 = toroidal(b, S, theta)
        if not (r1 > 0.0) or (v_prev > 0.0 and v1 > v_prev):
            break  # past the toroidal fold: keep the last point on the upper branch
        if v1 <= V:
            found = True
            break
        b_prev, r_prev, p_prev, v_prev = b, r1, p1, v1
    if not found:
        if r_prev > 0.0:
            return r_prev, p_prev
        return 0.5 * (2.0 * V / math.pi) ** 0.25, -1.0
    lo = b
    hi = b_prev
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        rm, pm, vm = toroidal(mid, S, theta)
        if rm > 0.0 and vm > V:
            hi = mid
        else:
            lo = mid
    rm, pm, vm = toroidal(hi, S, theta)
    return rm, pm


@jit
def _pinned_guess(V, S, beta):
    """Starting (r0, P) for a pinned bridge: toroidal theta with toroidal V(theta) = V."""
    lo = -0.5 * math.pi + 1e-3
    hi = math.pi - beta - 1e-3
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        rm, pm, vm = toroidal(beta, S, mid)
        if rm > 0.0 and vm < V:
            lo = mid  # volume grows with theta at fixed beta
        else:
            hi = mid
    rm, pm, vm = toroidal(beta, S, lo)
    if rm > 0.0:
        return rm, pm
    return 0.9 * math.sin(beta), -1.0


@jit
def _fill_out(res, x, mode, ang, status, out):
    """Fill out = [status, P, beta, theta, r_neck, force, V] from a converged shot."""
    r0 = x[0]
    P = x[1]
    out[0] = status
    out[1] = P
    out[2] = res[_R_BETA]
    out[3] = _HALF_PI - res[_R_A] - res[_R_BETA]
    if mode != 1:
        out[3] = ang  # imposed; the residual is below 1e-13
    else:
        out[2] = ang
    out[4] = r0
    out[5] = 2.0 * math.pi * r0 - math.pi * r0 * r0 * P
    out[6] = res[_R_V]


@jit
def _det_rp(mode, V, Ls, res):
    """Determinant of d(F1, F2)/d(r0, P) at fixed S.

    It vanishes exactly at the rupture fold and is positive along the stable
    branch (the part of the constant-(V, theta) family connected to S = 0), for
    both residual modes (checked at S = 0 over the domain in the tests).
    """
    c0 = np.empty(2)
    c1 = np.empty(2)
    _jac_col(mode, V, Ls, res, 0, c0)
    _jac_col(mode, V, Ls, res, 1, c1)
    return c0[0] * c1[1] - c1[0] * c0[1]


@jit
def _solve3(M, b, x):
    """x = M^-1 b for a 3 x 3 system (Cramer's rule); returns False if M is singular."""
    det = (M[0, 0] * (M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1])
           - M[0, 1] * (M[1, 0] * M[2, 2] - M[1, 2] * M[2, 0])
           + M[0, 2] * (M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]))
    if det == 0.0 or det != det:
        return False
    for k in range(3):
        acc = 0.0
        for i in range(3):
            a1 = (i + 1) % 3
            a2 = (i + 2) % 3
            c1 = (k + 1) % 3
            c2 = (k + 2) % 3
            acc += b[i] * (M[a1, c1] * M[a2, c2] - M[a1, c2] * M[a2, c1])
        x[k] = acc / det
    return True


@jit
def _jac_scaled(mode, V, Ls, res, c, J):
    """2 x 3 Jacobian of (F1, F2) with respect to the scaled unknowns (r0/c0, P/c1, S/c2)."""
    col = np.empty(2)
    for p in range(3):
        _jac_col(mode, V, Ls, res, p, col)
        J[0, p] = col[0] * c[p]
        J[1, p] = col[1] * c[p]


@jit
def _tangent(J, t):
    """Unit null vector of the 2 x 3 matrix J (cross product of its rows); False if degenerate."""
    t[0] = J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]
    t[1] = J[0, 2] * J[1, 0] - J[0, 0] * J[1, 2]
    t[2] = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    n = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
    if not (n > 0.0) or n != n:
        return False
    for i in range(3):
        t[i] /= n
    return True


@jit
def _arc_point(mode, V, theta, xa, ta, sigma, c, tol, Ls, res, x, t):
    """Pseudo-arclength corrector: the family point at (scaled) distance sigma from xa along ta.

    xa: [r0, P, S] (unscaled) with unit tangent ta in scaled unknowns (X / c);
    solves F1 = F2 = 0 and ta . (X - Xa)/c = sigma by Newton.  Fills x and its unit
    tangent t, oriented like ta.  Returns False on failure.
    """
    event, target = _event_of(mode, theta)
    F = np.empty(3)
    Fn = np.empty(3)
    d = np.empty(3)
    xt = np.empty(3)
    M = np.empty((3, 3))
    J = np.empty((2, 3))
    for i in range(3):
        x[i] = xa[i] + sigma * ta[i] * c[i]
    if x[0] <= 0.0:
        return False
    shoot(x[0], x[1], x[2], tol, Ls, V, res, event, target)
    if res[_R_STATUS] != 0:
        return False
    _residuals(mode, theta, V, Ls, res, F)
    F[2] = 0.0
    nF = max(abs(F[0]), abs(F[1]))
    converged = nF < 1e-13
    for _ in range(30):
        if converged:
            break
        _jac_scaled(mode, V, Ls, res, c, J)
        for p in range(3):
            M[0, p] = J[0, p]
            M[1, p] = J[1, p]
            M[2, p] = ta[p]
        for i in range(3):
            F[i] = -F[i]
        if not _solve3(M, F, d):
            return False
        lam = 1.0
        if abs(d[0] * c[0]) > 0.5 * x[0]:
            lam = 0.5 * x[0] / abs(d[0] * c[0])
        accepted = False
        nFn = nF
        for _ls in range(10):
            for i in range(3):
                xt[i] = x[i] + lam * d[i] * c[i]
            if xt[0] > 0.0:
                shoot(xt[0], xt[1], xt[2], tol, Ls, V, res, event, target)
                if res[_R_STATUS] == 0:
                    _residuals(mode, theta, V, Ls, res, Fn)
                    arc = 0.0
                    for i in range(3):
                        arc += ta[i] * (xt[i] - xa[i]) / c[i]
                    Fn[2] = arc - sigma
                    nFn = max(abs(Fn[0]), abs(Fn[1]), abs(Fn[2]))
                    if nFn < nF or (nF < 1e-9 and nFn < 1e-9):
                        accepted = True
                        break
            lam *= 0.5
        if not accepted:
            shoot(x[0], x[1], x[2], tol, Ls, V, res, event, target)
            converged = nF < 1e-10
            break
        small = True
        for i in range(3):
            if abs(xt[i] - x[i]) > 1e-14 * (abs(x[i]) + 1e-14 * c[i]):
                small = False
            x[i] = xt[i]
            F[i] = Fn[i]
        # At the noise floor of the integration (which can lie just above 1e-13) the
        # iterate wanders by round-off and the residual stops falling: converged too.
        stalled = nFn > 0.5 * nF
        nF = nFn
        converged = nF < 1e-13 or ((small or stalled) and nF < 1e-12)
    if not converged:
        return False
    _jac_scaled(mode, V, Ls, res, c, J)
    if not _tangent(J, t):
        return False
    dot = t[0] * ta[0] + t[1] * ta[1] + t[2] * ta[2]
    if dot < 0.0:
        for i in range(3):
            t[i] = -t[i]
    return True


@jit
def _sliding_s0(V, theta, tol, x, res):
    """Sliding bridge at contact (S = 0) from the toroidal guess; x = [r0, P, 0]; True on success."""
    r0, P = _sliding_guess(V, 0.0, theta)
    x[0] = r0
    x[1] = P
    x[2] = 0.0
    return _newton(_sliding_mode(theta), V, theta, x, 0, 1, tol, _length_scale(r0, P), res, 60)


_H_BIFURCATION = 1e-4  # scaled arclength below which a sign change of det with S still growing is a bifurcation


@jit
def _follow(V, theta, S_stop, tol, xa, ta, xb, c, base_x):
    """Follow the constant-(V, theta) sliding family from S = 0 by pseudo-arclength continuation.

    Stops at the first step that passes the loss of stability (the determinant
    :func:`_det_rp` changes sign: at the rupture fold, or at a bifurcation where
    the family stays smooth in S, as happens for contact angles near 90 deg) or, if
    S_stop > 0, reaches S >= S_stop.  On return xa (with tangent ta) is the last
    point before and xb the first point after the stop; c holds the scales of
    (r0, P, S); base_x the S = 0 solution.  Returns (status, kind, h): kind 1 =
    stability lost, 2 = S_stop reached; h = scaled arclength from xa to xb.
    """
    mode = _sliding_mode(theta)
    res = np.empty(_R_N)
    if not _sliding_s0(V, theta, tol, base_x, res):
        return NOT_CONVERGED, 0, 0.0
    Ls = _length_scale(base_x[0], base_x[1])
    c[0] = base_x[0]
    c[1] = abs(base_x[1]) + 1.0 / base_x[0]
    c[2] = base_x[0]
    J = np.empty((2, 3))
    _jac_scaled(mode, V, Ls, res, c, J)
    if not _tangent(J, ta):
        return NOT_CONVERGED, 0, 0.0
    if ta[2] < 0.0:
        for i in range(3):
            ta[i] = -ta[i]
    xa[:] = base_x
    xt = np.empty(3)
    tt = np.empty(3)
    h = 0.05
    for _ in range(2000):
        if not _arc_point(mode, V, theta, xa, ta, h, c, tol, Ls, res, xt, tt) or \
                tt[0] * ta[0] + tt[1] * ta[1] + tt[2] * ta[2] < 0.98 or xt[2] < 0.0:
            h *= 0.5
            if h < 1e-10:
                return NOT_CONVERGED, 0, 0.0
            continue
        dot = tt[0] * ta[0] + tt[1] * ta[1] + tt[2] * ta[2]
        if _det_rp(mode, V, Ls, res) <= 0.0:
            if tt[2] > 0.0 and h > _H_BIFURCATION:
                # The determinant changed sign while S still grows: a fold would have
                # turned S back. Either the corrector jumped onto a neighbouring branch
                # (two families pass close to each other near a crossing), or the family
                # goes through a genuine bifurcation; shorter steps tell them apart.
                h *= 0.5
                continue
            xb[:] = xt
            return OK, 1, h
        if S_stop > 0.0 and xt[2] >= S_stop:
            xb[:] = xt
            return OK, 2, h
        xa[:] = xt
        # Rescale the unknowns to the current point (r0 shrinks and P changes by orders of
        # magnitude along the family) and carry the tangent over to the new scales.
        nrm = 0.0
        for i in range(3):
            ta[i] = tt[i] * c[i]
        c[0] = xt[0]
        c[1] = abs(xt[1]) + 1.0 / xt[0]
        c[2] = xt[0] + xt[2]
        for i in range(3):
            ta[i] /= c[i]
            nrm += ta[i] * ta[i]
        nrm = math.sqrt(nrm)
        for i in range(3):
            ta[i] /= nrm
        if dot > 0.995:
            h = min(1.5 * h, 0.3)
    return NOT_CONVERGED, 0, 0.0


@jit
def _refine(V, theta, kind, S_t, tol, xa, ta, h, c, base_x, x):
    """Illinois root along the arc from xa: kind 1 the end of stability (det = 0), kind 2 S = S_t.

    Fills x; returns the status.
    """
    mode = _sliding_mode(theta)
    res = np.empty(_R_N)
    Ls = _length_scale(base_x[0], base_x[1])
    tt = np.empty(3)
    xt = np.empty(3)
    lo = 0.0
    hi = h
    event, target = _event_of(mode, theta)
    shoot(xa[0], xa[1], xa[2], tol, Ls, V, res, event, target)
    if res[_R_STATUS] != 0:
        return NOT_CONVERGED
    if kind == 1:
        flo = _det_rp(mode, V, Ls, res)
    else:
        flo = xa[2] - S_t
    if not _arc_point(mode, V, theta, xa, ta, hi, c, tol, Ls, res, xt, tt):
        return NOT_CONVERGED
    fhi = _det_rp(mode, V, Ls, res) if kind == 1 else xt[2] - S_t
    x[:] = xa
    side = 0
    for _ in range(100):
        sg = (lo * fhi - hi * flo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
        if not (lo < sg < hi):
            sg = 0.5 * (lo + hi)
        if not _arc_point(mode, V, theta, xa, ta, sg, c, tol, Ls, res, xt, tt):
            if kind == 2:
                return NOT_CONVERGED
            # The corrector fails only next to a singular (bifurcation) point, where the
            # determinant vanishes: treat the trial as past it.
            hi = sg
            continue
        f = _det_rp(mode, V, Ls, res) if kind == 1 else xt[2] - S_t
        if kind == 2 or f > 0.0:
            x[:] = xt  # for kind 1 keep the last point that is still stable
        if (f > 0.0) == (flo > 0.0):
            lo = sg
            flo = f
            if side == -1:
                fhi *= 0.5
            side = -1
        else:
            hi = sg
            fhi = f
            if side == 1:
                flo *= 0.5
            side = 1
        if kind == 2 and abs(f) <= 1e-14 * (1.0 + S_t):
            break
        if hi - lo <= 1e-11 * h or f == 0.0:
            break
    return OK


@jit
def _fold(V, theta, tol, fold_x, base_x):
    """Locate the rupture fold S*(V, theta) of the constant-volume sliding family.

    The family is followed from the S = 0 solution by pseudo-arclength
    continuation in (r0, P, S) (neither the neck radius nor the filling angle is
    monotone along it) until the determinant of d(F1, F2)/d(r0, P) at fixed S
    changes sign; its root is then found by safeguarded regula falsi (Illinois).
    For contact angles below about 75 deg this is the fold where S is maximal (so
    S* is accurate to the square of the error of the root); closer to 90 deg the
    symmetric family loses stability at a bifurcation instead, where it continues
    smoothly to larger S as an unstable branch.  Along a curve theta_c(V) (73.29 deg
    at V = 0.5, about 80 deg at V = 0.1, 69 deg at V = 1) the family passes through a
    crossing with a second branch, and which of the two continues the stable branch
    switches there: S*(theta) jumps (by 2e-3 at V = 0.5) and rises like
    -sqrt(theta_c - theta) below it. Near theta_c the branches are close, so a sign
    change of the determinant is accepted as the fold only where S has turned back
    (``_follow``).  fold_x = [r0, P, S*],
    base_x = the S = 0 solution.  Returns a status.
    """
    xa = np.empty(3)
    ta = np.empty(3)
    xb = np.empty(3)
    c = np.empty(3)
    st, kind, h = _follow(V, theta, -1.0, tol, xa, ta, xb, c, base_x)
    if st != OK:
        return st
    return _refine(V, theta, 1, 0.0, tol, xa, ta, h, c, base_x, fold_x)


@jit
def _sliding_on_family(V, S, theta, tol, out):
    """Robust sliding solve by continuation along the constant-(V, theta) family from S = 0."""
    mode = _sliding_mode(theta)
    out[:] = 0.0
    xa = np.empty(3)
    ta = np.empty(3)
    xb = np.empty(3)
    c = np.empty(3)
    base_x = np.empty(3)
    x = np.empty(3)
    res = np.empty(_R_N)
    if S == 0.0:
        if _sliding_s0(V, theta, tol, x, res):
            _fill_out(res, x, mode, theta, OK, out)
        else:
            out[0] = NOT_CONVERGED
        return
    st, kind, h = _follow(V, theta, S, tol, xa, ta, xb, c, base_x)
    if st != OK:
        out[0] = st
        return
    if kind == 1:
        fold_x = np.empty(3)
        st = _refine(V, theta, 1, 0.0, tol, xa, ta, h, c, base_x, fold_x)
        if st != OK:
            out[0] = st
            return
        if S > fold_x[2]:
            out[0] = BEYOND_RUPTURE
            return
        # between xa and the fold: the arclength of the fold point from xa bounds the root
        h = 0.0
        for i in range(3):
            h += ta[i] * (fold_x[i] - xa[i]) / c[i]
    st = _refine(V, theta, 2, S, tol, xa, ta, h, c, base_x, x)
    if st != OK:
        out[0] = st
        return
    Ls = _length_scale(base_x[0], base_x[1])
    x[2] = S
    xp = x.copy()
    if _newton(mode, V, theta, xp, 0, 1, tol, Ls, res, 20):
        _fill_out(res, xp, mode, theta, OK, out)
        return
    # Numerically at the fold itself: keep the family point.
    event, target = _event_of(mode, theta)
    shoot(x[0], x[1], S, tol, Ls, V, res, event, target)
    if res[_R_STATUS] != 0:
        out[0] = NOT_CONVERGED
        return
    _fill_out(res, x, mode, theta, OK, out)


@jit
def _sliding_by_S_steps(V, S, theta, tol, out):
    """Sliding solve by natural continuation in S from the S = 0 solution (tangent predictor).

    Cheaper than the arclength path when the target is not close to the fold; gives up
    (status NOT_CONVERGED) when the steps become tiny, i.e. near the fold.
    """
    mode = _sliding_mode(theta)
    res = np.empty(_R_N)
    x = np.empty(3)
    out[:] = 0.0
    out[0] = NOT_CONVERGED
    if not _sliding_s0(V, theta, tol, x, res):
        return
    Ls = _length_scale(x[0], x[1])
    c0 = np.empty(2)
    c1 = np.empty(2)
    c2 = np.empty(2)
    xt = np.empty(3)
    dS = S
    for _ in range(60):
        if x[2] >= S:
            break
        _jac_col(mode, V, Ls, res, 0, c0)
        _jac_col(mode, V, Ls, res, 1, c1)
        _jac_col(mode, V, Ls, res, 2, c2)
        det = c0[0] * c1[1] - c1[0] * c0[1]
        if not (det > 0.0):
            return
        dr = -(c2[0] * c1[1] - c1[0] * c2[1]) / det
        dp = -(c0[0] * c2[1] - c2[0] * c0[1]) / det
        ok = False
        while not ok:
            step = min(dS, S - x[2])
            xt[0] = x[0] + dr * step
            xt[1] = x[1] + dp * step
            xt[2] = x[2] + step
            if xt[2] >= S * (1.0 - 1e-15):
                xt[2] = S
            if xt[0] > 0.0 and _newton(mode, V, theta, xt, 0, 1, tol, Ls, res, 12) and \
                    _det_rp(mode, V, Ls, res) > 0.0:
                ok = True
            else:
                dS *= 0.25
                if dS < 1e-3 * S:
                    return
        x[:] = xt
    if x[2] == S:
        _fill_out(res, x, mode, theta, OK, out)


@jit
def _check_inputs(V, S, ang):
    return V > 0.0 and V < 1e300 and S >= 0.0 and S < 1e300 and ang == ang


@jit
def sliding_nb(V, S, theta, r0_guess=-1.0, P_guess=0.0, tol=TOL):
    """Sliding-contact-line bridge of volume V at gap S with contact angle theta.

    V [R^3] > 0, S [R] >= 0, theta [rad] in [0, pi/2).  Optional warm start from
    a neighbouring solution (r0_guess [R], P_guess [gamma/R]); r0_guess <= 0
    means cold start from the toroidal approximation.  Returns float64[7]
    ``[status, P, beta, theta, r_neck, force, V]``; status 0 ok, 2 beyond the
    rupture gap, 1 not converged, 3 bad input.  Only the stable branch (the one
    connected to S = 0) is returned.
    """
    out = np.zeros(7)
    if not _check_inputs(V, S, theta) or theta < 0.0 or theta >= _HALF_PI:
        out[0] = BAD_INPUT
        return out
    mode = _sliding_mode(theta)
    res = np.empty(_R_N)
    x = np.empty(3)
    if r0_guess > 0.0:
        x[0] = r0_guess
        x[1] = P_guess
    else:
        x[0], x[1] = _sliding_guess(V, S, theta)
    x[2] = S
    Ls = _length_scale(x[0], x[1])
    if _newton(mode, V, theta, x, 0, 1, tol, Ls, res, 15) and \
            _det_rp(mode, V, Ls, res) > 0.0:
        _fill_out(res, x, mode, theta, OK, out)
        return out
    if S > 0.0:
        _sliding_by_S_steps(V, S, theta, tol, out)
        if out[0] == OK:
            return out
    _sliding_on_family(V, S, theta, tol, out)
    return out


@jit
def pinned_nb(V, S, beta, r0_guess=-1.0, P_guess=0.0, tol=TOL):
    """Pinned-contact-line bridge of volume V at gap S with filling angle beta (theta follows).

    V [R^3] > 0, S [R] >= 0, beta [rad] in (0, pi/2).  Warm start as in
    :func:`sliding_nb`.  Returns ``[status, P, beta, theta, r_neck, force, V]``;
    theta may lie outside [0, pi/2) (the caller decides what is physical).
    """
    out = np.zeros(7)
    if not _check_inputs(V, S, beta) or beta <= 0.0 or beta >= _HALF_PI:
        out[0] = BAD_INPUT
        return out
    res = np.empty(_R_N)
    x = np.empty(3)
    if r0_guess > 0.0:
        x[0] = r0_guess
        x[1] = P_guess
    else:
        x[0], x[1] = _pinned_guess(V, S, beta)
    x[2] = S
    if _newton(1, V, beta, x, 0, 1, tol, _length_scale(x[0], x[1]), res, 20):
        _fill_out(res, x, 1, beta, OK, out)
        # Where two pinned bridges exist, return the one on the stable sliding family (a
        # sliding-stable bridge is also stable when pinned, and it is the one reached from a
        # sliding state at fixed beta): check it against the sliding solver at its theta.
        th = out[3]
        if not (0.0 <= th < _HALF_PI) or r0_guess > 0.0:
            return out
        o = sliding_nb(V, S, th, x[0], x[1], tol)
        if o[0] == OK and abs(o[2] - beta) < 1e-9 * (1.0 + beta):
            return out
        keep = out.copy()
        _pinned_from_sliding(V, S, beta, tol, out)
        if out[0] != OK:
            out[:] = keep
        return out
    _pinned_from_sliding(V, S, beta, tol, out)
    return out


@jit
def _pinned_from_sliding(V, S, beta, tol, out):
    """Pinned bridge as the stable sliding bridge whose filling angle is beta (fills out)."""
    res = np.empty(_R_N)
    x = np.empty(3)
    out[:] = 0.0
    # Fallback: the pinned bridge is the sliding bridge whose filling angle is beta; find
    # its contact angle on the stable sliding family (beta decreases with theta at fixed V, S).
    th_lo = -1.0
    th_hi = -1.0
    f_lo = 0.0
    f_hi = 0.0
    prev_ok = False
    th_prev = 0.0
    f_prev = 0.0
    # scan from large to small theta: the sliding rupture gap grows with theta, so once a
    # sliding bridge stops existing at this S it does not come back at smaller theta
    for k in range(19):
        th = max(89.0 - k * 5.0, 0.0) * math.pi / 180.0
        o = sliding_nb(V, S, th, -1.0, 0.0, tol)
        if o[0] != OK:
            if prev_ok:
                # beyond rupture below th_prev: bisect the existence edge for the sign change
                t_fail = th
                t_ok = th_prev
                for _ in range(40):
                    tm = 0.5 * (t_fail + t_ok)
                    om = sliding_nb(V, S, tm, -1.0, 0.0, tol)
                    if om[0] != OK:
                        t_fail = tm
                        continue
                    fm = om[2] - beta
                    if (fm > 0.0) != (f_prev > 0.0):
                        th_lo, f_lo, th_hi, f_hi = tm, fm, t_ok, f_prev
                        break
                    t_ok = tm
                    f_prev = fm
                    if t_ok - t_fail < 1e-12:
                        break
                break
            continue
        f = o[2] - beta
        if prev_ok and (f > 0.0) != (f_prev > 0.0):
            th_lo, f_lo, th_hi, f_hi = th_prev, f_prev, th, f
            break
        prev_ok = True
        th_prev = th
        f_prev = f
    if th_lo < 0.0:
        out[0] = NOT_CONVERGED
        return
    side = 0
    r0g = -1.0
    pg = 0.0
    o = np.zeros(7)
    for _ in range(60):
        th = (th_lo * f_hi - th_hi * f_lo) / (f_hi - f_lo)
        o = sliding_nb(V, S, th, r0g, pg, tol)
        if o[0] != OK:
            out[0] = NOT_CONVERGED
            return
        r0g = o[4]
        pg = o[1]
        f = o[2] - beta
        if (f > 0.0) == (f_lo > 0.0):
            th_lo = th
            f_lo = f
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            th_hi = th
            f_hi = f
            if side == 1:
                f_lo *= 0.5
            side = 1
        if abs(f) < 1e-13 or abs(th_hi - th_lo) < 1e-14:
            break
    x[0] = o[4]
    x[1] = o[1]
    x[2] = S
    if _newton(1, V, beta, x, 0, 1, tol, _length_scale(x[0], x[1]), res, 20):
        _fill_out(res, x, 1, beta, OK, out)
        return
    out[0] = NOT_CONVERGED


@jit
def rupture_nb(V, theta, tol=TOL):
    """The bridge at the rupture fold of the constant-volume sliding family.

    V [R^3] > 0, theta [rad] in [0, pi/2).  Returns float64[8]
    ``[status, P, beta, theta, r_neck, force, V, S_star]``: the largest gap
    S_star [R] at which a (marginally stable) sliding bridge of volume V exists.
    """
    out = np.zeros(8)
    if not _check_inputs(V, 0.0, theta) or theta < 0.0 or theta >= _HALF_PI:
        out[0] = BAD_INPUT
        return out
    fold_x = np.empty(3)
    base_x = np.empty(3)
    st = _fold(V, theta, tol, fold_x, base_x)
    if st != OK:
        out[0] = st
        return out
    mode = _sliding_mode(theta)
    event, target = _event_of(mode, theta)
    res = np.empty(_R_N)
    shoot(fold_x[0], fold_x[1], fold_x[2], tol, _length_scale(base_x[0], base_x[1]), V, res, event, target)
    if res[_R_STATUS] != 0:
        out[0] = NOT_CONVERGED
        return out
    o7 = np.empty(7)
    _fill_out(res, fold_x, mode, theta, OK, o7)
    out[:7] = o7
    out[7] = fold_x[2]
    return out


@jit
def _fold_system(mode, theta, V, x, c, tol, Ls, res, G, J):
    """The extended (fold) system at x = [r0, P, S]: G = [F1, F2, D], J its (F1, F2) rows (scaled).

    D is the determinant of d(F1, F2)/d(r0, P) at fixed S, normalised by the lengths
    of its two columns (the sine of the angle between them), so it is O(1) and
    vanishes exactly where :func:`_det_rp` does.  Returns False if the shot fails.
    """
    event, target = _event_of(mode, theta)
    shoot(x[0], x[1], x[2], tol, Ls, V, res, event, target)
    if res[_R_STATUS] != 0:
        return False
    _residuals(mode, theta, V, Ls, res, G)
    _jac_scaled(mode, V, Ls, res, c, J)
    n0 = math.hypot(J[0, 0], J[1, 0])
    n1 = math.hypot(J[0, 1], J[1, 1])
    if not (n0 > 0.0 and n1 > 0.0):
        return False
    G[2] = (J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) / (n0 * n1)
    return True


_FOLD_FD = 1e-7      # scaled step of the one-sided difference for the D row of the fold Jacobian
_FOLD_STEP = 0.05    # largest scaled Newton step of the fold iteration (it starts next to the root)
_FOLD_MAXIT = 20


@jit
def fold_from_nb(V, theta, r0, P, S, tol=TOL):
    """The rupture fold S*(V, theta) by Newton iteration from a nearby fold point (r0, P, S).

    Solves the extended system F1 = F2 = 0, D = 0 (:func:`_fold_system`) for
    (r0, P, S), the standard way of continuing a fold point in a parameter
    (Moore & Spence, SIAM J. Numer. Anal. 17, 567 (1980)).  The D row of the
    Jacobian is differenced once at the start and kept (a chord iteration; it
    converges in 3-5 shots from the neighbouring node of a table row); the
    (F1, F2) rows are exact.  Used to fill the table's S* grid along a row in
    theta, from the fold of the previous node.  This solves for *a* point where
    the stable family ends; which one it converges to depends on the guess, so the
    caller must check that it is the one :func:`rupture_nb` finds (near the branch
    crossing theta_c(V) two such points lie close together; see ``tables``).
    Returns float64[8] as :func:`rupture_nb`; status NOT_CONVERGED when the
    iteration fails (then call :func:`rupture_nb`).
    """
    out = np.zeros(8)
    out[0] = NOT_CONVERGED
    if not _check_inputs(V, S, theta) or theta < 0.0 or theta >= _HALF_PI or not (r0 > 0.0) or P != P:
        out[0] = BAD_INPUT
        return out
    mode = _sliding_mode(theta)
    res = np.empty(_R_N)
    x = np.empty(3)
    x[0] = r0
    x[1] = P
    x[2] = S
    c = np.empty(3)
    c[0] = r0
    c[1] = abs(P) + 1.0 / r0
    c[2] = r0 + S
    Ls = _length_scale(r0, P)
    G = np.empty(3)
    Gp = np.empty(3)
    J = np.empty((2, 3))
    Jp = np.empty((2, 3))
    M = np.empty((3, 3))
    d = np.empty(3)
    xp = np.empty(3)
    rhs = np.empty(3)
    for it in range(_FOLD_MAXIT):
        if it == 0:
            for p in range(3):
                for i in range(3):
                    xp[i] = x[i]
                xp[p] += _FOLD_FD * c[p]
                if not _fold_system(mode, theta, V, xp, c, tol, Ls, res, Gp, Jp):
                    return out
                M[2, p] = Gp[2]
        if not _fold_system(mode, theta, V, x, c, tol, Ls, res, G, J):
            return out
        if it == 0:
            for p in range(3):
                M[2, p] = (M[2, p] - G[2]) / _FOLD_FD
        for p in range(3):
            M[0, p] = J[0, p]
            M[1, p] = J[1, p]
        for i in range(3):
            rhs[i] = -G[i]
        if not _solve3(M, rhs, d):
            return out
        dn = max(abs(d[0]), abs(d[1]), abs(d[2]))
        if dn != dn:
            return out
        if dn < 1e-12:
            # converged: res holds the shot at x (the remaining step is below round-off)
            o7 = np.empty(7)
            _fill_out(res, x, mode, theta, OK, o7)
            out[:7] = o7
            out[7] = x[2]
            return out
        lam = 1.0 if dn < _FOLD_STEP else _FOLD_STEP / dn
        for i in range(3):
            x[i] += lam * d[i] * c[i]
        if not (x[0] > 0.0) or x[2] < 0.0:
            return out
    return out


@jit
def rupture_gap_nb(V, theta, tol=TOL):
    """Exact rupture gap S* [R] of a sliding bridge of volume V [R^3] and contact angle theta [rad].

    Returns (status, S_star); status 0 ok.
    """
    o = rupture_nb(V, theta, tol)
    return int(o[0]), o[7]


@jit
def shot_detail_nb(r0, P, S, tol=TOL):
    """Raw shot result (float64[17], layout in the module's _R_* constants) for tests and diagnostics."""
    res = np.empty(_R_N)
    shoot(r0, P, S, tol, _length_scale(r0, P), max(r0 ** 3, 1e-300), res, 0, 0.0)
    return res


@jit
def profile_points_nb(r0, P, S, n, tol=TOL):
    """Meridian points of the half profile, n + 1 equally spaced in arc length from mid-plane to contact.

    Returns (z, r) float64[n + 1] arrays [R]; both empty if the shot fails.
    """
    res = np.empty(_R_N)
    shoot(r0, P, S, tol, _length_scale(r0, P), max(r0 ** 3, 1e-300), res, 0, 0.0)
    if res[_R_STATUS] != 0:
        return np.empty(0), np.empty(0)
    zs = np.empty(n + 1)
    rs = np.empty(n + 1)
    stot = res[_R_S]
    y = np.zeros(_NY)
    y[1] = r0
    y[5] = 1.0
    ynew = np.empty(_NY)
    ytmp = np.empty(_NY)
    k0 = np.empty(_NY)
    K = np.empty((12, _NY))
    zs[0] = 0.0
    rs[0] = r0
    # Fixed sub-steps between output points; 8th order makes this accurate far beyond plotting needs.
    sub = 4
    h = stot / (n * sub)
    for i in range(n):
        for _ in range(sub):
            _rhs(y, P, k0)
            _step(y, k0, h, P, K, ytmp, ynew)
            y[:] = ynew
        zs[i + 1] = y[0]
        rs[i + 1] = y[1]
    return zs, rs


def shoot_reference(r0: float, P: float, S: float, rtol: float = 1e-12) -> dict:
    """Plain SciPy twin of the shot kernel (slow reference path, for tests).

    Integrates the same meridian ODE with scipy.integrate.solve_ivp (DOP853) and
    its event location, without the variational equations.  Returns a dict with
    beta, a (tangent angle at the contact), V, z, r and the half arc length s.
    """
    from scipy.integrate import solve_ivp

    def rhs(_s, y):
        r, a = y[1], y[2]
        return [math.cos(a), math.sin(a), math.cos(a) / r - P, math.pi * r * r * math.cos(a)]

    def hit(_s, y):
        u = 0.5 * S - y[0]
        return y[1] * y[1] + u * (2.0 + u)

    hit.terminal = True
    hit.direction = -1
    ls = r0 if P == 0.0 else min(r0, 1.0 / abs(P))
    sol = solve_ivp(rhs, (0.0, 2.5 + S), [0.0, r0, 0.0, 0.0], method="DOP853", rtol=rtol,
                    atol=[rtol * ls, rtol * ls, rtol, rtol * max(r0 ** 3, 1e-300)], events=hit)
    if sol.status != 1 or not sol.t_events[0].size:
        raise RuntimeError(f"reference shot r0 = {r0!r}, P = {P!r}, S = {S!r} did not reach the sphere")
    z, r, a, vol = sol.y_events[0][0]
    beta = math.atan2(r, 1.0 + 0.5 * S - z)
    h = 2.0 * math.sin(0.5 * beta) ** 2
    return {"beta": beta, "a": a, "V": 2.0 * (vol - math.pi * h * h * (3.0 - h) / 3.0), "z": z, "r": r,
            "s": float(sol.t_events[0][0])}
