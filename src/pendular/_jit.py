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


def cache_is_cold(*dispatchers) -> bool:
    """True when some of these cached kernels has no index file in numba's cache yet.

    A first run after ``pip install`` (or after the cache was cleared) then compiles
    them (about a minute); later processes load them in a second or two. Looks only
    at numba's own cache locations (``__pycache__`` beside the module, or
    ``NUMBA_CACHE_DIR``); False when that cannot be told.
    """
    import os

    for d in dispatchers:
        try:
            index = d._cache._cache_file._index_path
        except AttributeError:
            return False
        if not os.path.exists(index):
            return True
    return False
