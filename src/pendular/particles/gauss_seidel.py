"""Nonlinear Gauss-Seidel solver of the Contact Dynamics impulse problem.

Moreau-Jean time stepping (Jean 1999, CMAME 177, 235; Moreau 1994, Eur. J.
Mech. A 13, 93) as explained in Brendel, Unger & Wolf 2004, "Contact dynamics
for beginners" (in The Physics of Granular Media, Wiley): at each step the
contact impulses P_k (one 3-vector per contact) must satisfy, with the
end-of-step relative velocities u_k,

* non-penetration (perfectly inelastic, e_n = 0): u_n >= -S/dt, P_n >= 0 and
  P_n (u_n + S/dt) = 0, i.e. an open gap S may close during the step but not
  beyond contact; an overlap S < 0 left by an earlier step is pushed out within
  this one (a separation velocity |S|/dt). With ``push_out`` finite the target of
  an overlap is min(-S/dt, push_out) instead: push_out = 0 is Moreau's
  velocity-level viability condition u_n >= 0 for a closed contact (Moreau 1988,
  in Unilateral Contact and Dry Friction in Finite Freedom Dynamics, CISM 302,
  1; Moreau 1994; Jean 1999), under which an overlap is never pushed out and
  grows only by the residual of unconverged steps (the position drift of
  velocity-level schemes, Acary & Brogliato 2008, Numerical Methods for
  Nonsmooth Dynamical Systems, Springer); a small positive push_out
  removes overlaps slowly, as the drift correction of NSCD codes does
  (Radjai & Richefeu 2009, Mech. Mater. 41, 715);
* Coulomb friction: |P_t| <= mu P_n, sticking (u_t = 0) or sliding with
  P_t = -mu P_n u_t/|u_t|.

Gauss-Seidel sweeps solve each single-contact problem exactly with all other
impulses frozen. For spheres the contact's inverse mass matrix is diagonal in
the (normal, tangential) frame, W = a_n n n + a_t (1 - n n) with
a_n = 1/m_i + 1/m_j and a_t = a_n + r_i^2/I_i + r_j^2/I_j (I = 2/5 m r^2 gives
a_t = 7/2 a_n), so the single-contact solution is closed-form.

Sweeps stop when the relative change of impulses in a sweep,
sum_k |P_k^new - P_k^old| / sum_k |P_k^new| (|.| the sum of the absolute
components: an L1 norm over all contacts, so the heavily loaded contacts at
the bottom of a bed dominate it), falls below ``tol``, and, where
``gap_tol`` > 0, the largest normal-velocity residual of the sweep times dt
is at most ``gap_tol`` (a length in R0: the largest interpenetration, or
spurious separation, the step can leave at one contact). The residual of
contact k is taken when the sweep reaches it, before its update:
|u_n - (-S/dt)| where P_n > 0 (complementarity), max(0, -S/dt - u_n) where
P_n = 0 (penetration), the maximum norm over the contacts, as in the
interpenetration check of Radjai & Richefeu 2009 (Mech. Mater. 41, 715) and
the velocity-residual criteria of NSCD codes (Jean 1999). With gap_tol = 0
(the default) only ``tol`` counts, as before.

Over-relaxation (``omega`` in (1, 2)): each contact's exact update q is
replaced by P + omega (q - P), projected back onto the admissible set
(P_n >= 0, |P_t| <= mu P_n, the tangential part scaled down). This is
projected successive over-relaxation, the relaxation parameter of NSCD
Gauss-Seidel solvers (Jean 1999; the ``relax`` of LMGC90's NLGS; see Renouf &
Alart 2005, CMAME 194, 2019, on the convergence of NLGS on granular samples).
The problem, its solution and the stopping rule are those of the plain
sweep; only the path differs, and the per-sweep change the rule judges is
the relaxed one, which is larger than the plain update. On shaken beds
omega = 1.6 saves 25-55 % of the sweeps; an isolated contact, which one
plain update solves exactly, then needs a few damped oscillations (error
factor 1 - omega per sweep), so nearly static beds with good warm starts
gain nothing.

Conventions: impulse +P acts on bead j at its contact point x_j - r_j n and -P
on bead i at x_i + r_i n; u = (v_j + w_j x (-r_j n)) - (v_i + w_i x (r_i n)).
The wall (i = -1) has infinite mass and moves with velocity (0, 0, v_wall).
Units: lengths R0, time sqrt(R0/g), mass rho R0^3 (any consistent set works).
"""

