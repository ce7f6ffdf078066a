"""One compiled copy of a solver kernel, called from other kernels by symbol instead of linked into them.

numba compiles a kernel together with every jitted function it calls: the callee's
LLVM module is linked into the caller's, optimised again and turned into machine
code again, for every cached kernel (and every specialisation) that reaches it. The
exact solver is large (the 12-stage DOP853 shot and the Newton / continuation
solvers around it), and a dozen kernels reach it (its own layers, the table build,
the lookups, the general and gap laws), so the first run of an install compiled it
a dozen times over.

:class:`Exported` compiles a function once, as a C-ABI entry point
(``numba.cfunc``, cached on disk like every kernel), and registers its address under
a fixed symbol name with LLVM (``llvmlite.binding.add_symbol``). Kernels call it
through ``numba.types.ExternalFunction`` of that name: the call is a plain call to
an external symbol, resolved when the kernel is loaded, and nothing of the solver is
linked into the caller. Results are the same to the bit (no floating-point
operation changes; only where the machine code lives).

Arrays cross the boundary as data pointers (:func:`data_ptr`); the entry point
returns 0, or 1 when the function raised (numba's nopython code raises only
ZeroDivisionError here), and the caller's stub raises again.

The entry points are compiled (or loaded from numba's cache) when the module that
defines them is imported, since the symbol must exist before a kernel that calls it
is loaded. A cold cache is announced first through :data:`notice` (see
:func:`set_notice`).
"""

from __future__ import annotations

import os
import sys
import time
from typing import Callable

import numba
from llvmlite import binding as _llvm
from numba import types
from numba.core import sigutils
from numba.core.ccallback import CFunc
from numba.extending import intrinsic

_SOLVER_COMPILE_S = 40
"""Rough wall time [s] of compiling all exported solver entry points on one core (for the notice)."""


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


notice: Callable[[str], None] | None = _stderr
"""Where the one-line notice before a cold compile goes (None: nowhere)."""

announced = False
"""True once this process has announced a cold compile of the exported entry points."""

compile_s = 0.0
"""Wall time [s] this process spent compiling (or loading) the exported entry points."""


def set_notice(fn: Callable[[str], None] | None) -> None:
    """Send the cold-compile notice to ``fn`` (None: suppress it); call before importing the solver."""
    global notice
    notice = fn


@intrinsic
def data_ptr(typingctx, arr):
    """Pointer to the first element of a C-contiguous array (for an exported entry point)."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        return context.make_array(arr)(context, builder, args[0]).data

    return types.CPointer(arr.dtype)(arr), codegen


once = numba.njit(inline="always", nogil=True)
"""Decorator for the body of an entry point: inlined (numba IR) into its one caller, the entry, so the
body is not also compiled, optimised and turned into machine code as a kernel of its own."""


def _cold(cf: CFunc) -> bool:
    try:
        return not os.path.exists(cf._cache._cache_file._index_path)
    except AttributeError:
        return False


class Exported:
    """A function compiled once as a C entry point ``symbol`` of signature ``sig`` (returns int32).

    ``ext`` is the ``ExternalFunction`` that kernels call; ``cfunc`` the compiled entry.
    """

    def __init__(self, pyfunc, sig: str, symbol: str):
        self.symbol = symbol
        self.sig = sigutils.normalize_signature(sig)
        self.cfunc = CFunc(pyfunc, self.sig, locals={}, options={"nopython": True})
        if not numba.config.DISABLE_JIT:
            self.cfunc.enable_caching()
        args, ret = self.sig
        self.ext = types.ExternalFunction(symbol, ret(*args))

    def cold(self) -> bool:
        """True when numba's cache has no compiled copy of this entry point yet."""
        return _cold(self.cfunc)


def compile_all(entries, what: str = "the numba kernels", seconds: int = _SOLVER_COMPILE_S) -> None:
    """Compile (or load from the cache) ``entries`` in order and register their symbols.

    Order matters where one entry's function calls another's stub. If any is cold,
    one line through :data:`notice` says so first.
    """
    global announced, compile_s
    t0 = time.perf_counter()
    if not announced and notice is not None and any(e.cold() for e in entries):
        announced = True
        notice(f"pendular: compiling the numba kernels once for this install ({what}, about {seconds} s on "
               "one core; later runs load them from numba's cache)...")
    for e in entries:
        e.cfunc.compile()
        _llvm.add_symbol(e.symbol, e.cfunc.address)
    compile_s += time.perf_counter() - t0
