"""The exact solver's one compiled copy (bridge._export): same results as the linked kernels, errors kept."""

import math

import numba
import numpy as np
import pytest
from numba import carray

from pendular.bridge import _export
from pendular.bridge import profile as pr


def test_shoot_by_symbol_is_the_shot_bit_for_bit():
    """shoot_x (the one compiled copy, called by symbol) returns the shot of ``shoot`` itself to the bit."""
    for r0, P, S, event, target in [(0.2, -4.0, 0.05, 0, 0.0), (0.05, -30.0, 0.0, 1, 0.5 * math.pi - 0.2),
                                    (0.3, 1.0, 0.1, 2, 0.6), (0.1, 2.0, 0.0, 0, 0.0)]:
        a = np.empty(pr._R_N)
        b = np.empty(pr._R_N)
        Ls = pr._length_scale(r0, P)
        pr.shoot(r0, P, S, pr.TOL, Ls, r0 ** 3, a, event, target)
        pr.shoot_x(r0, P, S, pr.TOL, Ls, r0 ** 3, b, event, target)
        assert np.array_equal(a, b, equal_nan=True)


def test_entries_compiled_and_registered():
    """Every entry point of the solver is compiled (or loaded) at import and has an address."""
    from pendular.bridge import _folds, _ode

    for e in (_ode._SHOOT, pr._SLIDING, pr._PINNED, _folds._RUPTURE, _folds._FOLD_FROM):
        assert e.cfunc.address != 0
        assert not e.cold()


def _divide_entry(x, out_ptr):
    out = carray(out_ptr, 1)
    try:
        out[0] = _divide(x)
    except Exception:  # noqa: BLE001
        return 1
    return 0


@numba.njit
def _divide(x):
    return 1.0 / x


def test_exported_function_raises_again_in_the_caller():
    """A function that raises inside its entry point (the caller gets 1) raises again in its stub."""
    e = _export.Exported(_divide_entry, "int32(f8, CPointer(f8))", "pendular_test_divide_1")
    _export.compile_all([e], "a test kernel")
    ext = e.ext

    @numba.njit
    def call(x):
        out = np.empty(1)
        if ext(x, _export.data_ptr(out)) != 0:
            raise ZeroDivisionError("division by zero")
        return out[0]

    assert call(4.0) == 0.25
    with pytest.raises(ZeroDivisionError):
        call(0.0)
