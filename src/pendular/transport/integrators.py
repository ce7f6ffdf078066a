"""Time integrators of the bridge-volume ODE, registered by name.

The ODE is dV/dt = F(V) = -L P(V), with L the (conductance-weighted) graph
Laplacian of the bridge network or of the mean field, and P(V) the trial
pressure of the contact-line return mapping evaluated from the *committed*
state (a pure function of V within a step; docs/DESIGN.md "Hysteresis").
Every scheme below evaluates trials at each stage and commits the return-mapped
state only when a step is accepted, so theta stays in [theta_r, theta_a].

Conservation: every stage increment is a linear combination of flux vectors
F, each of which sums to zero over the bridges (bead sums: sum_i F_i =
sum_a C_a (n_a Sigma_a - n_a Sigma_a)); stages are stored as increments
D = Y - V_n so the total volume changes only by the round-off of those sums.

Stiffness bound: the Jacobian -L diag(dP/dV) has real non-positive eigenvalues
(it is similar to -K^1/2 L K^1/2, K = diag(dP/dV) >= 0). With L = diag(w) -
B^T C B (bead sums; B^T C B is positive semi-definite) its spectral radius is
at most rho = max_i w_i |dP/dV|_i, w_i = sum of C_a n_a over the bridge's beads
(``BridgeNetwork.spectral_weight``: 12 C on the cubic lattice, where 12 C is
the exact top eigenvalue of L; Gershgorin's 2 deg_i gives 20 C), and
C <N_c> max_i |dP/dV|_i for the mean field (||I - 11^T/n|| = 1), both times
``TransportParams.rho_safety`` (1.2) for the change of dP/dV within a step. |dP/dV| is bounded by
one-sided differences of the trial pressure on both sides of the committed
volume, so the kink at a mode switch is covered. RKC keeps a bound over up to
``TransportParams.rho_every`` steps while successive bounds agree, and evaluates it
afresh after any rejected step (:class:`RKC2`); forward Euler, whose step is 2/rho
itself, evaluates it at every step.

Moving gaps: with ``TransportProblem.gaps`` set, the trial pressures of a stage are taken at
the gaps of that stage's time (``TransportProblem.at_time``; RKC: t + c_j h, :func:`rkc_abscissae`;
the commit at t + h, with the last stage's gaps, so first-same-as-last still holds bit for bit;
RKC2 takes no first-order landing steps then),
and the stiffness bound and restored pressures at the committed time. The flux is a function of
the pressures only, so conservation is unchanged.

A scheme is a class with ``name``, ``order``, ``__init__(problem)`` and
``step(state, t_stop)`` (one accepted step, not beyond t_stop), registered
with :func:`register`.
"""

from __future__ import annotations

import math

import numpy as np

from pendular.backends.protocol import FAIL_NONFINITE, FAIL_TABLE, FAIL_VOLUME
from pendular.errors import ConfigError
from pendular.transport.state import IntegrationError

__all__ = ["INTEGRATORS", "register", "get_integrator", "TransportProblem", "rkc_coefficients", "rkc1_coefficients",
           "rkc_abscissae"]

INTEGRATORS: dict = {}

_REASON = {FAIL_VOLUME: "a bridge volume would become <= 0",
           FAIL_TABLE: "a bridge left the bridge table (no bridge for its V, S)",
           FAIL_NONFINITE: "NaN/inf in a pressure or flux"}


_MODE = {1: "advancing", 0: "pinned", -1: "receding"}


def _per_bridge(a, i: int) -> float:
    a = np.asarray(a, dtype=np.float64).ravel()
    return float(a[i] if a.size > 1 else a[0])


def _at_volume_limit(st, i: int, pb) -> str:
    """Words for a bridge that left the table at its largest volume (''  otherwise)."""
    tab = getattr(pb, "tab", None) if pb is not None else None
    if tab is None or not hasattr(tab, "x_max"):
        return ""
    net = pb.net
    xi = _per_bridge(getattr(net, "xi", 1.0), i)
    S = _per_bridge(getattr(net, "S", 0.0), i)
    v_max = math.exp(tab.x_max) * xi ** 3
    V = float(st.V[i])
    if V < v_max * (1.0 - 1e-6):
        return ""
    text = (f"; it has grown to the table's largest volume V_max = {v_max:.4g} R0^3 (mean volume "
            f"{float(np.mean(st.V)):.3g} R0^3). Beyond it the pendular model (isolated bridges) no longer holds: "
            f"such a bridge merges with its neighbours")
    if int(st.mode[i]) == 1:
        try:
            from pendular.bridge import tables as T

            _, k, status = T.sliding_dPdV(tab, V / xi ** 3 * (1.0 - 1e-6), S / xi, float(st.theta[i]))
        except (ValueError, ArithmeticError):
            status = -1
        if status == 0 and k < 0:
            text += (f". On the advancing branch at theta = {math.degrees(float(st.theta[i])):.4g} deg dP/dV = "
                     f"{k / xi ** 4:.3g} < 0 (a bulging bridge: its pressure falls as it grows), so a growing bridge "
                     f"draws in ever more liquid (coarsening) until it reaches V_max")
    return text


