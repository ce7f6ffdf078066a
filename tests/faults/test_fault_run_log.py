"""The run log says in words what a bare number would hide: a negative D_e, truncated initial draws."""

from __future__ import annotations

from pendular.runs import diffusion_line, run_config


def test_negative_D_e_is_said_in_words():
    line = diffusion_line(-58.3, -0.03)
    assert "D_e = -58.3 R0^2/T0 < 0" in line and "dP/dV < 0" in line and "unstable" in line
    assert "tau_e = -" not in line
    assert diffusion_line(1670.07, 0.0009707) == "D_e = 1670.07 R0^2/T0, tau_e = 0.0009707 T0"


def test_redrawn_initial_volumes_are_logged(tmp_path):
    from pendular.config import config_from_options

    cfg = config_from_options(L=3, mean_volume=0.3, t_end=1e-5, n_times=3, progress=False, backend="numpy",
                              out=str(tmp_path / "r.nc"))
    lines: list[str] = []
    res = run_config(cfg, log=lines.append, write=False)
    n = int(res.dataset.attrs["n_volumes_redrawn"])
    assert n > 0
    assert f"{n} of 81 initial draws above the table's V_max = 1 R0^3 were redrawn (the pdf is truncated there)" \
        in lines, lines


def test_underflow_at_the_table_volume_limit_is_explained():
    """theta_r = 0, theta_a = 80 deg at L = 10 stops at t = 0.22: an advancing bridge grows to V_max."""
    import math
    from types import SimpleNamespace

    import numpy as np

    from pendular.backends.numba_kernels import FAIL_TABLE
    from pendular.config import config_from_options
    from pendular.runs import simulation_from_config
    from pendular.transport.integrators import _underflow_reason
    from pendular.transport.state import TransportParams, TransportState

    sim = simulation_from_config(config_from_options(L=3, theta_r=0.0, theta_a=80.0, t_end=1e-5, backend="numpy"))
    st = TransportState(np.array([0.01, 1.0]), np.radians([10.0, 50.83]), np.radians([40.0, 80.0]),
                        np.array([0, 1], dtype=np.int8), np.array([1.0, 2.84]))
    pb = SimpleNamespace(tab=sim.table, net=SimpleNamespace(xi=np.ones(1), S=np.zeros(1)))
    why = _underflow_reason(st, TransportParams(theta_r=0.0, theta_a=math.radians(80)), 1, FAIL_TABLE,
                            math.nan, 1e4, pb)
    assert "bridge 1 (advancing, V = 1 R0^3, theta = 80 deg" in why
    assert "largest volume V_max = 1 R0^3" in why and "dP/dV = -" in why and "coarsening" in why, why
