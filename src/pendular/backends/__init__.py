"""pendular.backends: interchangeable implementations of the transport kernels.

A backend is an object with the methods ``trial_pressures, commit, bead_sums,
total, rhs, stage, stiffness, rkc_error_sq`` (see :class:`NumpyBackend`, the
reference). Integrators only talk to a backend, so a GPU backend is one more
class here; the physics (hysteresis kernel, tables) is shared.

Optional: ``fast_path(tab, net, params)`` returning per-run trial tables (or None); a
backend that has it receives them as ``fast=`` in ``trial_pressures, commit, stiffness``
(the numba backend: :mod:`pendular.bridge.fastpath`, for S = 0, xi = 1 runs).
"""

from pendular.errors import ConfigError

__all__ = ["get_backend", "BACKENDS"]

BACKENDS = ("numba", "numpy")


def get_backend(name="numba"):
    """Backend instance by name (``"numba"`` or ``"numpy"``), or pass an instance through."""
    if not isinstance(name, str):
        return name
    if name == "numba":
        from pendular.backends.numba_backend import NumbaBackend
        return NumbaBackend()
    if name == "numpy":
        from pendular.backends.numpy_backend import NumpyBackend
        return NumpyBackend()
    raise ConfigError(f"backend = {name!r} is not one of {', '.join(BACKENDS)}")
