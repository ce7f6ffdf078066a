"""The table package's namespace: every module's names reachable from the package, lazily, numba-free where promised."""

import subprocess
import sys
import types

import numpy as np
import pytest

from pendular.bridge import tables as T


def _own_names(mod):
    """Top-level functions, classes and values defined in ``mod`` itself (not imported into it)."""
    out = {}
    for name, value in vars(mod).items():
        if name.startswith("__") or isinstance(value, types.ModuleType):
            continue
        home = getattr(value, "__module__", None)
        py = getattr(value, "py_func", None)  # numba dispatchers
        if py is not None:
            home = py.__module__
        if home is None or home == mod.__name__ or not callable(value):
            out[name] = value
    return out


@pytest.mark.parametrize("sub", T.MODULES)
def test_every_name_of_every_module_is_a_package_attribute(sub):
    mod = getattr(T, sub)
    own = _own_names(mod)
    assert own, sub
    for name, value in own.items():
        assert getattr(T, name) is value, f"{sub}.{name}"


def test_no_name_is_defined_by_two_modules():
    seen = {}
    for sub in T.MODULES:
        for name, value in _own_names(getattr(T, sub)).items():
            if name in seen and not callable(value):
                # a constant imported under the same name is the same value
                assert seen[name][1] is value or seen[name][1] == value, (name, seen[name][0], sub)
                continue
            assert name not in seen or seen[name][1] is value, (name, seen[name][0], sub)
            seen[name] = (sub, value)


def test_unknown_names_raise_attribute_error():
    with pytest.raises(AttributeError, match="no_such_name"):
        T.no_such_name
    with pytest.raises(AttributeError):
        T.__no_such_dunder__
    assert "sliding_lookup" in dir(T) and "spec" in dir(T)


def _run(code):
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_spec_grid_and_twins_import_no_numba():
    code = ("import sys; from pendular.bridge import tables as T; "
            "T.TableSpec(); T.PRESETS; T.STATUS_TEXT; T.BridgeTable; T.pinned_lookup_np; T.sliding_lookup_np; "
            "T.theta_of_phi; T._assemble; T.table_info; "
            "from pendular.bridge.tables import numpy_twins, spec, grid; "
            "print(sorted(m for m in ('numba', 'llvmlite') if m in sys.modules))")
    assert _run(code) == "[]"


def test_numba_resolves_a_kernel_on_the_lazy_package():
    """A kernel that reaches a lookup through the package attribute, before any numba module of it was imported."""
    code = """
import sys, math
import numba
import numpy as np
from pendular.bridge import tables as T
from pendular.backends.testing import synthetic_table, synthetic_P
assert 'pendular.bridge.tables.lookups' not in sys.modules

@numba.njit
def f(tab, V, theta):
    p, b, st = T.sliding_lookup_s0(tab, V, theta)
    return p if st == T.STATUS_OK else np.nan

tab = synthetic_table()
print(abs(f(tab, 0.01, 0.3) / synthetic_P(0.01, 0.3) - 1) < 1e-6)
"""
    assert _run(code) == "True"


def test_numpy_interpolation_twins_equal_the_interp_module():
    from pendular.bridge import _interp
    from pendular.bridge.tables import _lagrange_np as L

    rng = np.random.default_rng(4)
    x = rng.uniform(-1.0, 12.0, (7, 5))
    for a, b in zip(L.stencil_np(x, 0.5, 0.37, 20), _interp.stencil_np(x, 0.5, 0.37, 20)):
        np.testing.assert_array_equal(a, b)
    u = rng.uniform(0.0, 3.0, (6, 4))
    np.testing.assert_array_equal(L.weights_np(u), _interp.weights_np(u))
    np.testing.assert_array_equal(L.dweights_np(u), _interp.dweights_np(u))
    a = rng.normal(size=(9, 8, 10))
    ix, iq, it = (rng.integers(0, n - 3, 11) for n in a.shape)
    w = [L.weights_np(rng.uniform(0, 3, 11)) for _ in range(3)]
    np.testing.assert_array_equal(L.tensor_sum3_np(a, ix, w[0], iq, w[1], it, w[2]),
                                  _interp.tensor_sum3_np(a, ix, w[0], iq, w[1], it, w[2]))
