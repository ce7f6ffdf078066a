"""Thin wrappers around numba so every kernel is compiled the same way.

All kernels are cached on disk (``cache=True``) so a second process does not
recompile. ``fastmath`` is left off: the physics relies on IEEE semantics
(exact volume bookkeeping, NaN detection).
"""

import numba

jit = numba.njit(cache=True, nogil=True)
"""Decorator for serial nopython kernels."""


def pjit(fn):
    """Decorator for parallel (``prange``) nopython kernels."""
    return numba.njit(cache=True, nogil=True, parallel=True)(fn)
