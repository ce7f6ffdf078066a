"""Set-up B on 1, 3 and 4 ranks with lattice row plans: the serial run bit for bit.

The ranks own whole z rows and run the lattice kernels (``parallel.kernels``); these sizes
put rank boundaries inside reduction chunks (summed on across the ranks) and give windows
that wrap around the periodic x direction. Launched as in test_mpi_runs (skipped without MPI).
"""

import pytest
from test_mpi_runs import _WHY, _bit_for_bit, launch

import pendular
from pendular.parallel import decompose as dc

pytestmark = pytest.mark.skipif(bool(_WHY), reason=_WHY or "MPI available")


@pytest.mark.parametrize("n, L", [(1, 8), (3, 9), (4, 7)])
def test_setup_b_on_row_plans_is_the_serial_run_bit_for_bit(n, L):
    plans = dc.make_plans(pendular.cubic_lattice(L), n, lattice_rows=True)
    b = plans[0].bounds
    if n > 1:       # the case the continued chunk sums are for
        assert any(p.own_lo not in set(b.tolist()) for p in plans[1:])
    rep = launch(n, "setup-b", "--L", L, "--t-end", 1e-3, "--pad-pow2")
    _bit_for_bit(rep, n)
