"""What a run returns: the results Dataset, the final state, the statistics, and the summary.

The Dataset has the variables of :data:`pendular.io.results.VARIABLES` (and
:data:`EXTRA_VARIABLES`), units in every variable's attributes and the run's
configuration, seed and package version in the Dataset attributes; it is what
``pendular run`` writes, and ``xarray.open_dataset`` reads it back.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

__all__ = ["Results", "summary", "EXTRA_VARIABLES"]

#: Variables beyond :data:`pendular.io.results.VARIABLES` (dims, units, long name).
EXTRA_VARIABLES: dict[str, tuple[tuple[str, ...], str, str]] = {
    "V0": (("bridge",), "R0^3", "bridge volume at t = 0"),
    "S": (("bridge",), "R0", "surface-to-surface gap of the bridge's beads"),
    "xi": (("bridge",), "1", "Derjaguin factor 2 r_i r_j / (r_i + r_j) / R0"),
    "bead_i": (("bridge",), "1", "first bead of the bridge"),
    "bead_j": (("bridge",), "1", "second bead of the bridge"),
    "alive": (("bridge",), "1", "1 if the bridge exists at the end, 0 if it ruptured"),
    "n_alive": (("time",), "1", "number of existing bridges"),
    "film_V": (("time",), "R0^3", "liquid held as films by beads without bridges"),
    "fraction_theta_near_a": (("time",), "1", "fraction of bridges with theta > theta_a - theta_class"),
    "fraction_theta_mid": (("time",), "1", "fraction of bridges with theta between the two classes"),
    "fraction_theta_near_r": (("time",), "1", "fraction of bridges with theta < theta_r + theta_class "
                                               "(and not near theta_a)"),
}


@dataclass
class Results:
    """The outcome of :meth:`pendular.Simulation.run`.

    dataset : xarray.Dataset (the results file's content).
    state : the final :class:`pendular.transport.TransportState` of the existing bridges.
    stats : run statistics (n_bridges, rhs_evaluations, n_steps, n_rejected, wall_s,
        bridge_steps_per_s, volume_drift, n_ruptured_run, ...).
    """

    dataset: xr.Dataset
    state: Any
    stats: dict = field(default_factory=dict)

    @classmethod
    def build(cls, sim, stats: dict, *, save_state: bool = False) -> "Results":
        from pendular import __version__
        from pendular.io.results import make_dataset

        data = sim.recorder.data()
        n = sim.network.n_bridges
        st = sim.state
        if save_state:
            ids = sim.liquid.ids
            full = {k: np.zeros(n) for k in ("V", "beta", "theta", "P")}
            mode = np.zeros(n, np.int8)
            for k in full:
                full[k][ids] = getattr(st, k)
            mode[ids] = st.mode
            data.update(full)
            data["mode"] = mode
            if not sim._uniform:
                a, b = sim.liquid.ends()
                alive = sim.liquid.to_dict()["alive"]
                data.update({"V0": sim.V0, "S": np.asarray(sim.S), "xi": np.asarray(sim.xi), "bead_i": a,
                             "bead_j": b, "alive": alive.astype(np.int8)})
        h = sim.hysteresis
        net = sim.network
        attrs: dict[str, Any] = {
            "title": f"pendular {sim.model} run",
            "pendular_version": __version__,
            "model": sim.model, "integrator": sim.integrator, "backend": sim.backend_name,
            "theta_r": h.theta_r, "theta_a": h.theta_a, "dtheta_deg": math.degrees(h.dtheta),
            "n_beads": int(net.n_beads), "mean_coordination": float(net.mean_coordination()),
            "mean_volume": float(sim.recorder.rows[0]["mean_V"]), "volumes": sim.volume_source,
            "rupture_criterion": sim.rupture, "liquid_total": sim.total0,
            "rtol": sim.params.rtol, "atol": float(sim.atol),
            "theta_class_deg": math.degrees(sim.recorder.theta_classes[1] - h.theta_r),
            "units": "lengths R0, volumes R0^3, pressures gamma/R0, time T0, angles rad",
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        de = _effective_diffusion(sim)
        if de is not None:
            attrs.update(de)
        attrs.update({k: v for k, v in stats.items() if isinstance(v, (int, float, str))})
        attrs.update(sim.attrs)
        ds = make_dataset(data, attrs, extra_meta=EXTRA_VARIABLES)
        if sim.T0 is not None:
            ds = ds.assign_coords(
                time_s=("time", ds["time"].values * sim.T0, {"units": "s", "long_name": "physical time"}),
                pdf_time_s=("pdf_time", ds["pdf_time"].values * sim.T0,
                            {"units": "s", "long_name": "physical time of the volume PDF"}))
            ds.attrs["T0_s"] = float(sim.T0)
        return cls(dataset=ds, state=st, stats=dict(stats))

    # ---- the summary and figures --------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """The JSON summary of ``pendular run --json`` (see :func:`summary`)."""
        return summary(self.dataset)

    def final(self) -> dict[str, Any]:
        """Final values of the scalar series plus the statistics (JSON-ready)."""
        out = {k: float(v[-1]) for k, v in self.series.items()}
        out.update(self.stats)
        return out

    def plot(self, out_dir: str | Path) -> list[Path]:
        """Write the standard figures (PNG) of this run into ``out_dir``; returns their paths."""
        from pendular.analysis.plots import plot_standard

        Path(out_dir).mkdir(parents=True, exist_ok=True)
        return list(plot_standard([self.dataset], out_dir))

    def write(self, path: str | Path) -> Path:
        """Write the results file (netCDF-4, atomically)."""
        from pendular.io.results import write_results

        return write_results(self.dataset, path)

    # ---- array views (the engine's names) ------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        """Output times [T0]."""
        return self.dataset["time"].values

    @property
    def series(self) -> dict[str, np.ndarray]:
        """Scalar series on the output times, by name (units in the Dataset)."""
        from pendular.simulation.recorder import SERIES

        return {k: self.dataset[k].values for k in SERIES if k in self.dataset}

    @property
    def pdf_t(self) -> np.ndarray:
        return self.dataset["pdf_time"].values

    @property
    def pdf_edges(self) -> np.ndarray:
        return self.dataset["volume_edge"].values

    @property
    def pdf(self) -> np.ndarray:
        return self.dataset["volume_pdf"].values

    @property
    def theta_mean(self) -> np.ndarray:
        return self.dataset["theta_vs_V"].values

    @property
    def theta_count(self) -> np.ndarray:
        return self.dataset["theta_count"].values

    @property
    def init_edges(self) -> np.ndarray:
        d = self.dataset
        return np.append(d["initial_bin_lo"].values, d["initial_bin_hi"].values[-1])

    @property
    def binned_V(self) -> np.ndarray:
        return self.dataset["binned_mean_V"].values

    @property
    def init_count(self) -> np.ndarray:
        return self.dataset["initial_bin_count"].values


#: The continuum diffusion constants in the attributes and the JSON summary [R0^2/T0] and times [T0]:
#: D_e/tau_e the package's headline (pinned at the mid angle's beta with hysteresis, else sliding);
#: the paper's two definitions: sliding at theta_r, and pinned at beta(V_inf, theta_r).
DIFFUSION_KEYS = ("D_e", "tau_e", "D_e_sliding_theta_r", "tau_e_sliding_theta_r", "D_e_pinned_beta_inf",
                  "tau_e_pinned_beta_inf")


def _effective_diffusion(sim) -> dict[str, float] | None:
    """The :data:`DIFFUSION_KEYS` at the final mean volume, S = 0 and the mean xi (SPEC section 3);
    None (the keys left out) when no bridge is left: the continuum has no mean volume to take them at."""
    from pendular.transport import effective_diffusion

    if sim.state.V.size == 0:
        return None

    try:
        de = effective_diffusion(sim.table, float(np.mean(sim.state.V)), sim.hysteresis.theta_r,
                                 sim.hysteresis.theta_a, N_c=sim.network.mean_coordination(), d=3,
                                 C=sim.params.C_meanfield, xi=float(np.mean(sim.xi)))
    except (ValueError, ArithmeticError):
        return None
    vals = (de.D_e, de.tau_e, de.D_sliding_r, de.tau_sliding_r, de.D_pinned_beta_r, de.tau_pinned_beta_r)
    return {k: float(v) for k, v in zip(DIFFUSION_KEYS, vals)}


def summary(ds: xr.Dataset) -> dict[str, Any]:
    """The JSON summary of a run from its results Dataset: final values, counters, the series.

    ``bridge_steps_per_s`` = bridge-flux evaluations of the integration loop / its wall
    time, leaving out the first step, which compiles the kernels (``compile_s``: that step's
    wall time less its share at the later rate; set-up and table loading are outside the loop).
    """
    a = ds.attrs

    def last(name: str) -> float:
        return float(ds[name].values[-1])

    out: dict[str, Any] = {
        "n_bridges": int(a["n_bridges"]),
        "n_bridges_final": int(a.get("n_bridges_final", a["n_bridges"])),
        "t_end": float(ds["time"].values[-1]),
        "sigma_v2": last("sigma_v2"), "sigma_p2": last("sigma_p2"),
        "volume_drift": last("volume_drift"),
        "fraction_advancing": last("fraction_advancing"), "fraction_pinned": last("fraction_pinned"),
        "fraction_receding": last("fraction_receding"),
        "fraction_theta_near_a": last("fraction_theta_near_a"), "fraction_theta_mid": last("fraction_theta_mid"),
        "fraction_theta_near_r": last("fraction_theta_near_r"),
        "rhs_evaluations": int(a.get("rhs_evaluations", 0)), "n_steps": int(a.get("n_steps", 0)),
        "wall_s": float(a.get("wall_s", float("nan"))),
        "bridge_steps_per_s": float(a.get("bridge_steps_per_s", float("nan"))),
        "compile_s": float(a.get("compile_s", 0.0)),
        **{k: float(a.get(k, float("nan"))) for k in DIFFUSION_KEYS},
        "model": str(a.get("model", "")), "integrator": str(a.get("integrator", "")),
        "theta_r_deg": math.degrees(float(a["theta_r"])), "theta_a_deg": math.degrees(float(a["theta_a"])),
        "seed": int(a.get("seed", -1)),
        "n_ruptured": int(a.get("n_ruptured_run", 0)) + int(a.get("n_ruptured_beyond", 0)),
        "film_volume": float(a.get("film_volume", 0.0)),
        "series": {"t": ds["time"].values.tolist(), "sigma_v2": ds["sigma_v2"].values.tolist(),
                   "sigma_p2": ds["sigma_p2"].values.tolist(),
                   **{k: ds[k].values.tolist() for k in ("fraction_theta_near_a", "fraction_theta_mid",
                                                         "fraction_theta_near_r") if k in ds}},
    }
    for k in ("R0", "R0_unit", "source"):
        if k in a:
            out[k] = a[k].item() if hasattr(a[k], "item") else a[k]
    if "output_path" in a:
        out["out"] = str(a["output_path"])
    return out