def _underflow_reason(st, params, bad: int, code: int, err: float, rho: float, pb=None) -> str:
    """In physical words, why the step had to shrink to round-off: the bridge whose trial failed, or the error."""
    if bad >= 0:
        i = int(bad)
        mode = _MODE.get(int(st.mode[i]), str(int(st.mode[i])))
        limit = _at_volume_limit(st, i, pb) if code == FAIL_TABLE else ""
        return (f"every trial step, however short, failed for bridge {i} ({mode}, V = {st.V[i]:.6g} R0^3, "
                f"theta = {math.degrees(float(st.theta[i])):.4g} deg, beta = {math.degrees(float(st.beta[i])):.4g} "
                f"deg, P = {float(st.P[i]):.6g} gamma/R0): {_REASON.get(code, 'failure')}{limit}")
    if math.isfinite(err):
        return (f"the error estimate stayed above the tolerance (err = {err:.3g} x rtol = {params.rtol:g}) "
                f"for every step length; stiffness bound rho = {rho:.3g}, so P(V) is not smooth "
                f"enough here for the error control (a kink or jump of P at some bridge)")
    return "no step was attempted"


def register(name: str, citation: str = ""):
    """Class decorator adding an integrator to :data:`INTEGRATORS` under ``name``."""
    def deco(cls):
        cls.name = name
        cls.citation = citation
        INTEGRATORS[name] = cls
        return cls
    return deco


def get_integrator(name: str):
    """Integrator class by name; ConfigError listing the known names otherwise."""
    try:
        return INTEGRATORS[name]
    except KeyError:
        raise ConfigError(f"integrator = {name!r} is not one of {', '.join(sorted(INTEGRATORS))}") from None


