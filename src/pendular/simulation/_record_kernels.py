"""One pass over the live bridges at an output time: kept mode labels, contact-angle classes, and the
initial-volume classes' volume sums (what :class:`pendular.simulation.recorder.Recorder` records besides
the moments of :func:`pendular.analysis.observables.summary`).

The NumPy expressions these replace stay in the recorder as their twins (``Recorder._record_pass_np``);
both give the same bits: the label test is the same IEEE expression, the counts are integers, and the
class sums add the volumes in ascending bridge order, as ``np.bincount`` with weights does. At 6.5e5
bridges the NumPy path made about 15 array passes and temporaries per output time (about 15 ms); this is
one pass.
"""

from __future__ import annotations

import numpy as np

from pendular._jit import jit


@jit
def record_pass(V, mode, theta, pos, kept, V_ref, label, atol, rtol, hi, lo, out_mode, sums):
    """For the live bridge q (start-bridge position pos[q], or q when pos is empty):

    - kept label: where |V[q] - V_ref| > atol + rtol |V_ref| (V_ref float32; rtol here includes
      float32's eps), kept <- mode[q] and V_ref <- V[q]; out_mode[q] <- kept;
    - sums[label] += V[q] (ascending q; pos must be ascending);
    returns (number with theta > hi, number with theta < lo and not > hi).
    """
    n = V.shape[0]
    use_pos = pos.shape[0] > 0
    n_hi = 0
    n_lo = 0
    for q in range(n):
        i = pos[q] if use_pos else q
        v = V[q]
        ref = np.float64(V_ref[i])
        if abs(v - ref) > atol + rtol * abs(ref):
            kept[i] = mode[q]
            V_ref[i] = np.float32(v)
        out_mode[q] = kept[i]
        sums[label[i]] += v
        th = theta[q]
        if th > hi:
            n_hi += 1
        elif th < lo:
            n_lo += 1
    return n_hi, n_lo
