"""The periodic simple cubic lattice of set-up B, with implicit incidence."""

from __future__ import annotations

import numpy as np

from pendular.errors import DomainError
from pendular.network.core import BridgeNetwork, _as_param, make_network

__all__ = ["CubicLattice", "cubic_lattice"]


class CubicLattice:
    """Periodic simple cubic lattice of touching unit beads with *implicit* incidence (set-up B).

    Same interface as :class:`BridgeNetwork` (``n_bridges``, ``n_beads``, ``S``,
    ``xi``, ``conductance``, ``box``, ``periodic``, ``neighbour_counts()``,
    ``degree()``, ``mean_coordination()``, ``bond_list()``, ``nbytes()``), but no
    per-bridge index array is stored: bead c = (x L + y) L + z sits at
    2 (x, y, z) [R0], and bridge 3 c + k joins it to its +x/+y/+z (k = 0/1/2)
    neighbour, so the kernels compute both beads from the bridge index (the
    lattice kernels in ``backends.numba_kernels`` never touch an incidence array:
    at L = 200 the arrays would cost 16 of the ~60 bytes per bridge).

    The explicit incidence (``bead_a``, ``bead_b``, ``a_ptr``, ``b_ptr``,
    ``b_perm``, ``bridges_per_bead``) is built on first access, for the general
    kernels and the NumPy backend, and then counted by :meth:`nbytes`.
    """

    #: bridges per bead (every bead has 6 bonds) and neighbour bridges per bridge
    BRIDGES_PER_BEAD = 6
    N_C = 10

    def __init__(self, L: int, conductance=1.0):
        if int(L) != L or L < 3:
            raise DomainError(f"L = {L!r} is outside the allowed range [3, inf) (integer)")
        L = int(L)
        if 3 * L ** 3 > np.iinfo(np.int32).max:
            raise DomainError(f"L = {L} gives more than 2^31 bridges")
        self.L = L
        self.n_beads = L ** 3
        self.S = np.zeros(1)
        self.xi = np.ones(1)
        self.conductance = _as_param("conductance", conductance, self.n_beads, 0.0, np.inf)
        self.box = np.full(3, 2.0 * L)
        self.periodic = (True, True, True)
        self._explicit = None

    def __repr__(self) -> str:
        return f"CubicLattice(L={self.L}, n_bridges={self.n_bridges})"

    @property
    def n_bridges(self) -> int:
        """Number of bridges, 3 L^3."""
        return 3 * self.n_beads

    @property
    def lattice_L(self) -> int:
        """L, the beads per side (the kernels' switch to the implicit lattice layout)."""
        return self.L

    def explicit(self) -> BridgeNetwork:
        """The same network as an explicit :class:`BridgeNetwork` (built once, then cached)."""
        if self._explicit is None:
            L = self.L
            c = np.arange(L ** 3, dtype=np.int64)
            x, y, z = c // (L * L), (c // L) % L, c % L
            nbr = np.stack([((x + 1) % L) * L * L + y * L + z,
                            x * L * L + ((y + 1) % L) * L + z,
                            x * L * L + y * L + (z + 1) % L], axis=1)
            self._explicit = make_network(np.repeat(c, 3), nbr.ravel(), L ** 3, S=0.0, xi=1.0,
                                          conductance=self.conductance, box=self.box,
                                          periodic=self.periodic)
        return self._explicit

    bead_a = property(lambda self: self.explicit().bead_a, doc="int32 (n,), built on first use")
    bead_b = property(lambda self: self.explicit().bead_b, doc="int32 (n,), built on first use")
    a_ptr = property(lambda self: self.explicit().a_ptr, doc="int32 (m+1,), built on first use")
    b_ptr = property(lambda self: self.explicit().b_ptr, doc="int32 (m+1,), built on first use")
    b_perm = property(lambda self: self.explicit().b_perm, doc="int32 (n,), built on first use")
    bridges_per_bead = property(lambda self: self.explicit().bridges_per_bead,
                                doc="int32 (m,), built on first use")

    def neighbour_counts(self) -> np.ndarray:
        """N_c = 10 for every bridge, int32 (n,)."""
        return np.full(self.n_bridges, self.N_C, np.int32)

    def mean_coordination(self) -> float:
        """<N_c> = 10."""
        return float(self.N_C)

    def degree(self) -> np.ndarray:
        """Conductance-weighted degree C_a (n_a - 1) + C_b (n_b - 1) of each bridge, float64 (n,)."""
        if self.conductance.size == 1:
            return np.full(self.n_bridges, 2.0 * (self.BRIDGES_PER_BEAD - 1) * self.conductance[0])
        return self.explicit().degree()

    def spectral_weight(self) -> np.ndarray:
        """w_i = C_a n_a + C_b n_b (12 C), see :meth:`BridgeNetwork.spectral_weight`."""
        if self.conductance.size == 1:
            return np.full(self.n_bridges, 2.0 * self.BRIDGES_PER_BEAD * self.conductance[0])
        return self.explicit().spectral_weight()

    def bond_list(self):
        """Explicit bonds (tests only), see :meth:`BridgeNetwork.bond_list`."""
        return self.explicit().bond_list()

    def nbytes(self) -> int:
        """Memory held by the network arrays, bytes (the explicit incidence only once built)."""
        own = self.S.nbytes + self.xi.nbytes + self.conductance.nbytes
        return own + (0 if self._explicit is None else self._explicit.nbytes())


def cubic_lattice(L: int, *, conductance=1.0) -> CubicLattice:
    """Periodic simple cubic lattice of touching unit beads, L per side (set-up B).

    L^3 beads of radius 1 [R0] at integer multiples of 2; 3 L^3 bridges (one per
    lattice bond, S = 0, xi = 1); every bead carries 6 bridges, so every bridge
    has N_c = 10 neighbour bridges. Bridge 3 c + k joins bead c to its +x/+y/+z
    (k = 0/1/2) neighbour. L >= 3 (for L = 2 the two bonds between a pair of
    beads would share both beads). The incidence is implicit (:class:`CubicLattice`).
    """
    return CubicLattice(L, conductance=conductance)
