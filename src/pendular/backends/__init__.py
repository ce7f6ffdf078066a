"""pendular.backends: interchangeable implementations of the transport operations.

A backend satisfies :class:`pendular.backends.protocol.Backend`: the methods
``fast_path, trial_pressures, commit, bead_sums, total, rhs, stage, stage_trial,
stiffness, rkc_error_sq`` and a ``name``. Integrators only talk to a backend, so
a GPU or MPI backend is one more class; the physics (hysteresis, tables) is shared.
``numpy`` (:class:`~pendular.backends.numpy_backend.NumpyBackend`) is the pure
NumPy reference; ``numba`` (:class:`~pendular.backends.numba_backend.NumbaBackend`)
the compiled one, with a fast path (:mod:`pendular.bridge.fastpath`, S = 0,
xi = 1 runs) whose per-run tables come back as ``fast=`` in ``trial_pressures,
commit, stage_trial, stiffness``. A backend whose ``fast_path`` can return
something other than None also has ``project_sliding`` (see the protocol).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pendular.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from pendular.backends.protocol import Backend

__all__ = ["get_backend", "BACKENDS"]

BACKENDS = ("numba", "numpy")


def get_backend(name: "str | Backend" = "numba") -> "Backend":
    """Backend instance by name (``"numba"`` or ``"numpy"``), or an instance passed through.

    An instance must satisfy :class:`~pendular.backends.protocol.Backend` (all its methods
    and ``name``); anything else is a :class:`~pendular.errors.ConfigError`.
    """
    from pendular.backends.protocol import Backend

    if not isinstance(name, str):
        if not isinstance(name, Backend):
            missing = [m for m in _members(Backend) if not hasattr(name, m)]
            raise ConfigError(f"backend = {type(name).__name__} object is not a Backend (it lacks "
                              f"{', '.join(missing)}); allowed: {', '.join(BACKENDS)} or a Backend instance")
        return name
    if name == "numba":
        from pendular.backends.numba_backend import NumbaBackend
        return NumbaBackend()
    if name == "numpy":
        from pendular.backends.numpy_backend import NumpyBackend
        return NumpyBackend()
    raise ConfigError(f"backend = {name!r} is not one of {', '.join(BACKENDS)}")


def _members(protocol) -> list[str]:
    """The attributes a runtime check of ``protocol`` requires (methods and annotated data)."""
    names = set(getattr(protocol, "__annotations__", {}))
    names.update(k for k, v in vars(protocol).items() if callable(v) and not k.startswith("_"))
    return sorted(names)
