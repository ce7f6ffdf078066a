"""Deterministic reductions over the serial kernels' fixed chunks, on any number of ranks.

The serial sums (``numba_kernels.chunked_sum``, ``rkc_error_sq``) split the n bridges into
64 fixed chunks (``decompose.chunk_bounds``), sum each chunk sequentially from 0.0 and add
the chunk partials in chunk order. A rank owns whole chunks (``decompose.make_plans``), so
it computes those partials exactly as the serial kernel does; an ``Allgatherv`` puts the
64 partials of all ranks in chunk order on every rank, and the same sequential
combination gives the serial result bit for bit, for every rank count up to 64. On lattice
row plans a rank boundary may cut a chunk: the lower rank's running sum of its part is sent
on and the upper rank sums its part on from it (``span_partials_*``, ``MPIBackend``), which
is the same sequential sum.

What the serial code would have to change for more than 64 ranks (proposal, docs/mpi.md):
chunks of a fixed *size* (e.g. 2^15 bridges) instead of a fixed *count*, so that there are
enough blocks for any rank count and the partition never depends on it; the combination
of the block partials stays sequential in block order (n / 2^15 additions: nothing).

The integrators divide two global sums by the *local* array length (``total(P) /
P.shape[0]`` for the mean field's <P>, ``rkc_error_sq / V.shape[0]`` for the RMS error):
:func:`local_units` returns a value r with fl(r / n_local) == fl(S / n_global), so those
quotients are the serial ones bit for bit (the request to pass n_global instead is in the
report; with it, this goes away).
"""

from __future__ import annotations

import math

import numpy as np

from pendular._jit import jit

__all__ = ["chunk_partials_sum", "chunk_partials_rkc", "span_partials_sum", "span_partials_rkc",
           "combine", "local_units", "serial_sum"]


@jit
def span_partials_sum(x, bounds, c0, c1, lo, hi, s0, part, p0):
    """part[c - p0] = the sequential sum of chunk c over the bridges lo..hi-1 x holds (x[0] is
    bridge lo), from s0 for chunk c0 and from 0.0 for the others.

    A chunk cut by a rank boundary is summed on from the lower rank's partial (s0), so the
    sum is the serial one bit for bit (``MPIBackend``'s reductions on lattice row plans).
    """
    for c in range(c0, c1):
        s = s0 if c == c0 else 0.0
        for i in range(max(bounds[c], lo) - lo, min(bounds[c + 1], hi) - lo):
            s += x[i]
        part[c - p0] = s


@jit
def span_partials_rkc(V0, D, F0, F1, h, atol, rtol, bounds, c0, c1, lo, hi, s0, part, p0):
    """:func:`span_partials_sum` of the squared weighted RKC2 error (``numba_kernels.rkc_error_sq``)."""
    for c in range(c0, c1):
        s = s0 if c == c0 else 0.0
        for i in range(max(bounds[c], lo) - lo, min(bounds[c + 1], hi) - lo):
            est = (-12.0 * D[i] + 6.0 * h * (F0[i] + F1[i])) / 15.0
            w = atol + rtol * max(abs(V0[i]), abs(V0[i] + D[i]))
            r = est / w
            s += r * r
        part[c - p0] = s


def chunk_partials_sum(x, bounds, c0, c1, lo, part):
    """part[c - c0] = sequential sum of the whole chunk c (global bounds; x holds bridges lo.. locally)."""
    span_partials_sum(x, bounds, c0, c1, lo, bounds[c1], 0.0, part, c0)


def chunk_partials_rkc(V0, D, F0, F1, h, atol, rtol, bounds, c0, c1, lo, part):
    """Per-chunk sums of the squared weighted RKC2 error over whole chunks c0..c1-1."""
    span_partials_rkc(V0, D, F0, F1, h, atol, rtol, bounds, c0, c1, lo, bounds[c1], 0.0, part, c0)


@jit
def combine(part):
    """Chunk partials added in chunk order, from 0.0 (as the serial kernels do)."""
    tot = 0.0
    for c in range(part.shape[0]):
        tot += part[c]
    return tot


def serial_sum(x) -> float:
    """The serial ``chunked_sum`` of x through the chunk partials (one rank; for tests)."""
    from pendular.parallel.decompose import chunk_bounds

    x = np.ascontiguousarray(x, np.float64)
    b = chunk_bounds(x.shape[0])
    part = np.zeros(b.shape[0] - 1)
    chunk_partials_sum(x, b, 0, b.shape[0] - 1, 0, part)
    return float(combine(part))


def local_units(S: float, n_global: int, n_local: int) -> float:
    """r with fl(r / n_local) == fl(S / n_global) (nearest such r; S / n_global * n_local if none)."""
    if n_local == n_global or not math.isfinite(S):
        return S * n_local / n_global if n_local != n_global else S
    q = S / n_global
    r0 = q * n_local
    r = r0
    for _ in range(8):                       # the quotient is monotone in r: walk towards q
        d = r / n_local
        if d == q:
            return r
        r = math.nextafter(r, math.inf if d < q else -math.inf)
    return r0
