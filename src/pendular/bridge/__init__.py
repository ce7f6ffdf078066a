"""pendular.bridge: capillary bridges between spheres (exact solver, scaling, tables).

Submodules are imported on demand (``from pendular.bridge import solver``) so that
importing the package compiles nothing.
"""
