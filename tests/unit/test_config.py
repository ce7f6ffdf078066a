"""Strict TOML configs: unknown keys, ranges, types, integrator names, writable paths, round trip."""

import math
import os

import pytest

from pendular.config import (RunConfig, check_output_writable, config_from_dict, config_from_options,
                             config_from_toml, config_to_toml, load_config, replace_options)
from pendular.errors import ConfigError

GOOD = """
[network]
kind = "cubic"
L = 12
[liquid]
mean_volume = 0.03
[hysteresis]
theta_r_deg = 7
theta_a_deg = 22.5
[transport]
model = "meanfield"
[integrator]
name = "euler"
t_end = 0.5
[output]
path = "x.nc"
pdf_times = [0.0, 0.1, 0.5]
[runtime]
seed = 42
progress = false
"""


def test_good_config_parses_and_converts_degrees_to_radians():
    cfg = config_from_toml(GOOD)
    assert cfg.network.L == 12 and cfg.network.n_bridges == 3 * 12 ** 3
    assert cfg.hysteresis.theta_r == pytest.approx(7 * math.pi / 180, rel=1e-15)
    assert cfg.hysteresis.theta_a == pytest.approx(22.5 * math.pi / 180, rel=1e-15)
    assert isinstance(cfg.hysteresis.theta_r_deg, float)  # int in the file, float inside
    assert cfg.output.pdf_times == (0.0, 0.1, 0.5)
    assert cfg.transport.model == "meanfield" and cfg.runtime.seed == 42
    # unspecified keys take the dataclass defaults
    assert cfg.integrator.rtol == RunConfig().integrator.rtol


def test_toml_round_trip_is_exact():
    cfg = config_from_toml(GOOD)
    text = config_to_toml(cfg)
    assert config_from_toml(text) == cfg
    odd = config_from_options(mean_volume=0.1 + 0.2, out='we"ird\\name.nc', theta_a=31.000000000000004)
    assert config_from_toml(config_to_toml(odd)) == odd


@pytest.mark.parametrize("text, words", [
    ("[network]\nLx = 3", ["network.Lx", "3", "kind, L"]),
    ("[networks]\nL = 3", ["[networks]", "allowed sections"]),
    ("[output]\npath='a.nc'\n[output.extra]\nx=1", ["output.extra"]),
])
def test_unknown_keys_are_named(text, words):
    with pytest.raises(ConfigError) as exc:
        config_from_toml(text)
    for w in words:
        assert w in str(exc.value)


@pytest.mark.parametrize("text, words", [
    ("[network]\nL = 0", ["network.L", "0", "[3, 2000]"]),
    ("[network]\nL = 10.0", ["network.L", "integer"]),
    ("[network]\nL = true", ["network.L", "integer"]),
    ("[liquid]\nmean_volume = -0.01", ["liquid.mean_volume", "-0.01", "(0, 1]"]),
    ("[liquid]\nmean_volume = 0", ["liquid.mean_volume", "(0, 1]"]),
    ("[liquid]\nmean_volume = nan", ["liquid.mean_volume", "finite"]),
    ("[hysteresis]\ntheta_a_deg = 95", ["hysteresis.theta_a_deg", "95", "deg"]),
    ("[hysteresis]\ntheta_r_deg = 30\ntheta_a_deg = 20", ["theta_a_deg", "20", "theta_r_deg", "30"]),
    ("[transport]\nmodel = 'mf'", ["transport.model", "'mf'", "'network'", "'meanfield'"]),
    ("[integrator]\nt_end = 0", ["integrator.t_end", "(0, 1e+12]"]),
    ("[integrator]\nt_end = 1\n[output]\npdf_times = [0.5, 2.0]", ["output.pdf_times[1]", "2.0"]),
    ("[runtime]\nprogress = 1", ["runtime.progress", "true or false"]),
    ("[runtime]\nthreads = 0", ["runtime.threads", "0"]),
])
def test_out_of_range_and_wrong_types_are_named(text, words):
    with pytest.raises(ConfigError) as exc:
        config_from_toml(text)
    for w in words:
        assert w in str(exc.value), str(exc.value)


def test_bad_toml_syntax():
    with pytest.raises(ConfigError, match="not valid TOML"):
        config_from_toml("[network\nL=3")


def test_integrator_name_checked_against_registry():
    with pytest.raises(ConfigError) as exc:
        config_from_toml('[integrator]\nname = "rk99"', integrators=["euler", "rkc"])
    msg = str(exc.value)
    assert "'rk99'" in msg and "euler, rkc" in msg
    assert config_from_toml('[integrator]\nname = "euler"', integrators=["euler", "rkc"])


def test_options_override_and_reject_unknown():
    cfg = config_from_options(L=8, theta_r=0, theta_a=25, model="meanfield", t_end=2.0, seed=3)
    assert (cfg.network.L, cfg.hysteresis.theta_a_deg, cfg.transport.model) == (8, 25.0, "meanfield")
    cfg2 = replace_options(cfg, L=None, seed=4)  # None keeps the value
    assert cfg2.network.L == 8 and cfg2.runtime.seed == 4
    with pytest.raises(ConfigError, match="unknown option"):
        config_from_options(Lz=3)
    with pytest.raises(ConfigError, match="network.L"):
        config_from_options(L=-5)


def test_load_config_file(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text(GOOD)
    assert load_config(p) == config_from_toml(GOOD)
    with pytest.raises(ConfigError, match="cannot be read"):
        load_config(tmp_path / "missing.toml")


def test_output_path_writability(tmp_path):
    assert check_output_writable(tmp_path / "ok.nc") == tmp_path / "ok.nc"
    assert not list(tmp_path.iterdir())  # the probe is removed
    with pytest.raises(ConfigError, match="does not exist"):
        check_output_writable(tmp_path / "nodir" / "x.nc")
    with pytest.raises(ConfigError, match="directory"):
        check_output_writable(tmp_path)
    if os.geteuid() != 0:  # root ignores permissions
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            with pytest.raises(ConfigError, match="cannot be written"):
                check_output_writable(ro / "x.nc")
        finally:
            ro.chmod(0o700)


def test_config_from_dict_rejects_non_tables():
    with pytest.raises(ConfigError, match=r"\[network\] must be a table"):
        config_from_dict({"network": 3})