from __future__ import annotations

import numpy as np

from numba import prange

from pendular._jit import jit, pjit


@jit
def _single_contact(u0n, u0t0, u0t1, u0t2, an, at, target, mu):
    """Exact solution of one contact: returns (Pn, Pt0, Pt1, Pt2)."""
    if u0n >= target:
        return 0.0, 0.0, 0.0, 0.0
    pn = (target - u0n) / an
    ut = np.sqrt(u0t0 * u0t0 + u0t1 * u0t1 + u0t2 * u0t2)
    if ut <= mu * pn * at:
        return pn, -u0t0 / at, -u0t1 / at, -u0t2 / at
    s = mu * pn / ut
    return pn, -s * u0t0, -s * u0t1, -s * u0t2


@jit
def _relative_change(dsum, psum, omega):
    """Stopping measure sum |dP| / sum |P| of a sweep.

    A sweep that leaves every impulse zero counts as converged (all contacts
    open). Under over-relaxation a sweep can also end at zero by projection
    (P + omega (q - P) < 0 with q > 0) without being a solution: that sweep
    counts as unconverged when it changed anything.
    """
    if psum > 0.0:
        return dsum / psum
    if dsum == 0.0 or omega == 1.0:
        return 0.0
    return 1.0


@jit
def normal_target(S, dt, push_out):
    """Lower bound on the end-of-step normal velocity u_n of a contact with gap S [R0].

    -S/dt for an open gap (S >= 0: it may close within the step, but not beyond
    contact); for an overlap S < 0, min(-S/dt, push_out): the overlap is removed in
    one step (push_out = inf, the original solver) or at a separation velocity of
    at most push_out (R0/t_g); push_out = 0 is Moreau's velocity-level condition
    u_n >= 0 for closed contacts (see the module docstring).
    """
    t = -S / dt
    if S < 0.0 and t > push_out:
        return push_out
    return t


@jit
def _contact_constants(ci, cj, gap, inv_m, r, inv_I, dt, push_out):
    """Per contact: a_n, a_t and the target normal velocity (constant over the sweeps).

    The target is -S/dt, except that an overlap (S < 0) is pushed out at no more than
    ``push_out`` (:func:`normal_target`)."""
    m = ci.shape[0]
    an_k = np.empty(m)
    at_k = np.empty(m)
    target_k = np.empty(m)
    for k in range(m):
        i = ci[k]
        rj = r[cj[k]]
        if i >= 0:
            ri = r[i]
            an = inv_m[i] + inv_m[cj[k]]
            an_k[k] = an
            at_k[k] = an + ri * ri * inv_I[i] + rj * rj * inv_I[cj[k]]
        else:
            an = inv_m[cj[k]]
            an_k[k] = an
            at_k[k] = an + rj * rj * inv_I[cj[k]]
        target_k[k] = normal_target(gap[k], dt, push_out)
    return an_k, at_k, target_k