class TransportProblem:
    """Everything fixed during a run: network, table, backend, model and parameters.

    model: "network" (bead sums) or "meanfield" (dV_i/dt = C <N_c> (<P> - P_i)).
    gaps: None (static gaps: the network's S) or a gap path with ``at(t, S_out)`` (e.g.
    :class:`pendular.simulation.moving.LinearGaps`) writing the gaps at time t into the network's
    own writeable (n,) S in place; if it has ``upper(S_out)`` that is written first, so the fast
    S = 0 law is partitioned on the largest gaps (only bridges whose gap stays 0 take it).
    Holds the per-bead work array Sigma (m,).
    """

    def __init__(self, network, tab, params, *, model="network", backend=None, atol=None, gaps=None):
        from pendular.backends import get_backend

        if model not in ("network", "meanfield"):
            raise ConfigError(f"model = {model!r} is not one of network, meanfield")
        if gaps is not None:
            S = getattr(network, "S", None)
            if (not isinstance(S, np.ndarray) or S.dtype != np.float64 or S.shape != (network.n_bridges,)
                    or not S.flags.writeable or getattr(network, "lattice_L", 0)):
                raise ConfigError("moving gaps need a BridgeNetwork with its own writeable (n,) float64 S "
                                  "(make_network(..., S=np.array(...)))")
            if not callable(getattr(gaps, "at", None)):
                raise ConfigError("gaps must have a method at(t, S_out) writing the gaps at time t")
            if callable(getattr(gaps, "upper", None)):
                gaps.upper(S)   # the fast law's partition (below) sees every gap that is ever nonzero
        #: None (static gaps) or the gap path: ``gaps.at(t, S_out)`` writes the gaps at time t
        #: into ``net.S`` (see :meth:`at_time`)
        self.gaps = gaps
        self._t_gaps = None     # the time the network's S was last written for
        self.net = network
        self.tab = tab
        self.params = params
        self.model = model
        self.model_id = 0 if model == "network" else 1
        self.backend = get_backend("numba" if backend is None else backend)
        self.CNc = params.C_meanfield * network.mean_coordination()
        self.rho_factor = params.rho_safety * (1.0 if self.model_id == 0 else self.CNc)
        self.atol = atol
        # what means over bridges divide by: the global count (an MPI rank's network holds only its part)
        self.n_global = int(getattr(network, "n_global", network.n_bridges))
        self.Sigma = np.zeros(network.n_beads if self.model_id == 0 else 1)
        self.Pbar = 0.0
        # per-run fast trial tables where the backend has them and the run is eligible
        # (S = 0, xi = 1: set-up B); None = the general path (backends/numba_backend.py)
        make_fast = getattr(self.backend, "fast_path", None)
        self.fast = make_fast(tab, network, params) if make_fast is not None else None
        self._fast_kw = {} if self.fast is None else {"fast": self.fast}
        #: ``event(st, index) -> bool``: whether the failed trial of bridge ``index`` is an event of
        #: the engine (a bridge that reached its rupture gap) rather than a step that was too long.
        self.event = None

    def at_time(self, t):
        """Put the network's gaps at time ``t`` (a no-op for static gaps, and when already there).

        The integrators call it before every trial, stiffness bound and commit with the stage's
        time, so the trial stays a pure function of the committed state and S(t).
        """
        if self.gaps is not None and t != self._t_gaps:
            self.gaps.at(t, self.net.S)
            self._t_gaps = t

    def adopt(self, st):
        """Put the sliding bridges of ``st`` on the fast path's own sliding branch (if one runs).

        beta, theta, P move by the fast path's resampling error (~1e-7). Without this, a
        bridge whose beta came from the general table (initial_state) and that gains 1e-13
        of its volume would be read as pinned, by the fast path's slightly different
        beta_a(V), instead of going on advancing. Idempotent, so restarts stay bit-for-bit.
        """
        self.at_time(st.t)
        if self.fast is not None:
            self.backend.project_sliding(self.fast, st.V, st.beta, st.theta, st.mode, st.P)

    # --- building blocks used by the schemes ---------------------------------------------
    def fail(self, st, index, code, when=""):
        """Raise IntegrationError for bridge ``index`` at the state's time."""
        raise IntegrationError(
            f"{_REASON.get(code, 'failure')} at bridge {index} (V = {st.V[index]:.6g}) "
            f"at t = {st.t:.9g}{when}; the last good state is kept",
            t=st.t, index=int(index), reason=_REASON.get(code, "failure"), state=None)

    def check_event(self, st, index, code):
        """Raise IntegrationError(reason="event") if the failed trial of ``index`` is an engine event.

        A bridge whose trial left the table while its committed state lies at its rupture gap
        has ruptured: the engine handles that at the committed state, instead of halving the
        step down to round-off as it approaches the fold. Restores the committed pressures first.
        """
        self.at_time(st.t)     # the event is judged at the committed state, its gaps included
        if code == FAIL_TABLE and self.event is not None and self.event(st, int(index)):
            self.restore_pressures(st)
            raise IntegrationError(f"bridge {index} reached its rupture gap at t = {st.t:.9g}",
                                   t=st.t, index=int(index), reason="event", state=None)

    def flux_prepare(self, P):
        """Bead sums (network) or the mean pressure (mean field) of pressures P."""
        if self.model_id == 0:
            self.backend.bead_sums(self.net, P, self.Sigma)
        else:
            self.Pbar = self.backend.total(P) / self.n_global

    def flux(self, st, P, F):
        """F = dV/dt at pressures P; raises on non-finite fluxes."""
        self.flux_prepare(P)
        bad, code = self.backend.rhs(self.model_id, self.net, P, self.Sigma, self.Pbar, self.CNc, F)
        st.n_rhs += 1
        if bad >= 0:
            self.fail(st, bad, code)

    def trial(self, st, D, cD, P):
        """P = trial pressures at V + cD D; returns (bad, code) without raising."""
        st.n_trials += 1
        p = self.params
        return self.backend.trial_pressures(self.tab, self.net, st.V, D, cD, st.beta, st.theta,
                                            p.theta_r, p.theta_a, P, **self._fast_kw)

    def spectral_bound(self, st):
        """rho >= spectral radius of dF/dV at the committed state (see module docstring)."""
        p = self.params
        self.at_time(st.t)
        st.n_trials += 2
        v, bad, code = self.backend.stiffness(self.model_id, self.tab, self.net, st.V, st.beta,
                                              st.theta, p.theta_r, p.theta_a, st.P, p.fd_rel,
                                              **self._fast_kw)
        if bad >= 0:
            self.fail(st, bad, code, " (stiffness bound)")
        return self.rho_factor * v

    def commit(self, st, D, cD):
        """Accept V + cD D and its return-mapped state (call after a successful trial there)."""
        p = self.params
        st.n_trials += 1
        nbad = self.backend.commit(self.tab, self.net, st.V, D, cD, st.beta, st.theta, st.mode,
                                   p.theta_r, p.theta_a, st.P, **self._fast_kw)
        if nbad:  # cannot happen: the trial at the same volumes succeeded
            raise RuntimeError(f"{nbad} bridges failed at commit after a successful trial")

    def restore_pressures(self, st):
        """Recompute the committed pressures (after a rejected stage overwrote st.P)."""
        self.at_time(st.t)
        bad, code = self.trial(st, st.V, 0.0, st.P)
        if bad >= 0:
            self.fail(st, bad, code)


