"""pendular.network: bridge-bead incidence and its builders (cubic lattice, packings)."""

from pendular.network.core import BridgeNetwork, CubicLattice, cubic_lattice, from_packing, make_network

__all__ = ["BridgeNetwork", "CubicLattice", "cubic_lattice", "from_packing", "make_network"]
