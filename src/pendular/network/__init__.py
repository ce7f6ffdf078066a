"""pendular.network: bridge-bead incidence and its builders (cubic lattice, packings).

``core`` (BridgeNetwork, make_network), ``lattice`` (CubicLattice, cubic_lattice),
``packing`` (from_packing, network_from_packing). The old path
``pendular.network.core`` still gives every name.
"""

from pendular.network.core import BridgeNetwork, make_network
from pendular.network.lattice import CubicLattice, cubic_lattice
from pendular.network.packing import from_packing, network_from_packing

__all__ = ["BridgeNetwork", "CubicLattice", "cubic_lattice", "from_packing", "make_network",
           "network_from_packing"]
