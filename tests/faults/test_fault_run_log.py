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
