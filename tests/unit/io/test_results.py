"""Results Dataset -> netCDF (h5netcdf) round trip with units and configuration attributes."""

import numpy as np
import pytest
import xarray as xr

from pendular import __version__
from pendular.config import config_from_options, config_from_toml, config_to_toml
from pendular.errors import ConfigError, DomainError
from pendular.io.results import VARIABLES, make_dataset, open_results, write_results


def _data(nt=7, nb=5, npdf=2, ni=3, nbr=11):
    rng = np.random.default_rng(0)
    t = np.concatenate([[0.0], np.geomspace(1e-3, 1.0, nt - 1)])
    edges = np.geomspace(1e-4, 1e-1, nb + 1)
    counts = rng.integers(0, 3, (npdf, nb))
    counts[0, 0] = 0
    return {
        "time": t, "sigma_v2": rng.random(nt), "sigma_p2": rng.random(nt),
        "mean_V": np.full(nt, 0.02), "fraction_pinned": np.linspace(0, 1, nt),
        "binned_mean_V": rng.random((nt, ni)), "initial_bin_lo": edges[:ni],
        "pdf_time": np.array([0.0, 1.0])[:npdf], "volume": np.sqrt(edges[1:] * edges[:-1]),
        "volume_edge": edges, "volume_pdf": rng.random((npdf, nb)), "theta_vs_V": np.where(counts > 0, 0.3, np.nan),
        "theta_count": counts,
        "V": rng.random(nbr), "mode": rng.integers(-1, 2, nbr).astype(np.int8),
    }


def test_round_trip_keeps_values_units_and_config(tmp_path):
    cfg = config_from_options(L=4, theta_a=20, seed=9)
    data = _data()
    attrs = {"config_toml": config_to_toml(cfg), "seed": 9, "pendular_version": __version__,
             "D_e": 1.5, "tau_e": 0.25, "wall_s": 3.0, "rhs_evaluations": 123, "converged": True}
    path = write_results(make_dataset(data, attrs), tmp_path / "r.nc")
    assert not [p for p in tmp_path.iterdir() if p.name != "r.nc"]  # no temp file left
    ds = open_results(path)
    for name, arr in data.items():
        np.testing.assert_array_equal(ds[name].values, arr)
        assert ds[name].attrs["units"] == VARIABLES[name][1]
        assert ds[name].attrs["long_name"] == VARIABLES[name][2]
    assert ds["mode"].dtype == np.int8
    assert config_from_toml(ds.attrs["config_toml"]) == cfg
    assert ds.attrs["seed"] == 9 and ds.attrs["rhs_evaluations"] == 123 and ds.attrs["converged"] == 1
    assert ds.attrs["pendular_version"] == __version__
    # opens directly with xarray, no pendular needed
    with xr.open_dataset(path, engine="h5netcdf") as raw:
        assert raw["sigma_v2"].dims == ("time",)
        assert raw["volume_pdf"].dims == ("pdf_time", "volume_bin")


def test_refuses_nan_wrong_dims_and_unknown_names():
    d = _data()
    d["theta_vs_V"][0, 0] = 0.1
    d["theta_count"][0, 1] = 2
    d["theta_vs_V"][0, 1] = np.nan  # a NaN mean in a non-empty bin is an error
    with pytest.raises(DomainError, match="theta_vs_V.*NaN only where theta_count = 0"):
        make_dataset(d)
    d = _data()
    d["sigma_p2"][3] = np.nan
    with pytest.raises(DomainError, match="sigma_p2.*index 3"):
        make_dataset(d)
    with pytest.raises(ConfigError, match="expected dims"):
        make_dataset({"time": np.zeros(3), "volume_pdf": np.zeros(3)})
    with pytest.raises(ConfigError, match="no declared dims"):
        make_dataset({"time": np.zeros(3), "foo": np.zeros(3)})
    with pytest.raises(ConfigError, match="'time'"):
        make_dataset({"sigma_v2": np.zeros(3)})


def test_open_results_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        open_results(tmp_path / "none.nc")
    bad = tmp_path / "bad.nc"
    bad.write_text("not netcdf")
    with pytest.raises(ConfigError, match="cannot be read"):
        open_results(bad)
