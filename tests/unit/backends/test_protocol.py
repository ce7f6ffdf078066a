"""Both backends satisfy the typed Backend protocol, with its parameter names; get_backend checks instances."""

import inspect
import subprocess
import sys

import pytest

from pendular.backends import BACKENDS, get_backend
from pendular.backends.protocol import Backend
from pendular.errors import ConfigError

METHODS = sorted(k for k, v in vars(Backend).items() if callable(v) and not k.startswith("_"))


def test_the_protocol_lists_the_integrators_operations():
    assert METHODS == sorted(["fast_path", "trial_pressures", "commit", "bead_sums", "total", "rhs", "stage",
                              "stage_trial", "stiffness", "rkc_error_sq"])


@pytest.mark.parametrize("name", BACKENDS)
def test_backend_satisfies_the_protocol(name):
    be = get_backend(name)
    assert isinstance(be, Backend)
    assert be.name == name


@pytest.mark.parametrize("name", BACKENDS)
@pytest.mark.parametrize("method", METHODS)
def test_method_parameters_match_the_protocol(name, method):
    """Same parameter names, kinds and defaults as the protocol; extra parameters only with defaults."""
    want = inspect.signature(getattr(Backend, method))
    got = inspect.signature(getattr(type(get_backend(name)), method))
    wp, gp = list(want.parameters.values()), list(got.parameters.values())
    assert [p.name for p in gp[:len(wp)]] == [p.name for p in wp], (name, method)
    for w, g in zip(wp, gp):
        assert g.kind == w.kind, (name, method, w.name)
        assert g.default == w.default, (name, method, w.name)
    for extra in gp[len(wp):]:
        assert extra.default is not inspect.Parameter.empty, (name, method, extra.name)


def test_an_instance_is_passed_through_and_a_non_backend_refused():
    be = get_backend("numpy")
    assert get_backend(be) is be

    class Half:
        name = "half"

        def total(self, x):
            return 0.0

    with pytest.raises(ConfigError, match=r"backend = Half object is not a Backend \(it lacks .*trial_pressures"):
        get_backend(Half())


def test_importing_the_numpy_backend_imports_no_numba():
    code = ("import sys; from pendular.backends import get_backend; get_backend('numpy'); "
            "import pendular.backends.numpy_backend; print('numba' in sys.modules, 'llvmlite' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False False"
