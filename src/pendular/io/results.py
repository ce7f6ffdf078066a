"""Results of a network run as an xarray Dataset in netCDF-4 (HDF5) files.

Layout (dimensions):

- ``time``: the log-spaced output grid (T0); every time series lives on it.
- ``pdf_time`` x ``volume_bin``: volume PDFs and the mean contact angle per
  volume bin at selected times; bin edges in ``volume_edge``.
- ``time`` x ``initial_bin``: mean volume of the bridges grouped by their
  volume at t = 0 (the paper's binned relaxation curves).
- ``bridge`` (optional): the final per-bridge state.

Every variable carries ``units`` and ``long_name``. The Dataset attributes hold
the full configuration as TOML (``config_toml``), the seed, the package
version, D_e and tau_e, wall time and right-hand-side evaluations, so any
figure can be redrawn from the file alone. Files open directly with
``xarray.open_dataset(path, engine="h5netcdf")``.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from pendular.errors import ConfigError, DomainError
from pendular.io.atomic import write_bytes_atomic

__all__ = ["VARIABLES", "make_dataset", "write_results", "open_results", "ENGINE"]

ENGINE = "h5netcdf"

VARIABLES: dict[str, tuple[tuple[str, ...], str, str]] = {
    # name: (dims, units, long_name)
    "time": (("time",), "T0", "time"),
    "mean_V": (("time",), "R0^3", "mean bridge volume <V>"),
    "mean_P": (("time",), "gamma/R0", "mean capillary pressure <P>"),
    "sigma_v2": (("time",), "R0^6", "variance of bridge volumes sigma_v^2"),
    "sigma_p2": (("time",), "gamma^2/R0^2", "variance of capillary pressures sigma_p^2"),
    "total_V": (("time",), "R0^3", "total liquid volume"),
    "volume_drift": (("time",), "1", "relative change of total volume since t = 0"),
    "fraction_advancing": (("time",), "1", "fraction of bridges advancing"),
    "fraction_pinned": (("time",), "1", "fraction of bridges pinned"),
    "fraction_receding": (("time",), "1", "fraction of bridges receding"),
    "V_min": (("time",), "R0^3", "smallest bridge volume"),
    "V_max": (("time",), "R0^3", "largest bridge volume"),
    "mean_theta": (("time",), "rad", "mean contact angle of all bridges"),
    "binned_mean_V": (("time", "initial_bin"), "R0^3",
                      "mean volume of the bridges in each initial-volume bin (NaN: empty bin)"),
    "initial_bin_lo": (("initial_bin",), "R0^3", "lower edge of the initial-volume bin"),
    "initial_bin_hi": (("initial_bin",), "R0^3", "upper edge of the initial-volume bin"),
    "initial_bin_count": (("initial_bin",), "1", "bridges in the initial-volume bin"),
    "pdf_time": (("pdf_time",), "T0", "time of the volume PDF"),
    "volume": (("volume_bin",), "R0^3", "bridge volume (bin centre)"),
    "volume_edge": (("volume_edge",), "R0^3", "bridge volume bin edges"),
    "volume_pdf": (("pdf_time", "volume_bin"), "R0^-3", "probability density of bridge volumes"),
    "theta_vs_V": (("pdf_time", "volume_bin"), "rad",
                   "mean contact angle of the bridges in the volume bin (NaN: empty bin)"),
    "theta_count": (("pdf_time", "volume_bin"), "1", "bridges in the volume bin"),
    "adaptive_volume_edge": (("pdf_time", "adaptive_edge"), "R0^3",
                             "edges of the equal-count volume bins chosen at each PDF time"),
    "adaptive_volume": (("pdf_time", "adaptive_bin"), "R0^3", "geometric centre of the per-time volume bin"),
    "adaptive_volume_pdf": (("pdf_time", "adaptive_bin"), "R0^-3",
                            "probability density of bridge volumes on the per-time bins"),
    "adaptive_theta_vs_V": (("pdf_time", "adaptive_bin"), "rad",
                            "mean contact angle in the per-time volume bin (NaN: empty bin)"),
    "adaptive_theta_count": (("pdf_time", "adaptive_bin"), "1", "bridges in the per-time volume bin"),
    "V": (("bridge",), "R0^3", "final bridge volume"),
    "beta": (("bridge",), "rad", "final filling angle"),
    "theta": (("bridge",), "rad", "final contact angle"),
    "mode": (("bridge",), "1", "final contact-line mode (+1 advancing, 0 pinned, -1 receding)"),
    "P": (("bridge",), "gamma/R0", "final capillary pressure"),
}
"""Known variables: dimensions, units, long names. Other names are accepted with given attrs."""

_COORDS = ("time", "pdf_time", "volume")

#: Bin means that are undefined for empty bins: NaN is allowed exactly where the count is 0.
MASKED = {"theta_vs_V": "theta_count", "binned_mean_V": "initial_bin_count",
          "adaptive_theta_vs_V": "adaptive_theta_count"}


def _attr_value(key: str, v: Any) -> Any:
    """netCDF attributes take numbers, strings and 1-D arrays; bools become 0/1."""
    if isinstance(v, bool) or isinstance(v, np.bool_):
        return int(v)
    if isinstance(v, (int, float, str, np.integer, np.floating)):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        return np.asarray(v)
    raise ConfigError(f"result attribute {key} = {v!r} is not a number, string or array")


def make_dataset(data: Mapping[str, Any], attrs: Mapping[str, Any] | None = None,
                 extra_meta: Mapping[str, tuple[tuple[str, ...], str, str]] | None = None
                 ) -> xr.Dataset:
    """Assemble the results Dataset from named arrays; checks dims and finiteness.

    ``data`` maps variable names of :data:`VARIABLES` (or ``extra_meta``) to
    arrays of matching shapes; ``time`` is required. Non-finite values are
    refused (a run never stores NaN/inf silently), except the bin means of
    :data:`MASKED`, which are NaN exactly where their bin count is 0.
    """
    meta = dict(VARIABLES)
    if extra_meta:
        meta.update(extra_meta)
    if "time" not in data:
        raise ConfigError("results need a 'time' array")
    coords: dict[str, Any] = {}
    data_vars: dict[str, Any] = {}
    for name, arr in data.items():
        if name not in meta:
            raise ConfigError(f"result variable {name!r} has no declared dims/units; "
                              f"known: {', '.join(meta)}")
        dims, units, long_name = meta[name]
        a = np.asarray(arr)
        if a.ndim != len(dims):
            raise ConfigError(f"result variable {name!r} has shape {a.shape}, expected dims {dims}")
        if a.dtype.kind == "f":
            bad_mask = ~np.isfinite(a)
            if name in MASKED and MASKED[name] in data:
                # empty bins have no mean: NaN there (and only there) is the missing-value marker
                empty = np.broadcast_to(np.asarray(data[MASKED[name]]) == 0, a.shape)
                bad_mask = bad_mask & ~(empty & np.isnan(a))
            if bad_mask.any():
                bad = int(np.flatnonzero(bad_mask.ravel())[0])
                raise DomainError(f"result variable {name!r} is not finite at flat index {bad} "
                                  f"(value {a.ravel()[bad]!r}); allowed: finite numbers"
                                  + (f" (NaN only where {MASKED[name]} = 0)" if name in MASKED else ""))
        var = xr.Variable(dims, a, attrs={"units": units, "long_name": long_name})
        (coords if name in _COORDS else data_vars)[name] = var
    ds = xr.Dataset(data_vars=data_vars, coords=coords)
    for k, v in (attrs or {}).items():
        ds.attrs[k] = _attr_value(k, v)
    return ds


def write_results(ds: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Write ``ds`` to a netCDF-4 file (h5netcdf engine), atomically.

    The file is rendered into memory first and the bytes are written by
    :func:`pendular.io.atomic.write_bytes_atomic`: HDF5 crashes the process
    (SIGSEGV) when the disk fills during its own write, so it never writes to
    disk here. A full disk, a read-only directory etc. raise
    :class:`~pendular.errors.OutputError` ("no space left writing PATH"); the
    previous file under ``path`` is then left as it was and no temporary file
    remains. Costs one in-memory copy of the encoded file.
    """
    return write_bytes_atomic(path, _render(ds))


def _render(ds: xr.Dataset) -> bytes | memoryview:
    """The netCDF-4 bytes of ``ds`` (h5netcdf into memory, never onto disk)."""
    try:
        data = ds.to_netcdf(engine=ENGINE, invalid_netcdf=False)
    except (ValueError, TypeError):  # an xarray that renders only scipy files without a path
        data = None
    if not isinstance(data, (bytes, bytearray, memoryview)):
        buf = io.BytesIO()
        ds.to_netcdf(buf, engine=ENGINE, invalid_netcdf=False)
        data = buf.getbuffer()
    return data


def open_results(path: str | os.PathLike[str]) -> xr.Dataset:
    """Open a results file fully into memory (the file is closed on return)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"results file {str(p)!r} does not exist")
    try:
        with xr.open_dataset(p, engine=ENGINE) as ds:
            return ds.load()
    except (OSError, ValueError) as exc:
        raise ConfigError(f"results file {str(p)!r} cannot be read as netCDF: {exc}") from None
