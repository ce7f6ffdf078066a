"""Shaking with flow: a flow segment in which every flowing bridge ruptures (issue 15.3).

In the network model the bridges' liquid moves only between bridges sharing a bead, so the
last bridge of a connected set gains liquid and cannot rupture by flow alone; a segment ends
with no bridge left only when the engine ruptures the last ones together, i.e. the bridge
that stops the integrator and those within ``FOLD_RATIO`` of their own rupture gap. The
coupled prepare holds such near-fold bridges out of a segment (``hold_ratio`` = None, the
engine's FOLD_RATIO), so here they are let in (``hold_ratio`` = 1) on a three-bead chain: two
bridges (0, 1) and (1, 2), each at 0.9995 of its exact rupture gap S*(V, theta_a). The engine
then runs on with no bridge (docs/DESIGN.md, session 8), and the coupled path must hand its
films back, keep no state, conserve the liquid and let set-up A form bridges again from the
films.
"""

import math

import numpy as np
import pytest

from pendular.particles.coupled import CoupledFlow, _default_table
from pendular.particles.liquid import Liquid
from pendular.simulation.events import FOLD_RATIO, rupture_gaps

THETA_A = math.radians(32.0)
THETA_R = math.radians(7.0)
BOX = (40.0, 40.0, 20.0)


def _chain(VA: float, VB: float, ratio: float):
    """Three unit beads on a line, bridges (0, 1) and (1, 2) of volumes VA, VB at ``ratio`` S*."""
    tab = _default_table()
    s_star = rupture_gaps(tab, np.array([VA, VB]), np.ones(2), np.full(2, THETA_A), "exact")
    SA, SB = ratio * s_star
    x = np.array([[10.0, 10.0, 5.0], [12.0 + SA, 10.0, 5.0], [14.0 + SA + SB, 10.0, 5.0]])
    r = np.ones(3)
    liq = Liquid.evenly(3, np.array([0, 1]), np.array([1, 2]), VA + VB, THETA_A)
    liq.V[:2] = VA, VB
    liq.total = liq.current_total()
    flow = CoupledFlow.start(liq, theta_r=THETA_R, theta_a=THETA_A, dt_step=0.1, flow_every=10, n_beads=3,
                             box=BOX, table=tab)
    return liq, flow, x, r


def _total(liq: Liquid) -> float:
    return math.fsum(liq.V[:liq.nb]) + math.fsum(liq.film)


def test_near_fold_bridges_are_held_by_default():
    """The default rule: both bridges lie beyond FOLD_RATIO S*, sit out, and nothing changes."""
    assert 0.9995 > FOLD_RATIO
    liq, flow, x, r = _chain(1e-2, 1.01e-2, 0.9995)
    V0, film0 = liq.V[:2].copy(), liq.film.copy()
    flow.flush(liq, x, r)             # nothing pending: no segment
    assert flow.n_segments == 0
    flow.pending = 10
    flow.flush(liq, x, r)
    assert flow.n_held == 2 and flow.n_ruptured_flow == 0 and liq.nb == 2
    assert np.array_equal(liq.V[:2], V0) and np.array_equal(liq.film, film0)


@pytest.mark.parametrize("VA, VB", [(1e-2, 1.01e-2), (1e-3, 1e-1), (1e-1, 1e-3)])
def test_every_flowing_bridge_ruptures_in_one_segment(VA, VB):
    liq, flow, x, r = _chain(VA, VB, 0.9995)
    flow.hold_ratio = 1.0
    total = liq.total
    flow.pending = 10
    flow.flush(liq, x, r)
    st = flow.stats()
    assert liq.nb == 0 and st["n_ruptured_flow"] == 2 and st["n_held"] == 0
    assert st["flow_time_T0"] == pytest.approx(1.0, rel=1e-12)
    # the liquid is in the films, finite, non-negative, conserved to round-off
    assert np.all(np.isfinite(liq.film)) and liq.film.min() >= 0.0
    assert abs(_total(liq) - total) <= 1e-12 * total
    assert abs(liq.drift()) <= 1e-12
    # the rupture rule (half of V to each bead, shared by the bridges still there): every bead
    # holds liquid, the middle one at least the half of the second bridge to rupture
    assert liq.film.min() > 0.0 and liq.film[1] >= 0.5 * min(VA, VB)
    # no contact-line state kept; a bridge that was never kept reports theta_a
    assert flow.keys.size == 0
    assert np.array_equal(flow.theta_of(np.array([0]), np.array([1])), [THETA_A])
    # the next segments run on an empty bed (only the flow time passes)
    flow.pending = 10
    flow.flush(liq, x, r)
    assert flow.n_segments == 2 and flow.t == pytest.approx(2.0, rel=1e-12) and liq.nb == 0
    # set-up A goes on: the beads (0, 1) touch again and form a bridge from the films
    x[1, 0] = 12.0
    liq.update(x, r, BOX[0], BOX[1], np.array([0]), np.array([1]))
    assert liq.nb == 1 and liq.V[0] > 0.0 and math.isfinite(liq.V[0])
    assert abs(liq.drift()) <= 1e-12
    flow.after_events(liq, 0)
    flow.pending = 10
    flow.flush(liq, x, r)        # one bridge at contact: it flows nowhere, stays, advancing
    assert liq.nb == 1 and flow.keys.size == 1 and abs(liq.drift()) <= 1e-12
    assert np.all(np.isfinite(liq.V[:1])) and np.all(np.isfinite(flow.P))