@jit
def _apply_warm_start(ci, cj, nrm, v, w, inv_m, r, inv_I, P):
    """Add the warm-start impulses to v, w so that they are consistent with P."""
    m = ci.shape[0]
    for k in range(m):
        i = ci[k]
        j = cj[k]
        nx, ny, nz = nrm[k, 0], nrm[k, 1], nrm[k, 2]
        px, py, pz = P[k, 0], P[k, 1], P[k, 2]
        v[j, 0] += inv_m[j] * px
        v[j, 1] += inv_m[j] * py
        v[j, 2] += inv_m[j] * pz
        c = -r[j] * inv_I[j]
        w[j, 0] += c * (ny * pz - nz * py)
        w[j, 1] += c * (nz * px - nx * pz)
        w[j, 2] += c * (nx * py - ny * px)
        if i >= 0:
            v[i, 0] -= inv_m[i] * px
            v[i, 1] -= inv_m[i] * py
            v[i, 2] -= inv_m[i] * pz
            c = -r[i] * inv_I[i]
            w[i, 0] += c * (ny * pz - nz * py)
            w[i, 1] += c * (nz * px - nx * pz)
            w[i, 2] += c * (nx * py - ny * px)


@jit
def _sweep(k0, k1, ci, cj, nrm, v, w, inv_m, r, inv_I, v_wall, mu, P, an_k, at_k, target_k, omega):
    """One Gauss-Seidel pass over contacts k0 <= k < k1; returns (sum |dP|, sum |P|, largest
    normal-velocity residual before the updates, see the module docstring).

    Each contact's exact single-contact solution q (all other impulses
    frozen) is over-relaxed to P + omega (q - P) and projected back onto the
    Coulomb cone (P_n >= 0, |P_t| <= mu P_n), so every iterate is admissible;
    omega = 1 is the plain nonlinear Gauss-Seidel update, bit for bit.
    """
    dsum = 0.0
    psum = 0.0
    vres = 0.0
    for k in range(k0, k1):
        i = ci[k]
        j = cj[k]
        nx, ny, nz = nrm[k, 0], nrm[k, 1], nrm[k, 2]
        rj = r[j]
        ux = v[j, 0] - rj * (w[j, 1] * nz - w[j, 2] * ny)
        uy = v[j, 1] - rj * (w[j, 2] * nx - w[j, 0] * nz)
        uz = v[j, 2] - rj * (w[j, 0] * ny - w[j, 1] * nx)
        if i >= 0:
            ri = r[i]
            ux -= v[i, 0] + ri * (w[i, 1] * nz - w[i, 2] * ny)
            uy -= v[i, 1] + ri * (w[i, 2] * nx - w[i, 0] * nz)
            uz -= v[i, 2] + ri * (w[i, 0] * ny - w[i, 1] * nx)
        else:
            uz -= v_wall
        an = an_k[k]
        at = at_k[k]
        px, py, pz = P[k, 0], P[k, 1], P[k, 2]
        pn = px * nx + py * ny + pz * nz
        du = ux * nx + uy * ny + uz * nz - target_k[k]
        if pn > 0.0:
            du = abs(du)
        else:
            du = -du
        if du > vres:
            vres = du
        # u0: relative velocity without this contact's own impulse
        u0x = ux - at * px - (an - at) * pn * nx
        u0y = uy - at * py - (an - at) * pn * ny
        u0z = uz - at * pz - (an - at) * pn * nz
        u0n = u0x * nx + u0y * ny + u0z * nz
        qn, qt0, qt1, qt2 = _single_contact(u0n, u0x - u0n * nx, u0y - u0n * ny,
                                            u0z - u0n * nz, an, at, target_k[k], mu)
        qx = qn * nx + qt0
        qy = qn * ny + qt1
        qz = qn * nz + qt2
        if omega != 1.0:
            qx = px + omega * (qx - px)
            qy = py + omega * (qy - py)
            qz = pz + omega * (qz - pz)
            qn = qx * nx + qy * ny + qz * nz
            if qn <= 0.0:
                qx = 0.0
                qy = 0.0
                qz = 0.0
            else:
                tx = qx - qn * nx
                ty = qy - qn * ny
                tz = qz - qn * nz
                tt2 = tx * tx + ty * ty + tz * tz
                lim = mu * qn
                if tt2 > lim * lim:
                    s = lim / np.sqrt(tt2)
                    qx = qn * nx + s * tx
                    qy = qn * ny + s * ty
                    qz = qn * nz + s * tz
        dx, dy, dz = qx - px, qy - py, qz - pz
        psum += abs(qx) + abs(qy) + abs(qz)
        if dx == 0.0 and dy == 0.0 and dz == 0.0:
            continue  # an open contact that stays open (or a converged one): nothing to apply
        P[k, 0], P[k, 1], P[k, 2] = qx, qy, qz
        dsum += abs(dx) + abs(dy) + abs(dz)
        v[j, 0] += inv_m[j] * dx
        v[j, 1] += inv_m[j] * dy
        v[j, 2] += inv_m[j] * dz
        c = -rj * inv_I[j]
        w[j, 0] += c * (ny * dz - nz * dy)
        w[j, 1] += c * (nz * dx - nx * dz)
        w[j, 2] += c * (nx * dy - ny * dx)
        if i >= 0:
            v[i, 0] -= inv_m[i] * dx
            v[i, 1] -= inv_m[i] * dy
            v[i, 2] -= inv_m[i] * dz
            c = -r[i] * inv_I[i]
            w[i, 0] += c * (ny * dz - nz * dy)
            w[i, 1] += c * (nz * dx - nx * dz)
            w[i, 2] += c * (nx * dy - ny * dx)
    return dsum, psum, vres