def _advance_time(st, h, t_stop):
    """t + h, snapped to t_stop when within round-off of it."""
    t_new = st.t + h
    if abs(t_stop - t_new) <= 4e-16 * max(abs(t_stop), 1.0):
        t_new = t_stop
    return t_new


@register("euler", "forward Euler, as used in the model paper (the reference)")
class ForwardEuler:
    """Forward Euler with the step h = cfl * 2 / rho from the Gershgorin spectral bound.

    Linear stability of forward Euler needs h rho_true <= 2; rho >= rho_true, so
    any cfl <= 1 is stable. A step that would make a volume <= 0 is halved.
    Costs per step: 1 flux, 2 trials for the bound, 1 trial + 1 commit.
    """

    order = 1

    def __init__(self, problem: TransportProblem):
        self.pb = problem
        self.F = np.zeros(problem.net.n_bridges)

    def step(self, st, t_stop):
        pb = self.pb
        pb.flux(st, st.P, self.F)
        rho = pb.spectral_bound(st)
        h_stab = pb.params.cfl * 2.0 / rho if rho > 0 else math.inf
        h = min(h_stab, pb.params.h_max, t_stop - st.t)
        if not math.isfinite(h):
            raise IntegrationError("no finite time step: the system is at rest and t_stop is infinite",
                                   t=st.t, index=-1, reason="no finite step")
        for _ in range(60):
            t_new = _advance_time(st, h, t_stop)
            pb.at_time(t_new)
            bad, code = pb.trial(st, self.F, h, st.P)
            if bad < 0:
                break
            pb.check_event(st, bad, code)
            if code == FAIL_NONFINITE:
                pb.restore_pressures(st)
                pb.fail(st, bad, code)
            st.n_rejected += 1
            h *= 0.5
        else:
            pb.restore_pressures(st)
            pb.fail(st, bad, code, " (step halved 60 times)")
        pb.commit(st, self.F, h)       # at t_new: the trial's gaps
        st.t = t_new
        st.h = h
        st.n_steps += 1


def rkc_coefficients(s: int, eps: float = 2.0 / 13.0):
    """Coefficients of the s-stage second-order Runge-Kutta-Chebyshev method (s >= 2).

    Returns (mut1, mu, nu, mut, gt, beta_s): stage 1 is Y1 = Y0 + mut1 h F0 and for
    j = 2..s  Y_j = (1-mu_j-nu_j) Y0 + mu_j Y_{j-1} + nu_j Y_{j-2} + mut_j h F(Y_{j-1})
    + gt_j h F0 (arrays indexed by j); beta_s = (w0 + 1) T_s''(w0) / T_s'(w0) is the
    length of the real stability interval [-beta_s, 0] (about 0.653 s^2).
    Sommeijer, Shampine & Verwer, J. Comput. Appl. Math. 88, 315 (1998); Verwer,
    Hundsdorfer & Sommeijer, Numer. Math. 57, 157 (1990), damping eps = 2/13.
    """
    if s < 2:
        raise ConfigError(f"RKC stage count s = {s} is outside the allowed range [2, inf)")
    w0 = 1.0 + eps / (s * s)
    T = np.zeros(s + 1)
    dT = np.zeros(s + 1)
    ddT = np.zeros(s + 1)
    T[0], T[1] = 1.0, w0
    dT[1] = 1.0
    for j in range(2, s + 1):
        T[j] = 2.0 * w0 * T[j - 1] - T[j - 2]
        dT[j] = 2.0 * T[j - 1] + 2.0 * w0 * dT[j - 1] - dT[j - 2]
        ddT[j] = 4.0 * dT[j - 1] + 2.0 * w0 * ddT[j - 1] - ddT[j - 2]
    w1 = dT[s] / ddT[s]
    b = np.zeros(s + 1)
    b[2:] = ddT[2:] / dT[2:] ** 2
    b[0] = b[1] = b[2]
    mu = np.zeros(s + 1)
    nu = np.zeros(s + 1)
    mut = np.zeros(s + 1)
    gt = np.zeros(s + 1)
    for j in range(2, s + 1):
        mu[j] = 2.0 * b[j] * w0 / b[j - 1]
        nu[j] = -b[j] / b[j - 2]
        mut[j] = 2.0 * b[j] * w1 / b[j - 1]
        gt[j] = -(1.0 - b[j - 1] * T[j - 1]) * mut[j]
    return b[1] * w1, mu, nu, mut, gt, (w0 + 1.0) * ddT[s] / dT[s]


