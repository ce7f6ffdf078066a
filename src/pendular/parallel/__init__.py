"""pendular.parallel: the same runs on many MPI ranks (issue 14).

- :mod:`~pendular.parallel.decompose`: which bridges a rank owns (contiguous ranges of the
  serial reduction chunks), its ghost bridges and beads, the halo lists; recursive coordinate
  bisection of bead packings (:func:`~pendular.parallel.decompose.rcb_partition`).
- :mod:`~pendular.parallel.reduce`: reductions over the serial kernels' fixed chunks, so that a
  run on any number of ranks sums in the serial order (bit for bit).
- :mod:`~pendular.parallel.backend`: :class:`~pendular.parallel.backend.MPIBackend`, a
  :class:`pendular.backends.protocol.Backend` over the rank's local arrays (halo exchange of
  ghost pressures inside ``bead_sums``; global ``total``, ``rkc_error_sq``, ``stiffness``).
- :mod:`~pendular.parallel.run`: a set-up B lattice or a packing integrated on all ranks and
  compared with the serial run (``python -m pendular.parallel.run``).
- :mod:`~pendular.parallel.launch`: whether the process runs under an MPI launcher (environment
  first, mpi4py only then) and :class:`~pendular.parallel.launch.Ranks`, the engine's hook that
  ``pendular run`` sets under ``mpiexec -n N``.

Importing this package imports neither mpi4py nor numba; both are imported where used.
"""

__all__ = ["decompose", "reduce", "backend", "run", "launch"]
