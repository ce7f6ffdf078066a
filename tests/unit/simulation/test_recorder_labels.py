"""Kept mode labels of the recorder: a bridge keeps its label while its volume change since the label
was set lies below the integrator's resolution atol + rtol |V|."""

from types import SimpleNamespace

import numpy as np
import pytest

from pendular.simulation.recorder import Recorder


def _state(t, V, mode):
    V = np.asarray(V, float)
    return SimpleNamespace(t=t, V=V, P=np.zeros_like(V), theta=np.full(V.size, 0.3),
                           mode=np.asarray(mode, np.int8))


def _rec(V0, ids0=None):
    return Recorder(np.asarray(V0, float), ids0, float(np.sum(V0)), [0.0], 4, 2, tolerances=(1e-9, 1e-4))


def test_labels_kept_below_resolution_and_taken_above():
    rec = _rec([1.0, 1.0, 1.0])
    rec.record(_state(0.0, [1.0, 1.0, 1.0], [1, 1, 1]), None, 0.0)
    # sub-resolution wiggles (1e-6 << 1e-4 |V|) with flipped raw modes: labels stay advancing
    rec.record(_state(1.0, [1.0 + 1e-6, 1.0 - 1e-6, 1.0], [0, -1, 0]), None, 0.0)
    assert rec.rows[-1]["fraction_advancing"] == 1.0
    # bridge 0 has now moved by 1e-3 > 1e-4 since its label was set: it takes the new mode
    rec.record(_state(2.0, [1.0 + 1e-3, 1.0 - 1e-6, 1.0], [-1, -1, 0]), None, 0.0)
    r = rec.rows[-1]
    assert (r["fraction_receding"], r["fraction_advancing"]) == (1 / 3, 2 / 3)
    # many sub-resolution steps in one direction add up against the reference volume, not the last output
    V1 = 1.0 - 1e-6
    for k in range(2, 200):
        rec.record(_state(1.0 + k, [1.0 + 1e-3, V1 - k * 1e-6, 1.0], [-1, 0, 0]), None, 0.0)
    assert rec.kept_mode[1] == 0   # drifted 2e-4 > 1e-4 in total: label updated


def test_labels_follow_bridges_through_ruptures_and_checkpoints():
    rec = _rec([1.0, 2.0, 3.0], ids0=np.array([4, 7, 9]))
    rec.record(_state(0.0, [1.0, 2.0, 3.0], [1, 1, 1]), np.array([4, 7, 9]), 0.0)
    rec.record(_state(1.0, [1.5, 3.0], [-1, 1]), np.array([4, 9]), 0.0)   # bridge 7 ruptured
    assert list(rec.kept_mode) == [-1, 1, 1]
    again = Recorder.from_dict(rec.to_dict())
    for r in (rec, again):
        r.record(_state(2.0, [1.5, 3.0 + 1e-8], [1, 0]), np.array([4, 9]), 0.0)
    assert list(again.kept_mode) == list(rec.kept_mode) == [-1, 1, 1]
    assert rec.V_ref.dtype == np.float32 and rec.kept_mode.dtype == np.int8   # 5 B per bridge


def test_meanfield_labels_stop_flipping_once_flows_stop(monkeypatch):
    """Mean field, L = 8 lattice, theta_r = 7 deg, dtheta = 25 deg, t_end = 1: once sigma_p^2 is at
    round-off (< 1e-10 (gamma/R0)^2) the raw integrator modes still change (measured at L = 10: the raw
    pinned fraction drifts 0.394 -> 0.424 between t = 0.006 and 1) while no volume moves resolvably; the
    reported fractions must then stay exactly constant."""
    from pendular.network.lattice import CubicLattice
    from pendular.simulation import ExponentialVolumes, Hysteresis, OutputGrid, Simulation
    from pendular.transport.integrators import RKC2

    # RKC2's first-order landing steps leave no round-off mode flips in this run; the guard needs
    # raw flips to have something to hold, so run RKC2's second-order steps only
    monkeypatch.setattr(RKC2, "ORDER1_STAGES", 0)

    raw = []
    sim = Simulation(CubicLattice(8), Hysteresis.from_degrees(7.0, 32.0),
                     volumes=ExponentialVolumes(mean=0.02, seed=1), model="meanfield")
    ds = sim.run(1.0, output=OutputGrid(n_times=40, t_first=1e-5),
                 observers=[lambda t, st: raw.append(st.mode.copy())]).dataset
    late = np.flatnonzero(ds["sigma_p2"].values < 1e-10)
    assert late.size >= 10, ds["sigma_p2"].values
    raw_changes = sum(int(np.any(raw[k] != raw[late[0]])) for k in late)
    assert raw_changes > 0   # the round-off flips this test guards against do happen here
    for name in ("fraction_advancing", "fraction_pinned", "fraction_receding"):
        f = ds[name].values[late]
        assert np.all(f == f[0]), (name, f)


def test_adaptive_pdf_bins_follow_each_time():
    """Equal-count bins per PDF time: a narrow late distribution keeps all k bins (the fixed bins over
    the t = 0 range put it into a few), each bin holds n/k bridges, and the density integrates to 1."""
    rng = np.random.default_rng(3)
    V0 = rng.exponential(0.02, 2000)
    rec = Recorder(V0, None, V0.sum(), [0.0, 1.0], 30, 4, tolerances=(1e-9, 1e-4))
    rec.record(_state(0.0, V0, np.ones(V0.size)), None, 0.0)
    Vl = 0.02 * (1 + 0.01 * rng.standard_normal(V0.size))
    rec.record(_state(1.0, Vl, np.zeros(V0.size)), None, 0.0)
    d = rec.data()
    e, pdf, cnt = d["adaptive_volume_edge"], d["adaptive_volume_pdf"], d["adaptive_theta_count"]
    assert e.shape == (2, 31) and np.all(np.diff(e, axis=1) > 0)
    for k in range(2):
        assert float((pdf[k] * np.diff(e[k])).sum()) == pytest.approx(1.0, rel=1e-12)
        assert cnt[k].sum() == V0.size and cnt[k].min() >= 60 and cnt[k].max() <= 75
    fixed = d["volume_pdf"][1] > 0
    assert fixed.sum() <= 3   # the defect this fixes: the late PDF on the t = 0 bins has 2-3 points