@jit
def gs_solve_nb(ci, cj, nrm, gap, v, w, inv_m, r, inv_I, v_wall, dt, mu, tol, max_iter, P, omega=1.0,
                gap_tol=0.0, push_out=np.inf):
    """Solve the contact impulses in place; returns (sweeps, relative change).

    ci, cj: (m,) contact beads (ci = -1 wall); nrm: (m, 3); gap: (m,);
    v, w: (n, 3) velocities / angular velocities holding the free (impulse-free)
    end-of-step values on entry and the constrained values on exit;
    inv_m, inv_I, r: (n,); P: (m, 3) impulses, warm start on entry, result on exit;
    omega: relaxation factor of each contact update (1: Gauss-Seidel, in (1, 2):
    projected successive over-relaxation, see the module docstring);
    gap_tol: > 0 adds the residual test (largest normal-velocity residual x dt <= gap_tol, R0);
    push_out: largest separation velocity [R0/t_g] the target gives an overlap (inf: -S/dt,
    the original solver; 0: Moreau's u_n >= 0), see :func:`normal_target`.
    """
    m = ci.shape[0]
    an_k, at_k, target_k = _contact_constants(ci, cj, gap, inv_m, r, inv_I, dt, push_out)
    _apply_warm_start(ci, cj, nrm, v, w, inv_m, r, inv_I, P)
    rel = 0.0
    it = 0
    while it < max_iter:
        it += 1
        dsum, psum, vres = _sweep(0, m, ci, cj, nrm, v, w, inv_m, r, inv_I, v_wall, mu, P, an_k, at_k, target_k,
                                  omega)
        rel = _relative_change(dsum, psum, omega)
        if rel <= tol and (gap_tol <= 0.0 or vres * dt <= gap_tol):
            break
    return it, rel


