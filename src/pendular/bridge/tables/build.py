"""Building a table from the exact solver, and measuring its errors against it.

The S* grid is filled by continuation of the fold along theta (:func:`_fold_grid`),
then the q lines of every volume from S = 0 (:func:`build_table`); the errors
are measured at seeded off-grid points (:func:`measure_errors`).
"""

from __future__ import annotations

import math
import time
import types

import numba
import numpy as np

from pendular.bridge import profile as _exact
from pendular.bridge.tables.grid import _assemble, _axes, _sstar_axes, gap_from_q
from pendular.bridge.tables.evaluate import _swx_consts
from pendular.bridge.tables.lookups import (_BLOCK, _STATUS_DEFERRED, _sliding_block, _sliding_deferred,
                                            pinned_lookup, rupture_lookup)
from pendular.bridge.tables.numpy_twins import _needs_exact_np, beta_ref, pscale
from pendular.bridge.tables.spec import PRESETS, BridgeTable, SolverFns, TableSpec
from pendular.errors import NoSolutionError

# Build kernels. Their bodies call the solver through the module globals _b_sliding,
# _b_rupture and _b_fold_from. For the default solver they are compiled once and cached on
# disk like every other kernel (a rebuild does not recompile them); for another solver
# (tests, experiments) the same bodies are rebound to its functions and compiled uncached.
_b_sliding = _exact.sliding_nb
_b_rupture = _exact.rupture_nb
_b_fold_from = _exact.fold_from_nb


def _rupture_grid_body(V, theta):
    n = V.shape[0]
    res = np.empty((n, 8))
    for i in numba.prange(n):
        o = _b_rupture(V[i], theta[i])
        for k in range(8):
            res[i, k] = o[k]
    return res


def _sliding_lines_body(V, theta, S):
    # one line in q per row, warm-started from its previous node
    nl, nq = S.shape
    res = np.empty((nl, nq, 7))
    for l in numba.prange(nl):
        r0 = -1.0
        pg = 0.0
        for j in range(nq):
            out = _b_sliding(V[l], S[l, j], theta[l], r0, pg)
            if out[0] != 0.0 and j > 0:
                out = _b_sliding(V[l], S[l, j], theta[l], -1.0, 0.0)
            for k in range(7):
                res[l, j, k] = out[k]
            if out[0] == 0.0:
                r0 = out[4]
                pg = out[1]
    return res


def _fold_rows_body(V, theta):
    # S* along each row (fixed V) by continuation in theta: Newton on the fold system
    # from the linear extrapolation of the two previous nodes, accepted only where S*
    # stays close to that extrapolation; else a full solve (flagged in `full`).
    nr = V.shape[0]
    nt = theta.shape[0]
    res = np.empty((nr, nt, 8))
    full = np.zeros((nr, nt), dtype=np.int8)
    for i in numba.prange(nr):
        for j in range(nt):
            ok = False
            if j >= 1:
                w = 0.0
                if j >= 2:
                    w = (theta[j] - theta[j - 1]) / (theta[j - 1] - theta[j - 2])
                r0 = res[i, j - 1, 4]
                pg = res[i, j - 1, 1]
                sg = res[i, j - 1, 7]
                if j >= 2:
                    r0 += w * (r0 - res[i, j - 2, 4])
                    pg += w * (pg - res[i, j - 2, 1])
                    sg += w * (sg - res[i, j - 2, 7])
                if r0 > 0.0 and sg > 0.0:
                    o = _b_fold_from(V[i], theta[j], r0, pg, sg)
                    ok = o[0] == 0.0 and o[7] > 0.0
                    for k in range(8):
                        ok = ok and math.isfinite(o[k])
                    if ok and j >= 2:
                        step = abs(res[i, j - 1, 7] - res[i, j - 2, 7]) * w
                        ok = abs(o[7] - sg) <= _FOLD_DEVIATION * step + 1e-12 * sg
            if not ok:
                o = _b_rupture(V[i], theta[j])
                full[i, j] = 1
            for k in range(8):
                res[i, j, k] = o[k]
    return res, full


_BUILD_BODIES = (_rupture_grid_body, _sliding_lines_body, _fold_rows_body)
_default_build_kernels = None  # compiled (from the disk cache) on the first build


