"""fenics_sph: Smoothed Particle Hydrodynamics for the FEniCSx finite element framework.

SPH particle parts (a Numba back-end), DOLFINx brick and shell parts with explicit, mass-lumped
dynamics, and the contact layer that couples them, after J. L. Lacome, *Smoothed Particle
Hydrodynamics: a new feature in LS-DYNA*.

Units are the user's: every input must be in one consistent system (as in LS-DYNA).
"""

from __future__ import annotations

import importlib.util as _ilu
import os as _os

# Numba's OpenMP threads sleep after a parallel region; waking them costs 50-160 us on a VM, and
# an SPH step runs a dozen regions with short Python gaps between them. With no wait policy given
# libgomp spun too briefly here: a 2D dam break of 20k particles on 2 threads took 8.5-10 ms a
# step, against 6.6-6.9 ms with a spin of 10^5 (about 1 ms, libgomp's own estimate) and 6.8 ms
# with OMP_WAIT_POLICY=active. Unlike active, whose endless spin starves other work on a busy
# host (the shipped deck beside two busy processes: 6.9-7.5 s, against 4.7-5.6 s bounded and
# 5.1-5.3 s passive), the bounded spin ends soon after a run stops stepping. The user's
# OMP_WAIT_POLICY or GOMP_SPINCOUNT wins; libgomp reads them when Numba first starts its threads.
if "OMP_WAIT_POLICY" not in _os.environ and "GOMP_SPINCOUNT" not in _os.environ:
    _os.environ["GOMP_SPINCOUNT"] = "100000"

# The dolfinx-solver-real wheel ships its MPI library beside `dolfinx_solver`; importing it (or
# mpi4py) first makes `libmpi.so.12` loadable before anything imports dolfinx.
if _ilu.find_spec("dolfinx_solver") is not None:
    import dolfinx_solver  # noqa: F401
else:  # conda/Docker DOLFINx: mpi4py is enough to load MPI first.
    from mpi4py import MPI  # noqa: F401

__version__ = "0.1.0"

__all__ = ["__version__"]