@pjit
def gs_solve_slabs_nb(ci, cj, nrm, gap, v, w, inv_m, r, inv_I, v_wall, dt, mu, tol, max_iter, P, bounds,
                      omega=1.0, gap_tol=0.0, push_out=np.inf):
    """:func:`gs_solve_nb` with the slabs of one parity swept in parallel.

    The contacts come grouped by slab: slab s holds contacts bounds[s] <= k <
    bounds[s + 1], the even slabs first, then the odd ones (see
    :func:`slab_order`). Slabs of the same parity share no bead, so sweeping
    them at the same time is the serial sweep of this order: the impulses do
    not depend on the number of threads. The convergence sums add the slabs'
    partial sums in slab order.
    """
    nslab = bounds.shape[0] - 1
    an_k, at_k, target_k = _contact_constants(ci, cj, gap, inv_m, r, inv_I, dt, push_out)
    _apply_warm_start(ci, cj, nrm, v, w, inv_m, r, inv_I, P)
    ds = np.zeros(nslab)
    ps = np.zeros(nslab)
    vs = np.zeros(nslab)
    neven = (nslab + 1) // 2
    rel = 0.0
    it = 0
    while it < max_iter:
        it += 1
        for s in prange(neven):
            ds[s], ps[s], vs[s] = _sweep(bounds[s], bounds[s + 1], ci, cj, nrm, v, w, inv_m, r, inv_I, v_wall, mu,
                                  P, an_k, at_k, target_k, omega)
        for s in prange(neven, nslab):
            ds[s], ps[s], vs[s] = _sweep(bounds[s], bounds[s + 1], ci, cj, nrm, v, w, inv_m, r, inv_I, v_wall, mu,
                                  P, an_k, at_k, target_k, omega)
        dsum = 0.0
        psum = 0.0
        vres = 0.0
        for s in range(nslab):
            dsum += ds[s]
            psum += ps[s]
            vres = max(vres, vs[s])
        rel = _relative_change(dsum, psum, omega)
        if rel <= tol and (gap_tol <= 0.0 or vres * dt <= gap_tol):
            break
    return it, rel


@jit
def gs_solve_slabs_serial_nb(ci, cj, nrm, gap, v, w, inv_m, r, inv_I, v_wall, dt, mu, tol, max_iter, P, bounds,
                             omega=1.0, gap_tol=0.0, push_out=np.inf):
    """:func:`gs_solve_slabs_nb` compiled without threads (the same bits, none of the cost of
    starting parallel loops): for runs on one thread."""
    nslab = bounds.shape[0] - 1
    an_k, at_k, target_k = _contact_constants(ci, cj, gap, inv_m, r, inv_I, dt, push_out)
    _apply_warm_start(ci, cj, nrm, v, w, inv_m, r, inv_I, P)
    ds = np.zeros(nslab)
    ps = np.zeros(nslab)
    vs = np.zeros(nslab)
    neven = (nslab + 1) // 2
    rel = 0.0
    it = 0
    while it < max_iter:
        it += 1
        for s in range(neven):
            ds[s], ps[s], vs[s] = _sweep(bounds[s], bounds[s + 1], ci, cj, nrm, v, w, inv_m, r, inv_I, v_wall, mu,
                                  P, an_k, at_k, target_k, omega)
        for s in range(neven, nslab):
            ds[s], ps[s], vs[s] = _sweep(bounds[s], bounds[s + 1], ci, cj, nrm, v, w, inv_m, r, inv_I, v_wall, mu,
                                  P, an_k, at_k, target_k, omega)
        dsum = 0.0
        psum = 0.0
        vres = 0.0
        for s in range(nslab):
            dsum += ds[s]
            psum += ps[s]
            vres = max(vres, vs[s])
        rel = _relative_change(dsum, psum, omega)
        if rel <= tol and (gap_tol <= 0.0 or vres * dt <= gap_tol):
            break
    return it, rel


