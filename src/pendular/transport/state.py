"""Engine state (per-bridge arrays + integrator scalars), parameters and initial conditions."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pendular.errors import ConfigError, DomainError, check_angle, check_range

__all__ = ["TransportParams", "TransportState", "initial_state", "IntegrationError"]

ADVANCING, PINNED, RECEDING = 1, 0, -1


class IntegrationError(ArithmeticError):
    """A run met NaN/inf or left the bridge table; carries where and when.

    Attributes: ``t`` (simulated time of the last good state), ``index``
    (bridge), ``reason`` (text), ``state`` (the last good :class:`TransportState`).
    """

    def __init__(self, message, *, t, index, reason, state=None):
        super().__init__(message)
        self.t = t
        self.index = index
        self.reason = reason
        self.state = state


@dataclass(frozen=True)
class TransportParams:
    """Physics and numerics of a transport run.

    theta_r, theta_a : receding / advancing contact angle [rad], 0 <= theta_r <= theta_a < pi/2.
    C_meanfield : conductance C of the mean field model dV_i/dt = C <N_c> (<P> - P_i)
        (the network model takes its per-bead conductances from the network).
    rtol, atol : tolerances of the adaptive schemes' RMS error norm, weight atol + rtol |V_i|
        (atol in R0^3; None: ``atol = 1e-3 rtol <V>`` from the state at the start of the run).
    cfl : forward-Euler step as a fraction of the stability limit 2/rho (rho = spectral bound).
    fd_rel : relative volume step of the one-sided differences that bound dP/dV.
    s_max : most stages per step of a stabilised scheme.
    rho_every : most accepted steps over which RKC keeps one stiffness bound (1 = a fresh bound
        every step). The interval starts at 1 and doubles up to rho_every while successive
        bounds agree (within -10 %/+5 % over the interval); a bound that moved more, or a
        rejected step (which evaluates it afresh at the committed state), sets it back to 1.
        So a stale bound that has become too small costs at most one rejection, not an
        unstable step (the error estimate sees the undamped modes). Sommeijer, Shampine &
        Verwer's code re-estimates every 25 steps.
    h_max : largest step [T0] (default unlimited; fixed-step convergence studies set it).
    rho_safety : factor on the stiffness bound rho (>= 1). The bound holds for the Jacobian at
        the committed state; within a step |dP/dV| of a draining bridge grows (~V^-3/2), and
        without a margin RKC's stiffest stages are undamped (measured at L = 20: 2105 flux
        evaluations and 4 rejected steps at 1.0, 1600 and none at 1.2, 1822 at 5/3). 1.2 is
        the factor Sommeijer, Shampine & Verwer's RKC code puts on its spectral radius estimate.
    """

    theta_r: float
    theta_a: float
    C_meanfield: float = 1.0
    rtol: float = 1e-4
    atol: float | None = None
    cfl: float = 0.9
    fd_rel: float = 1e-6
    s_max: int = 1000
    rho_every: int = 25
    h_max: float = float("inf")
    rho_safety: float = 1.2

    def __post_init__(self):
        check_angle("theta_r", self.theta_r, 0.0, np.nextafter(np.pi / 2, 0.0))
        check_angle("theta_a", self.theta_a, self.theta_r, np.nextafter(np.pi / 2, 0.0))
        check_range("C_meanfield", self.C_meanfield, 0.0, np.inf, lo_open=True)
        check_range("rtol", self.rtol, 1e-14, 1.0)
        if self.atol is not None:
            check_range("atol", self.atol, 0.0, np.inf, lo_open=True, unit="R0^3")
        check_range("cfl", self.cfl, 0.0, 1.0, lo_open=True)
        check_range("fd_rel", self.fd_rel, 1e-12, 1e-2)
        if int(self.s_max) != self.s_max or self.s_max < 2:
            raise ConfigError(f"s_max = {self.s_max!r} is outside the allowed range [2, inf) (integer)")
        if isinstance(self.rho_every, bool) or int(self.rho_every) != self.rho_every or self.rho_every < 1:
            raise ConfigError(f"rho_every = {self.rho_every!r} is outside the allowed range [1, inf) (integer)")
        check_range("h_max", self.h_max, 0.0, np.inf, lo_open=True, unit="T0")
        check_range("rho_safety", self.rho_safety, 1.0, 10.0)


@dataclass
class TransportState:
    """Committed state of every bridge plus the integrator's scalars (mutable, updated in place).

    Arrays (n,): V [R0^3] float64, beta [rad] float64, theta [rad] float64,
    mode int8 (+1 advancing, 0 pinned, -1 receding), P [gamma/R0] float64 (the
    pressure of the committed state). Scalars: t [T0], h (next proposed step,
    0 = let the integrator choose), counters, and the step controller's memory:
    rho (the stiffness bound in use, 0 = none yet), rho_age (accepted steps since it was
    evaluated), rho_interval (steps it is kept for now), err_old and h_old (error and length of the last accepted step, 0 = none).
    """

    V: np.ndarray
    beta: np.ndarray
    theta: np.ndarray
    mode: np.ndarray
    P: np.ndarray
    t: float = 0.0
    h: float = 0.0
    n_steps: int = 0
    n_rejected: int = 0
    n_rhs: int = 0
    n_trials: int = 0
    rho: float = 0.0
    rho_age: int = 0
    rho_interval: int = 1
    err_old: float = 0.0
    h_old: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def n_bridges(self) -> int:
        return int(self.V.shape[0])

    def nbytes(self) -> int:
        """Bytes held by the per-bridge arrays."""
        return sum(a.nbytes for a in (self.V, self.beta, self.theta, self.mode, self.P))

    def copy(self) -> "TransportState":
        return TransportState(self.V.copy(), self.beta.copy(), self.theta.copy(), self.mode.copy(),
                              self.P.copy(), self.t, self.h, self.n_steps, self.n_rejected,
                              self.n_rhs, self.n_trials, self.rho, self.rho_age, self.rho_interval, self.err_old,
                              self.h_old, dict(self.extra))

    def to_dict(self) -> dict:
        """Everything needed for a bit-for-bit restart (arrays are copies)."""
        return {"V": self.V.copy(), "beta": self.beta.copy(), "theta": self.theta.copy(),
                "mode": self.mode.copy(), "P": self.P.copy(), "t": float(self.t), "h": float(self.h),
                "n_steps": int(self.n_steps), "n_rejected": int(self.n_rejected),
                "n_rhs": int(self.n_rhs), "n_trials": int(self.n_trials), "rho": float(self.rho),
                "rho_age": int(self.rho_age), "rho_interval": int(self.rho_interval), "err_old": float(self.err_old), "h_old": float(self.h_old)}

    @classmethod
    def from_dict(cls, d: dict) -> "TransportState":
        """Inverse of :meth:`to_dict` (validates shapes and dtypes)."""
        try:
            V = np.ascontiguousarray(d["V"], dtype=np.float64)
            arrs = [np.ascontiguousarray(d[k], dtype=np.float64) for k in ("beta", "theta")]
            mode = np.ascontiguousarray(d["mode"], dtype=np.int8)
            P = np.ascontiguousarray(d["P"], dtype=np.float64)
        except KeyError as e:
            raise ConfigError(f"checkpoint lacks the field {e.args[0]!r}") from None
        for name, a in zip(("beta", "theta", "mode", "P"), (*arrs, mode, P)):
            if a.shape != V.shape:
                raise ConfigError(f"checkpoint field {name} has shape {a.shape}, V has {V.shape}")
        return cls(V.copy(), arrs[0].copy(), arrs[1].copy(), mode.copy(), P.copy(), float(d["t"]),
                   float(d["h"]), int(d.get("n_steps", 0)), int(d.get("n_rejected", 0)),
                   int(d.get("n_rhs", 0)), int(d.get("n_trials", 0)), float(d.get("rho", 0.0)),
                   int(d.get("rho_age", 0)), int(d.get("rho_interval", 1)), float(d.get("err_old", 0.0)), float(d.get("h_old", 0.0)))


def initial_state(network, tab, params: TransportParams, *, mean_volume=None, seed=None,
                  volumes=None, theta=None, backend="numba", copy=True) -> TransportState:
    """Initial bridges, all sliding at ``theta`` (default theta_a: advancing, as in the paper).

    Volumes are either drawn from the exponential pdf exp(-V/<V>)/<V> with
    ``mean_volume`` [R0^3] and an explicit ``seed`` (numpy PCG64 Generator), or
    given as ``volumes`` (n,) [R0^3], all > 0 (``copy=False``: a contiguous float64 array
    is taken as the state's V itself, and the run changes it in place). Tiny draws (the smallest of 2.4e7
    is ~4e-8 <V>) are kept as they are: the tables continue below their V_min with
    the exact small-volume asymptotics, and the adaptive steps follow their
    stiffness (which decays like 1/t as they fill).
    """
    from pendular.backends import get_backend
    from pendular.backends import numba_kernels as k

    n = network.n_bridges
    if volumes is None:
        if mean_volume is None or seed is None:
            raise ConfigError("initial_state needs volumes=..., or mean_volume=... and seed=...")
        check_range("mean_volume", mean_volume, 0.0, np.inf, lo_open=True, unit="R0^3")
        rng = np.random.Generator(np.random.PCG64(seed))
        V = rng.exponential(float(mean_volume), n)
        while np.any(V <= 0.0):  # a draw of exactly 0 has probability ~1e-16 per bridge
            z = V <= 0.0
            V[z] = rng.exponential(float(mean_volume), int(z.sum()))
    else:
        V = np.array(volumes, dtype=np.float64, copy=True if copy else None).ravel()
        if V.size != n:
            raise DomainError(f"volumes has {V.size} entries; the network has {n} bridges")
        bad = ~((V > 0) & (V < np.inf))   # NaN fails both comparisons
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise DomainError(f"volumes[{i}] = {V[i]!r} is outside the allowed range (0, inf) R0^3")
    th = params.theta_a if theta is None else check_range("theta", theta, params.theta_r,
                                                           params.theta_a, unit="rad")
    beta = np.empty(n)
    P = np.empty(n)
    bad, code = k.initial_states(tab, V, network.S, network.xi, float(th), beta, P)
    if bad >= 0:
        sS = network.S[bad if network.S.size > 1 else 0]
        raise DomainError(f"no bridge in the table for bridge {bad}: V = {V[bad]:g}, S = {sS:g}, "
                          f"theta = {th:g} rad (code {code})")
    mode = np.full(n, ADVANCING if th >= params.theta_a else (RECEDING if th <= params.theta_r
                                                                 else PINNED), np.int8)
    get_backend(backend)  # validate the name early
    return TransportState(V, beta, np.full(n, float(th)), mode, P)