def _make_build_kernels(solver: SolverFns):
    """(rupture_grid, sliding_lines, fold_rows) around ``solver``; fold_rows is None without
    ``solver.fold_from``. Cached on disk for the default solver, compiled afresh for others."""
    global _default_build_kernels
    if (solver.sliding, solver.rupture, solver.fold_from) == (_b_sliding, _b_rupture, _b_fold_from):
        if _default_build_kernels is None:
            _default_build_kernels = tuple(numba.njit(parallel=True, nogil=True, cache=True)(f) for f in _BUILD_BODIES)
        return _default_build_kernels
    env = dict(_rupture_grid_body.__globals__, _b_sliding=solver.sliding, _b_rupture=solver.rupture,
               _b_fold_from=solver.fold_from)
    kernels = [numba.njit(parallel=True, nogil=True)(types.FunctionType(f.__code__, env, f.__name__))
               for f in _BUILD_BODIES]
    if solver.fold_from is None:
        kernels[2] = None
    return tuple(kernels)


_FOLD_DEVIATION = 0.25  # largest change of S* from its linear extrapolation, in units of the last step
_FOLD_WINDOW = 6        # S* nodes on each side of a row's interior peak recomputed by full solves
_FOLD_AGREE = 1e-9      # relative S* agreement of continuation and full solve that ends the window


def _fold_grid(V, theta, kernels, on_rows=None):
    """Rupture folds on the grid V x theta: float64 (nV, ntheta, 8), rows of :func:`rupture_nb`.

    With a continuation kernel, every row is filled in theta from the previous
    nodes, and then checked. The continuation follows the fold that it starts
    on, and near the branch crossing theta_c(V) it can step onto the fold of the
    other branch (the two lie within ~1e-3 of each other). So on every row
    whose S* peaks inside the theta range (the crossing), the ``_FOLD_WINDOW``
    nodes on each side of the peak are recomputed by full solves, and the window
    is widened while a full solve at its edge disagrees with the continuation
    there (by more than ``_FOLD_AGREE``). The last node of every row is always
    recomputed and compared, and a row that fails that check is recomputed
    whole. Result: the same S* as full solves everywhere (to ~1e-12, tested).
    """
    rupture_grid, _, fold_rows = kernels
    nv, nt = V.size, theta.size
    if fold_rows is None:
        out = np.empty((nv, nt, 8))
        for i in range(nv):
            out[i] = rupture_grid(np.full(nt, V[i]), theta)
            if on_rows is not None:
                on_rows(1)
        return out
    chunk = max(1, min(16, nv))
    parts = []
    for i0 in range(0, nv, chunk):
        parts.append(fold_rows(V[i0:i0 + chunk], theta))
        if on_rows is not None:
            on_rows(min(chunk, nv - i0))
    out = np.concatenate([p[0] for p in parts])
    full = np.concatenate([p[1] for p in parts]).astype(bool)

    def solve(nodes):
        # full solves at (row, column) pairs, in one parallel call; returns them
        nodes = [(i, j) for i, j in nodes if not full[i, j]]
        if not nodes:
            return {}
        ii, jj = np.array(nodes).T
        res = rupture_grid(V[ii], theta[jj])
        return {(i, j): res[n] for n, (i, j) in enumerate(nodes)}

    def agrees(cont, exact):
        return exact[0] == 0 and abs(cont[7] - exact[7]) <= _FOLD_AGREE * exact[7]

    def replace(found):
        for (i, j), r in found.items():
            out[i, j] = r
            full[i, j] = True

    # last node of every row
    found = solve([(i, nt - 1) for i in range(nv)])
    bad_rows = [i for (i, j), r in found.items() if not agrees(out[i, j], r)]
    replace(found)
    if bad_rows:
        replace(solve([(i, j) for i in bad_rows for j in range(nt)]))
    # windows around interior peaks, widened until the continuation agrees at both edges
    peak = np.argmax(out[:, :, 7], axis=1)
    lo = {i: max(int(peak[i]) - _FOLD_WINDOW, 0) for i in range(nv) if 0 < peak[i] < nt - 1}
    hi = {i: min(int(peak[i]) + _FOLD_WINDOW, nt - 1) for i in lo}
    todo = [(i, j) for i in lo for j in range(lo[i], hi[i] + 1)]
    while todo:
        cont = {node: out[node].copy() for node in todo}
        found = solve(todo)
        replace(found)
        todo = []
        for i in list(lo):
            for edge, step, bound in ((lo, -1, 0), (hi, 1, nt - 1)):
                j = edge[i]
                if (i, j) in found and not agrees(cont[(i, j)], found[(i, j)]) and j != bound:
                    # the continuation was on another fold at this edge: widen the window
                    new = [min(max(j + step * m, 0), nt - 1) for m in range(1, _FOLD_WINDOW + 1)]
                    edge[i] = new[-1]
                    todo.extend((i, jn) for jn in new)
        todo = sorted(set(todo))
    return out


