"""`pendular run --bed`: the network model on a bed prepared by Contact Dynamics."""

import json

import numpy as np
import xarray as xr
from click.testing import CliRunner

from pendular.cli import main


def test_run_on_prepared_bed_conserves_liquid_and_relaxes(tmp_path):
    bed = tmp_path / "bed.nc"
    out = tmp_path / "run.nc"
    r = CliRunner().invoke(main, ["prepare", "--n-beads", "150", "--cycles", "2", "--seed", "3",
                                  "--out", str(bed), "--json", "--no-progress"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["run", "--bed", str(bed), "--theta-r", "7", "--theta-a", "7", "--t-end", "1",
                                  "--out", str(out), "--json", "--no-progress"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert abs(d["volume_drift"]) < 1e-10
    ds = xr.open_dataset(out)
    # Without hysteresis the pressures equalise by orders of magnitude.
    sp = ds["sigma_p2"].values
    assert sp[-1] < 1e-6 * sp[1]
    assert np.all(np.isfinite(ds["sigma_v2"].values))
    # the results carry the seed, the full configuration (it restarts and reruns alone) and the version
    from pendular.config import config_from_toml

    cfg = config_from_toml(ds.attrs["config_toml"])
    assert cfg.network.source == "bed" and cfg.network.path == str(bed) and cfg.liquid.distribution == "bed"
    assert ds.attrs["seed"] == cfg.runtime.seed and "pendular_version" in ds.attrs
    assert ds.attrs["n_bridges"] == d["n_bridges"] and "film_V" in ds
    ds.close()


def test_bed_with_lattice_option_is_refused(tmp_path):
    (tmp_path / "bed.nc").write_bytes(b"")
    r = CliRunner().invoke(main, ["run", "--bed", str(tmp_path / "bed.nc"), "--L", "5"])
    assert r.exit_code == 2 and "applies to the lattice" in r.output
