"""Ruptures across ranks: the serial liquid rule replayed exactly on every rank.

``simulation.events.Liquid.rupture`` ruptures a list of bridges in order: each ruptured
volume is halved, each half shared equally by the bridges still alive on that bead (or kept
as the bead's film). The receivers of a bridge on a rank boundary are owned by several
ranks, and a bridge ruptured later in the same event may itself have received liquid from
an earlier one, so its volume at its turn is its committed volume plus those shares.

Exact across ranks: the list of ruptured bridges (the same on every rank) and their
committed volumes (sent by their owners: ``gather_ruptured``) are all a rank needs. Every
rank replays the whole list with the serial arithmetic on a shadow of the ruptured bridges'
volumes and applies each share to the receivers it holds; alive flags and films are
replicated and updated identically. Every volume, film and flag is then the serial one bit
for bit, and the liquid is conserved to round-off across ranks as in the serial run.
"""

from __future__ import annotations

import numpy as np

__all__ = ["gather_ruptured", "replay_rupture"]


def gather_ruptured(comm, plan, ruptured, V_local) -> np.ndarray:
    """Committed volumes of the (global) ``ruptured`` bridges, from their owners, on every rank."""
    q = np.asarray(ruptured, np.int64)
    mine = (q >= plan.own_lo) & (q < plan.own_hi)
    vals = np.zeros(q.size)
    vals[mine] = V_local[plan.own.start + (q[mine] - plan.own_lo)]
    from mpi4py import MPI

    out = np.zeros(q.size)
    comm.Allreduce(vals, out, op=MPI.SUM)       # one owner per entry, zeros elsewhere: exact
    return out


def replay_rupture(ruptured, V_ruptured, incidence, alive, film, V_local=None, local_of=None):
    """Apply ``Liquid.rupture(ruptured, V)`` to this rank's arrays; returns the receivers (global, sorted).

    ruptured : global bridge ids, in the engine's order (identical on all ranks);
    V_ruptured : their committed volumes (``gather_ruptured``); incidence : ``Liquid._incidence()``
    (a, b, members, ptr) of the original bridges; alive (n,) bool and film (beads,) replicated,
    updated in place; V_local : this rank's volumes, updated in place at ``local_of(global ids)``
    (local index, or -1 where the rank does not hold that bridge).
    """
    a, b, members, ptr = incidence
    shadow = {int(q): float(v) for q, v in zip(ruptured, V_ruptured)}
    got = []
    for q in ruptured:
        q = int(q)
        if not alive[q]:
            continue
        alive[q] = False
        half = 0.5 * shadow[q]
        shadow[q] = 0.0
        if V_local is not None:
            lq = local_of(np.array([q]))[0]
            if lq >= 0:
                V_local[lq] = 0.0
        for bead in (a[q], b[q]):
            mem = members[ptr[bead]:ptr[bead + 1]]
            on = mem[alive[mem]]
            if on.size == 0:
                film[bead] += half
                continue
            share = half / on.size
            for r in on.tolist():                 # the ruptured ones of later turns
                if r in shadow:
                    shadow[r] += share
            if V_local is not None:
                lo = local_of(on)
                held = lo >= 0
                V_local[lo[held]] += share
            got.extend(on.tolist())
    rec = np.unique(np.asarray(got, dtype=np.int64))
    return rec[alive[rec]]