def _default_solver() -> SolverFns:
    from pendular.bridge import profile  # imported lazily: the solver is only needed to build
    import pendular

    version = getattr(profile, "SOLVER_VERSION", pendular.__version__)
    return SolverFns(profile.sliding_nb, profile.rupture_nb, str(version), profile.fold_from_nb)


def _fail(what, V, S, theta, status):
    raise NoSolutionError(f"exact solver failed while building the table ({what}) at V = {V!r}, "
                          f"S = {S!r}, theta = {theta!r} rad (status {status})")


def build_table(spec: TableSpec | str = "default", progress: bool = True, *,
                solver: SolverFns | None = None) -> BridgeTable:
    """Fill a table from the exact solver on the grid of ``spec`` and measure its error.

    Wall time on 2 cores: see ``table_info(tab)["build_time_s"]``. ``solver``
    defaults to :mod:`pendular.bridge.profile`. Raises NoSolutionError if the
    solver fails at any node (no NaN is ever stored).
    """
    spec = PRESETS[spec] if isinstance(spec, str) else spec
    solver = solver or _default_solver()
    t_start = time.perf_counter()
    kernels = _make_build_kernels(solver)
    rupture_grid, sliding_lines, _ = kernels
    x, q, t = _axes(spec)
    xs, ts = _sstar_axes(spec)
    k = spec.s_refine
    V = np.exp(x)
    Vs = np.exp(xs)
    sstar = np.empty((xs.size, ts.size))
    p = np.empty((spec.nx, spec.nq, spec.ntheta))
    b = np.empty_like(p)
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=xs.size + spec.nx, desc="bridge table", unit="V")
    try:
        # the rupture folds on the fine S* grid
        folds = _fold_grid(Vs, ts, kernels, on_rows=bar.update if bar is not None else None)
        bad = (folds[:, :, 0] != 0) | ~np.all(np.isfinite(folds), axis=2) | ~(folds[:, :, 7] > 0)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            _fail("rupture gap", Vs[i], np.nan, ts[j], folds[i, j, 0])
        sstar[:] = folds[:, :, 7]
        for i in range(spec.nx):
            # then the q lines of each volume, ending at the fold bridges of the coarse nodes
            fold = folds[i * k, ::k]
            S = gap_from_q(q[None, :], V[i], fold[:, 7][:, None])
            S[:, 0] = 0.0
            S[:, -1] = fold[:, 7]
            # q = 1 is the fold itself (singular Jacobian there): take the fold bridge
            res = np.empty((spec.ntheta, spec.nq, 7))
            res[:, :-1] = sliding_lines(np.full(spec.ntheta, V[i]), t, np.ascontiguousarray(S[:, :-1]))
            res[:, -1] = fold[:, :7]
            bad = (res[:, :, 0] != 0) | ~np.all(np.isfinite(res[:, :, 1:3]), axis=2)
            if bad.any():
                m, j = np.argwhere(bad)[0]
                _fail("sliding bridge", V[i], S[m, j], t[m], res[m, j, 0])
            p[i] = (res[:, :, 1] * pscale(V[i], S)).T
            b[i] = ((res[:, :, 2] / beta_ref(V[i], S) - 1.0) / V[i] ** 0.25).T
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    tab = _assemble(spec, p, b, sstar / np.cbrt(Vs)[:, None], build_time_s=0.0)
    errors = measure_errors(tab, spec, solver, kernels=kernels)
    build_time = time.perf_counter() - t_start
    return tab._replace(build_time_s=build_time, **errors)


# The check lookups of measure_errors: serial kernels, the same lookups point for point as
# sliding_lookup_many (in blocks of _BLOCK), rupture_lookup_many and pinned_lookup_many, so the
# measured errors are the same to the bit. A few thousand points take milliseconds; the main job
# calls none of the parallel array kernels, and on a first run these two compile in 26 s CPU
# where the three parallel ones took 30 s (session 9; most of it is the lookup code itself).
@numba.njit(cache=True, nogil=True)
def _rupture_checks(tab, V, theta):
    n = V.shape[0]
    s = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    for i in range(n):
        s[i], status[i] = rupture_lookup(tab, V[i], theta[i])
    return s, status


