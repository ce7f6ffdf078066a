"""The backend protocol: the operations the integrators call, and their failure codes.

A backend evaluates the transport operations of one run on arrays it is handed
(it owns no state). Shapes: n bridges, m beads; float64 unless stated. Every
method that can fail returns ``(first failing bridge or -1, code)`` with a code
below; the numba and NumPy backends return the same codes for the same inputs.
``fast`` is the value of :meth:`Backend.fast_path` for this run (None: the
general path), handed back unchanged.

Optional, outside the runtime check: a backend whose ``fast_path`` can return
something other than None also has ``project_sliding(fast, V, beta, theta, mode, P)``
(advancing and receding bridges moved onto the fast path's sliding branch, in
place; :meth:`pendular.transport.integrators.TransportProblem.adopt` calls it
only when ``fast`` is not None). The NumPy backend has no fast path
(``fast_path`` returns None) and so no ``project_sliding``.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Backend", "FAIL_NONE", "FAIL_VOLUME", "FAIL_TABLE", "FAIL_NONFINITE", "FAIL_TEXT"]

FAIL_NONE = 0
FAIL_VOLUME = 1        # a trial volume <= 0 or NaN
FAIL_TABLE = 2         # the return mapping / table lookup returned a nonzero status
FAIL_NONFINITE = 3     # a pressure, flux or increment that is NaN or inf

FAIL_TEXT = {FAIL_NONE: "ok", FAIL_VOLUME: "volume <= 0 or NaN", FAIL_TABLE: "outside the bridge table",
             FAIL_NONFINITE: "non-finite pressure or flux"}

Array = np.ndarray
Fail = tuple[int, int]


@runtime_checkable
class Backend(Protocol):
    """What :class:`pendular.transport.integrators.TransportProblem` needs from a backend."""

    name: str

    def fast_path(self, tab: Any, net: Any, params: Any) -> Any:
        """Per-run resampled trial tables, or None where the general path must run."""

    def trial_pressures(self, tab: Any, net: Any, V0: Array, D: Array, cD: float, beta: Array,
                        theta: Array, theta_r: float, theta_a: float, P: Array,
                        fast: Any = None) -> Fail:
        """P = trial pressure at V0 + cD D from the committed (beta, theta)."""

    def commit(self, tab: Any, net: Any, V0: Array, D: Array, cD: float, beta: Array, theta: Array,
               mode: Array, theta_r: float, theta_a: float, P: Array, fast: Any = None) -> int:
        """V0 += cD D and the return-mapped (beta, theta, mode, P) in place; the number of failures."""

    def bead_sums(self, net: Any, P: Array, Sigma: Array) -> None:
        """Sigma (m,) = sum of P over each bead's bridges."""

    def total(self, x: Array) -> float:
        """Deterministic sum of a (n,) array."""

    def rhs(self, model: int, net: Any, P: Array, Sigma: Array, Pbar: float, CNc: float,
            F: Array) -> Fail:
        """F = dV/dt (model 0 network from Sigma, 1 mean field from Pbar and CNc)."""

    def stage(self, model: int, net: Any, P: Array, Sigma: Array, Pbar: float, CNc: float,
              Dprev: Array, Dcur: Array, F0: Array, mu: float, nu: float, mut: float, gt: float,
              h: float) -> Fail:
        """Dcur <- mu Dprev + nu Dcur + h (mut F(P) + gt F0), in place."""

    def stage_trial(self, model: int, tab: Any, net: Any, V0: Array, beta: Array, theta: Array,
                    theta_r: float, theta_a: float, P: Array, Sigma: Array, Pbar: float, CNc: float,
                    Dprev: Array, Dcur: Array, F0: Array, mu: float, nu: float, mut: float,
                    gt: float, h: float, fast: Any = None) -> Fail:
        """:meth:`stage`, then P = the trial pressures at V0 + Dcur."""

    def stiffness(self, model: int, tab: Any, net: Any, V0: Array, beta: Array, theta: Array,
                  theta_r: float, theta_a: float, P0: Array, rel: float,
                  fast: Any = None) -> tuple[float, int, int]:
        """(max_i w_i |dP/dV|_i, first failing bridge or -1, code)."""

    def rkc_error_sq(self, V0: Array, D: Array, F0: Array, F1: Array, h: float, atol: float,
                     rtol: float) -> float:
        """Sum of squared weighted RKC2 error estimates."""
