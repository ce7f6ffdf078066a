"""pendular.bridge: capillary bridges between spheres (exact solver, scaling, tables).

Submodules are imported on demand (``from pendular.bridge import solver``) so that
importing the package compiles nothing.
"""

from __future__ import annotations


from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from pendular.bridge.tables import BridgeTable, TableSpec

__all__ = ["load_table"]


def load_table(preset: "str | TableSpec" = "default", *, progress: bool = True) -> "BridgeTable":
    """The bridge table of a preset ("default": P within 1e-4 of the exact solver, "fine": 1e-6) or spec.

    Loaded from the on-disk cache (about 10 ms), or built from the exact solver and
    cached on first use (about 15 s for "default", 2 min for "fine", on 2 cores;
    ``progress`` shows a bar meanwhile). The cache lives in ``$PENDULAR_CACHE_DIR`` or
    the user cache directory. Tables are plain arrays (a NamedTuple) passed explicitly
    to the kernels; nothing is global.
    """
    from pendular.bridge.tables import get_table

    return get_table(preset, progress=progress)