def slab_order(x_contact: np.ndarray, lx: float, reach: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Order of contacts for :func:`gs_solve_slabs_nb`, or None where the box is too narrow.

    x_contact: (m,) x coordinate in [0, lx) of each contact's first bead (bead
    j for wall contacts); reach: an upper bound on the x distance between the
    two beads of a contact (2 r_max + alert). The box is cut into an even
    number (>= 4) of slabs along x, each at least 2 reach wide, so that two
    slabs of the same parity never touch one bead, even across the periodic
    face. Returns (perm, bounds): contacts perm[bounds[s]:bounds[s + 1]] form
    slab s, the even slabs first, each in its input order (stable).
    """
    nslab = 2 * int(lx // (4.0 * reach))
    if nslab < 4:
        return None
    perm = np.empty(x_contact.size, np.int64)
    bounds = np.zeros(nslab + 1, np.int64)
    _slab_sort_nb(np.ascontiguousarray(x_contact, dtype=np.float64), nslab / lx, nslab, perm, bounds)
    return perm, bounds


@jit
def _slab_sort_nb(xc, scale, nslab, perm, bounds):
    """Stable counting sort of the contacts by slab rank (even slabs first, then odd)."""
    m = xc.shape[0]
    rank = np.empty(m, np.int64)
    half = nslab // 2
    for k in range(m):
        sl = int(xc[k] * scale)
        if sl > nslab - 1:
            sl = nslab - 1
        if sl < 0:
            sl = 0
        rk = (sl % 2) * half + sl // 2
        rank[k] = rk
        bounds[rk + 1] += 1
    for s in range(nslab):
        bounds[s + 1] += bounds[s]
    fill = bounds[:nslab].copy()
    for k in range(m):
        rk = rank[k]
        perm[fill[rk]] = k
        fill[rk] += 1


def _contact_velocity_np(k, ci, cj, nrm, v, w, r, v_wall):
    i, j, n = ci[k], cj[k], nrm[k]
    u = v[j] + np.cross(w[j], -r[j] * n)
    if i >= 0:
        u = u - (v[i] + np.cross(w[i], r[i] * n))
    else:
        u = u - np.array([0.0, 0.0, v_wall])
    return u


def gs_solve_numpy(ci, cj, nrm, gap, v, w, inv_m, r, inv_I, v_wall, dt, mu, tol, max_iter, P, omega=1.0,
                   gap_tol=0.0, push_out=np.inf):
    """Plain NumPy twin of :func:`gs_solve_nb` (same arguments, same in-place semantics)."""

    def apply(k, dP):
        i, j, n = ci[k], cj[k], nrm[k]
        v[j] += inv_m[j] * dP
        w[j] += inv_I[j] * np.cross(-r[j] * n, dP)
        if i >= 0:
            v[i] -= inv_m[i] * dP
            w[i] += inv_I[i] * np.cross(r[i] * n, -dP)

    m = len(ci)
    for k in range(m):
        apply(k, P[k].copy())
    rel, it = 0.0, 0
    while it < max_iter:
        it += 1
        dsum = psum = vres = 0.0
        for k in range(m):
            i, j, n = ci[k], cj[k], nrm[k]
            target = normal_target(float(gap[k]), dt, push_out)
            un = _contact_velocity_np(k, ci, cj, nrm, v, w, r, v_wall) @ n - target
            vres = max(vres, abs(un) if P[k] @ n > 0.0 else -un)
            an = inv_m[j] + (inv_m[i] if i >= 0 else 0.0)
            at = an + r[j] ** 2 * inv_I[j] + (r[i] ** 2 * inv_I[i] if i >= 0 else 0.0)
            Wk = an * np.outer(n, n) + at * (np.eye(3) - np.outer(n, n))
            u0 = _contact_velocity_np(k, ci, cj, nrm, v, w, r, v_wall) - Wk @ P[k]
            u0n = u0 @ n
            u0t = u0 - u0n * n
            if u0n >= target:
                q = np.zeros(3)
            else:
                pn = (target - u0n) / an
                pt = -u0t / at
                if np.linalg.norm(pt) > mu * pn:
                    pt = -mu * pn * u0t / np.linalg.norm(u0t)
                q = pn * n + pt
            if omega != 1.0:
                # over-relax, then project onto the cone P_n >= 0, |P_t| <= mu P_n
                q = P[k] + omega * (q - P[k])
                qn = q @ n
                if qn <= 0.0:
                    q = np.zeros(3)
                else:
                    qt = q - qn * n
                    if np.linalg.norm(qt) > mu * qn:
                        qt = qt * (mu * qn / np.linalg.norm(qt))
                    q = qn * n + qt
            dP = q - P[k]
            P[k] = q
            dsum += np.abs(dP).sum()
            psum += np.abs(q).sum()
            apply(k, dP)
        rel = _relative_change(dsum, psum, omega)
        if rel <= tol and (gap_tol <= 0.0 or vres * dt <= gap_tol):
            break
    return it, rel
