"""The ODE stepper of the exact solver: the meridian ODE, one DOP853 step, the shot with its event.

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

Part of the solver split of :mod:`pendular.bridge.profile` (which re-exports
these names); the solvers on top of :func:`shoot` are in ``_shooting`` and ``_folds``.
"""

import math

import numba
import numpy as np
from numba import carray

from pendular._jit import jit
from pendular.bridge._export import Exported, compile_all, data_ptr, once

TOL = 1e-11
"""Default local error tolerance of the ODE integration (scaled, see module docstring)."""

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


_shoot_once = once(shoot.py_func)


def _shoot_entry(r0, P, S, tol, Ls, Vs, res_ptr, event, target):
    """C entry point of :func:`shoot` (res as a pointer to _R_N float64); 0 ok, 1 it raised."""
    res = carray(res_ptr, _R_N)
    try:
        _shoot_once(r0, P, S, tol, Ls, Vs, res, event, target)
    except Exception:  # noqa: BLE001 - only ZeroDivisionError can be raised in nopython mode here
        return 1
    return 0


_SHOOT = Exported(_shoot_entry, "int32(f8, f8, f8, f8, f8, f8, CPointer(f8), int64, f8)", "pendular_exact_shoot_1")
_shoot_ext = _SHOOT.ext

if numba.config.DISABLE_JIT:
    shoot_x = shoot
else:
    @jit
    def shoot_x(r0, P, S, tol, Ls, Vs, res, event, target):
        """:func:`shoot` through its one compiled copy (the solver's kernels call this, not ``shoot``).

        ``res`` must be a C-contiguous float64 array of length _R_N.
        """
        if _shoot_ext(r0, P, S, tol, Ls, Vs, data_ptr(res), event, target) != 0:
            raise ZeroDivisionError("division by zero in the exact solver's shot")

    compile_all([_SHOOT], "the exact bridge solver")


@jit
def _length_scale(r0, P):
    """Length scale of a bridge for the error norm: the smaller of neck radius and 1/|P|."""
    if P != 0.0 and 1.0 / abs(P) < r0:
        return 1.0 / abs(P)
    return r0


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