@numba.njit(cache=True, nogil=True)
def _lookup_checks(tab, V, S, theta, beta_exact):
    # sliding (P, beta, status) at (V, S, theta); pinned (theta, status) from the exact beta
    n = V.shape[0]
    P = np.empty(n)
    beta = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    swc = _swx_consts(tab.hxs)
    for lo in range(0, n, _BLOCK):
        _sliding_block(tab, swc, V, S, theta, lo, min(n, lo + _BLOCK), P, beta, status, True)
    for i in range(n):
        if status[i] == _STATUS_DEFERRED:
            _sliding_deferred(V, S, theta, P, beta, status, True, i)
    th = np.empty(n)
    st_p = np.empty(n, dtype=np.int64)
    for i in range(n):
        th[i], _, st_p[i] = pinned_lookup(tab, V[i], S[i], beta_exact[i], theta[i])
    return P, beta, status, th, st_p


def sample_points(tab: BridgeTable, n: int, seed: int, theta_max: float, solver: SolverFns, *, kernels=None):
    """Seeded random off-grid points over the table domain with exact solver values.

    A quarter of the points have S = 0 (the plane the lattice runs use); the rest
    have S uniform in q in [0, 1). Returns dict of arrays V, S, theta, P, beta, Sstar.
    """
    rng = np.random.default_rng(seed)
    x = rng.uniform(tab.x0, tab.x_max, n)
    th = rng.uniform(tab.t0, min(theta_max, tab.t_max), n)
    q = rng.uniform(0.0, 1.0, n)
    q[: n // 4] = 0.0
    V = np.exp(x)
    # compiling the parallel build kernels costs seconds: reuse the build's own
    rupture_grid, sliding_lines, _ = kernels or _make_build_kernels(solver)
    fold = rupture_grid(V, th)
    if np.any(fold[:, 0] != 0):
        i = int(np.flatnonzero(fold[:, 0])[0])
        _fail("rupture gap at a check point", V[i], np.nan, th[i], fold[i, 0])
    sstar = fold[:, 7]
    # q up to 1 under the smaller of the exact and the tabulated S*, so a point is
    # never beyond the table's (slightly different) rupture gap
    s_tab, _ = _rupture_checks(tab, V, th)
    S = gap_from_q(q, V, np.minimum(sstar, s_tab))
    S[q == 0] = 0.0
    res = sliding_lines(V, th, S[:, None].copy())[:, 0, :]
    ok = res[:, 0] == 0
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        _fail("sliding bridge at a check point", V[i], S[i], th[i], res[i, 0])
    return dict(V=V, S=S, theta=th, P=res[:, 1], beta=res[:, 2], Sstar=sstar, Sstar_tab=s_tab)


def measure_errors(tab: BridgeTable, spec: TableSpec, solver: SolverFns, *, kernels=None) -> dict:
    """Interpolation errors vs the exact solver at ``spec.n_check`` random off-grid points.

    Relative errors in P (to max(|P|, 1/D), D = sqrt(S^2 + 2V/pi), as P crosses zero), beta, S*;
    absolute error [rad] in theta recovered from
    the exact beta by the pinned inversion. Returns the err_* fields of BridgeTable.
    """
    pts = sample_points(tab, spec.n_check, spec.seed, spec.check_theta_max, solver, kernels=kernels)
    V, S, th = pts["V"], pts["S"], pts["theta"]
    P, beta, st, thp, stp = _lookup_checks(tab, V, S, th, pts["beta"])
    sl = pts["Sstar_tab"]
    if np.any(st != 0):
        raise NoSolutionError(f"table lookup failed at {np.count_nonzero(st)} check points (status {np.unique(st)})")
    # P crosses zero (bulging bridges at large V, theta): relative to |P| or, where
    # that is smaller, to the bridge's pressure scale 1/D, D = sqrt(S^2 + 2V/pi)
    eP = np.abs(P - pts["P"]) / np.maximum(np.abs(pts["P"]), 1.0 / pscale(V, S))
    eb = np.abs(beta / pts["beta"] - 1.0)
    es = np.abs(sl / pts["Sstar"] - 1.0)
    okp = stp == 0  # exact beta may invert to just outside the range at the theta edges
    et = np.abs(thp - th)[okp]
    zero = S == 0

    def rms(a):
        return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")

    band = _needs_exact_np(tab, np.log(V), S, th)
    return dict(n_check=float(V.size), band_frac=float(band.mean()), err_P_max=float(eP.max()), err_P_rms=rms(eP),
                err_P0_max=float(eP[zero].max()) if zero.any() else float("nan"),
                err_beta_max=float(eb.max()), err_beta_rms=rms(eb),
                err_theta_max=float(et.max()) if et.size else float("nan"), err_theta_rms=rms(et),
                err_Sstar_max=float(es.max()), err_Sstar_rms=rms(es))