def rkc1_coefficients(s: int, eps: float = 0.05):
    """Coefficients of the s-stage first-order (damped) Runge-Kutta-Chebyshev method (s >= 2).

    Returns (mut1, mu, nu, mut, gt, beta_s) in the form of :func:`rkc_coefficients` (gt = 0:
    no F0 term): R_j(z) = T_j(w0 + w1 z) / T_j(w0), w0 = 1 + eps / s^2, w1 = T_s(w0) / T_s'(w0),
    so b_j = 1 / T_j(w0), mut1 = w1 / w0, mu_j = 2 w0 b_j / b_{j-1}, nu_j = -b_j / b_{j-2},
    mut_j = 2 w1 b_j / b_{j-1} (1 - mu_j - nu_j = 0). The real stability interval is
    [-beta_s, 0], beta_s = (1 + w0) / w1, about (2 - 4 eps / 3) s^2 = 1.93 s^2: three times
    that of RKC2 at the same s. Verwer, Hundsdorfer & Sommeijer, Numer. Math. 57, 157 (1990);
    Verwer, Sommeijer & Hundsdorfer, J. Comput. Phys. 201, 61 (2004), damping eps = 0.05.
    """
    if s < 2:
        raise ConfigError(f"RKC1 stage count s = {s} is outside the allowed range [2, inf)")
    w0 = 1.0 + eps / (s * s)
    T = np.zeros(s + 1)
    dT = np.zeros(s + 1)
    T[0], T[1] = 1.0, w0
    dT[1] = 1.0
    for j in range(2, s + 1):
        T[j] = 2.0 * w0 * T[j - 1] - T[j - 2]
        dT[j] = 2.0 * T[j - 1] + 2.0 * w0 * dT[j - 1] - dT[j - 2]
    w1 = T[s] / dT[s]
    b = 1.0 / T
    mu = np.zeros(s + 1)
    nu = np.zeros(s + 1)
    mut = np.zeros(s + 1)
    for j in range(2, s + 1):
        mu[j] = 2.0 * w0 * b[j] / b[j - 1]
        nu[j] = -b[j] / b[j - 2]
        mut[j] = 2.0 * w1 * b[j] / b[j - 1]
    return w1 / w0, mu, nu, mut, np.zeros(s + 1), (1.0 + w0) / w1


def rkc_abscissae(s: int, order: int = 2) -> np.ndarray:
    """Stage times c_j (j = 0..s, in units of the step) of :func:`rkc_coefficients` (s), or of
    :func:`rkc1_coefficients` (s) with ``order`` = 1.

    Y_j approximates the solution at t + c_j h: c_0 = 0, c_1 = mut1 and c_j = mu_j c_{j-1} +
    nu_j c_{j-2} + mut_j + gt_j (the stage recursion applied to dy/dt = 1); c_s = 1 up to
    round-off (both schemes are consistent) and is set to 1 exactly (the commit's time).
    """
    mut1, mu, nu, mut, gt, _ = rkc_coefficients(s) if order == 2 else rkc1_coefficients(s)
    c = np.zeros(s + 1)
    c[1] = mut1
    for j in range(2, s + 1):
        c[j] = mu[j] * c[j - 1] + nu[j] * c[j - 2] + mut[j] + gt[j]
    c[s] = 1.0
    return c


def _stages(h, rho):
    """RKC2 stages for a step h at stiffness bound rho: the fewest with beta_s >= h rho."""
    return max(2, 1 + int(math.sqrt(1.0 + 1.54 * h * rho)))


def _reach(s):
    """The largest h rho that :func:`_stages` still gives s stages for ((s^2 - 1) / 1.54, just below;
    it lies below the exact stability interval beta_s of :func:`rkc_coefficients` for every s >= 2)."""
    return (s * s - 1.0) / 1.54 * (1.0 - 1e-12)


def _step_cost(h, rho, overhead):
    """Estimated cost of one RKC2 step of length h: its stages (flux evaluations) + ``overhead``."""
    return _stages(h, rho) + overhead


def _fill_stages(h, rho, overhead):
    """The step length <= h with the least estimated cost per unit time (stages + overhead) / h.

    The stage count is a step function of h rho, so a step just past a threshold pays for a whole
    stage it barely uses: with h rho = 2.1 three stages are needed, while h rho = 1.95 (7 % shorter)
    needs two, a third less work per unit time. Only the next lower count is worth trying.
    """
    s = _stages(h, rho)
    if s <= 2 or not rho > 0.0:
        return h
    h_low = _reach(s - 1) / rho
    if h_low < h and (s - 1 + overhead) * h < (s + overhead) * h_low:
        return h_low
    return h


@register("rkc", "RKC2: Sommeijer, Shampine & Verwer, J. Comput. Appl. Math. 88, 315 (1998)")
class RKC2:
    """Second-order Runge-Kutta-Chebyshev with adaptive stage count and error control.

    The stage count s is the smallest with stability interval beta_s >= h rho
    (s = 1 + floor(sqrt(1 + 1.54 h rho)) as in the authors' code), so the cost
    per unit time grows like sqrt(rho) instead of rho for forward Euler. The
    step is controlled by the scheme's embedded error estimate in the RMS norm
    with weights atol + rtol |V_i|: accepted at err <= 1, the next step is
    h min(10, max(0.1, 0.8 (h / h_old) err_old^1/3 / err^2/3)) from this and the
    previous step's error (the authors' rkc.f controller; 0.8 err^-1/3 on the first
    step), a rejected one is retried at h max(0.1, 0.8 err^-1/3). Steps that would
    make a volume <= 0 in any stage are rejected and halved. A step is stretched
    by up to ``STRETCH`` to land on the next output time instead of leaving a
    short remainder (or, within twice that, split in two equal steps where that is
    estimated cheaper), and a step whose h rho lies just past a stage-count threshold
    is shortened to the threshold when that costs less per unit time (:func:`_fill_stages`).

    First-order landing steps: a step shortened to land on t_stop (an output time) has
    error to spare, and when RKC2 would need at least ``ORDER1_STAGES`` stages it is
    tried with RKC1 (:func:`rkc1_coefficients`: stability interval 1.93 s^2 instead of
    0.653 s^2, so 0.58 times the stages). Its error estimate is the same kernel's
    trapezoidal defect, which for a first-order step is its leading local error term
    (c2 - 1/2) h^2 y''; the step is accepted at err <= 1 like any other, and a rejected
    RKC1 step is retried at the same h with RKC2. Such steps do not enter the controller's
    memory (a landing step never does); the next proposal is h 0.8 err^-1/2 (or the kept
    proposal). On set-up B late times are output-limited (one step per output interval,
    err ~ 0.05 with RKC2), so most of the late flux evaluations go this way.
    Per accepted step: s - 1 fused stage + trial passes, one trial
    (stage 1), one flux for the error estimate, which is also the next step's F0
    (first same as last: the commit's pressures are the trial's at the same
    volumes, bit for bit), the commit, and a stiffness bound only every
    ``rho_interval`` steps (``TransportParams.rho_every``; afresh after a
    rejection). Memory: 3 float64 work arrays (two stage increments and F0)
    besides the state.
    """

    order = 2

    #: a step may be stretched by up to this factor to land on the next output time
    #: (measured on set-up B, L = 30 to t = 1: 1.2 took 161 steps and 1581 fluxes, no
    #: rejection; 1.0 175 steps, 1656 fluxes; 1.4 157 steps but 6 rejections)
    STRETCH = 1.2
    #: successive bounds within [RHO_STEADY, 1.05] of each other let the next be kept longer
    #: (L = 30 to t = 1: 82 bounds for 161 steps; also keeping a falling bound while it gives
    #: the same stage count took 44 bounds but 170 steps and 1657 fluxes, no gain)
    RHO_STEADY = 0.9
    #: fixed cost of a step besides its s flux evaluations, in flux-evaluation units, for choosing
    #: step lengths by cost per unit time (the stage-1 trial and the commit are trial passes)
    STEP_OVERHEAD = 0.0
    #: a step shortened to land on t_stop is tried with RKC1 when RKC2 would need at least this
    #: many stages (0 = never). L = 20 to t = 1: 1203 fluxes against 1509 without RKC1; keeping
    #: RKC2 for 4 steps after a rejected RKC1 step took 1171, but that memory is not in the
    #: state, so a restart would not be bit for bit
    ORDER1_STAGES = 8

    def __init__(self, problem: TransportProblem):
        n = problem.net.n_bridges
        self.pb = problem
        self.F0 = np.zeros(n)
        self.Da = np.zeros(n)
        self.Db = np.zeros(n)
        self._coef = {}
        self._absc = {}
        self._f0_ok = False     # F0 holds F(V) of the committed state (first same as last)
        self._filled = -1.0     # the step length when _plan shortened it to fill its stages

    def _coefficients(self, s, order=2):
        c = self._coef.get((s, order))
        if c is None:
            if len(self._coef) > 256:
                self._coef.clear()
            c = self._coef[(s, order)] = rkc_coefficients(s) if order == 2 else rkc1_coefficients(s)
        return c

    def _stages1(self, h, rho):
        """RKC1 stages for a step h at stiffness bound rho: the fewest s >= 2 with beta_s >= h rho."""
        x = h * rho
        s = max(2, int(math.ceil(math.sqrt(x / 1.93))))
        while self._coefficients(s, 1)[5] < x:
            s += 1
        while s > 2 and self._coefficients(s - 1, 1)[5] >= x:
            s -= 1
        return s

    def _abscissae(self, s, order=2):
        c = self._absc.get((s, order))
        if c is None:
            if len(self._absc) > 256:
                self._absc.clear()
            c = self._absc[(s, order)] = rkc_abscissae(s, order)
        return c

    def _attempt(self, st, h, s, t_new, order=2):
        """One RKC step (RKC2, or RKC1 with ``order`` = 1) of size h with s stages,
        ending at t_new (= t + h, or t_stop when within round-off of it); returns (err or None on
        failure, bad, code)."""
        pb = self.pb
        be = pb.backend
        mut1, mu, nu, mut, gt, _ = self._coefficients(s, order)
        moving = pb.gaps is not None
        c = self._abscissae(s, order) if moving else None
        Dprev, Dcur = self.Da, self.Db
        Dcur.fill(0.0)                    # D_0 = 0
        np.multiply(self.F0, mut1 * h, out=Dprev)  # D_1
        if moving:
            pb.at_time(st.t + c[1] * h)
        bad, code = pb.trial(st, Dprev, 1.0, st.P)
        if bad >= 0:
            return None, bad, code
        prm = pb.params
        for j in range(2, s + 1):
            # st.P = P(Y_{j-1}); one (fused, where the backend can) pass gives D_j and P(Y_j)
            pb.flux_prepare(st.P)
            if moving:    # P(Y_j) at the gaps of the stage's time
                pb.at_time(t_new if j == s else st.t + c[j] * h)
            bad, code = be.stage_trial(pb.model_id, pb.tab, pb.net, st.V, st.beta, st.theta,
                                       prm.theta_r, prm.theta_a, st.P, pb.Sigma, pb.Pbar, pb.CNc,
                                       Dprev, Dcur, self.F0, mu[j], nu[j], mut[j], gt[j], h,
                                       **pb._fast_kw)
            st.n_rhs += 1
            st.n_trials += 1
            if bad >= 0:
                return None, bad, code
            Dprev, Dcur = Dcur, Dprev
        # Dprev = D_s, st.P = P(Y_s); F(Y_s) into the free buffer for the error estimate
        pb.flux(st, st.P, Dcur)
        atol = pb.atol
        err = math.sqrt(be.rkc_error_sq(st.V, Dprev, self.F0, Dcur, h, atol, pb.params.rtol)
                        / pb.n_global)
        if order == 1:
            # the kernel's estimate is 0.8 x the trapezoidal defect D - h (F0 + F1) / 2, which for a
            # first-order step is its local error to leading order, (c2 - 1/2) h^2 y''
            err /= 0.8
        self._Ds = Dprev
        return err, -1, 0

    def _plan(self, h_prop, left, rho, h_max):
        """The length of the next step from the controller's proposal ``h_prop`` and the time ``left``
        to t_stop (sets ``_filled`` to the length when it was shortened by :func:`_fill_stages`).

        Within ``STRETCH`` of t_stop the step lands on it (never beyond ``h_max``, a hard limit).
        Within twice that, two equal steps replace a full one and a short remainder when that is
        estimated cheaper (:func:`_step_cost`, the remainder at the same stiffness bound). Otherwise
        the proposal, shortened to the step with the least cost per unit time of its stage count.
        """
        self._filled = -1.0
        reach = min(self.STRETCH * h_prop, h_max)
        if left <= reach:
            return left
        c = self.STEP_OVERHEAD
        if left <= 2.0 * reach and left - h_prop <= reach:
            if 2.0 * _step_cost(0.5 * left, rho, c) < _step_cost(h_prop, rho, c) + _step_cost(left - h_prop, rho, c):
                return 0.5 * left
        h = _fill_stages(h_prop, rho, c)
        if h < h_prop:
            self._filled = h
        return h

    def _fresh_bound(self, st, rejected=False):
        """A new stiffness bound at the committed state; adapts how long the next one is kept."""
        rho = self.pb.spectral_bound(st)
        old = st.rho
        steady = old > 0.0 and self.RHO_STEADY * old <= rho <= 1.05 * old and not rejected
        st.rho_interval = min(2 * st.rho_interval, int(self.pb.params.rho_every)) if steady else 1
        st.rho, st.rho_age = rho, 0
        return rho

    def step(self, st, t_stop):
        pb = self.pb
        p = pb.params
        if not self._f0_ok:
            pb.flux(st, st.P, self.F0)
            self._f0_ok = True
        fresh = st.rho <= 0.0 or st.rho_age >= st.rho_interval
        rho = self._fresh_bound(st) if fresh else st.rho
        h_prop = min(st.h if st.h > 0 else (1.0 / rho if rho > 0 else t_stop - st.t), p.h_max)
        left = t_stop - st.t
        h = self._plan(h_prop, left, rho, p.h_max)
        by_stop = h < h_prop and h != self._filled   # shortened only to land on t_stop
        last_bad, last_code, last_err = -1, 0, math.nan   # why the last attempt was rejected (diagnostics)
        order = 2
        if (by_stop and self.ORDER1_STAGES
                and _stages(h, rho) >= self.ORDER1_STAGES and self._stages1(h, rho) <= p.s_max):
            order = 1     # a step shortened to land on t_stop has error to spare (see the class doc)
        while True:
            if not (h > 1e-14 * max(abs(st.t), 1e-300)) or not math.isfinite(h):
                pb.restore_pressures(st)
                why = _underflow_reason(st, p, last_bad, last_code, last_err, rho, pb)
                raise IntegrationError(f"RKC step size underflow (h = {h:g}) at t = {st.t:.9g}: {why}",
                                       t=st.t, index=-1, reason=f"step size underflow: {why}")
            s = _stages(h, rho) if order == 2 else self._stages1(h, rho)
            if s > p.s_max:
                s = int(p.s_max)
                beta_s = self._coefficients(s)[5]
                h = 0.95 * beta_s / rho
                by_stop = False
            t_new = _advance_time(st, h, t_stop)
            err, bad, code = self._attempt(st, h, s, t_new, order)
            last_bad, last_code, last_err = (bad, code, math.nan) if err is None else (-1, 0, err)
            if err is not None and err <= 1.0:
                break
            if order == 1:    # the same step with RKC2
                order = 2
                st.n_rejected += 1
                continue
            if err is None:
                pb.check_event(st, bad, code)
                if code == FAIL_NONFINITE:
                    pb.restore_pressures(st)
                    pb.fail(st, bad, code)
                h *= 0.5
            else:
                h *= min(1.0, max(0.1, 0.8 * err ** (-1.0 / 3.0)))
            st.n_rejected += 1
            by_stop = False
            if not fresh:   # a bound of this state (st.P holds a stage's pressures: restore them first)
                pb.restore_pressures(st)
                rho = self._fresh_bound(st, rejected=True)
                fresh = True
        if order == 1:
            fac = 0.8 / math.sqrt(err) if err > 0 else 10.0
        elif st.err_old > 0.0 and st.h_old > 0.0:
            fac = 0.8 * (h / st.h_old) * st.err_old ** (1.0 / 3.0) / max(err, 1e-300) ** (2.0 / 3.0)
        else:
            fac = 0.8 * err ** (-1.0 / 3.0) if err > 0 else 10.0
        fac = min(10.0, max(0.1, fac))
        pb.at_time(t_new)      # the last stage's gaps: the commit repeats its trial
        pb.commit(st, self._Ds, 1.0)
        # first same as last: F(Y_s), from the trial pressures at the accepted volumes, is F of the
        # committed state (the commit's return mapping gives the same pressures, bit for bit)
        Fs = self.Da if self._Ds is self.Db else self.Db
        self.F0, self.Da, self.Db = Fs, self.F0, self._Ds
        st.t = t_new
        # A step shortened only to land on t_stop keeps the previous proposal.
        st.h = h_prop if by_stop and fac >= 1.0 else h * fac
        if not by_stop:
            st.err_old, st.h_old = max(err, 1e-10), h
        st.n_steps += 1
        st.rho_age += 1
        st.extra["order"] = order
        st.extra["stages"] = s
        st.extra["rho"] = rho
