"""Test configuration.

- The modules of the longest tests are collected first (see ``LONG_MODULES``).
- Serial-only tests are skipped when run on more than one rank.
- Tests marked ``comm_free`` (modules that create no communicator, part or mesh: kernels,
  material points, the keyword reader) run once under ``mpiexec``, on one rank each in turn,
  instead of the same computation on every rank (see ``_share_comm_free``).
- Every test runs with the current folder in pytest's temporary tree (one folder, the same on
  every rank), so nothing a test or the library writes relative to the current folder (a
  ``Simulation`` without ``Output`` that goes unstable writes ``fenics_sph_out/``) lands in the
  clone.
- Under pytest-xdist each worker runs its kernels on one Numba thread (see ``XDIST``); a test
  of the threaded paths asks for all of them with the ``all_threads`` fixture.
- Hypothesis keeps no example database, and its other storage (the ``constants`` cache it
  writes even without a database) goes to a temporary folder removed at exit, not to
  ``.hypothesis/`` in the clone.
"""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from mpi4py import MPI

import numba
import pytest
from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

sys.path.insert(0, str(Path(__file__).parent))

_HYPOTHESIS_HOME = tempfile.mkdtemp(prefix="fenics_sph_hypothesis_")
atexit.register(shutil.rmtree, _HYPOTHESIS_HOME, ignore_errors=True)
set_hypothesis_home_dir(_HYPOTHESIS_HOME)
settings.register_profile("fenics_sph", database=None)
settings.load_profile("fenics_sph")


#: Under pytest-xdist (``make test``: one worker per core) every worker runs the kernels on one
#: Numba thread, as the ranks under ``mpiexec`` do. The workers already fill the cores; a
#: worker's parallel region whose second thread waits behind the other worker's process ran
#: 5x the one-thread time (the bird deck's shell step on a loaded host: 36-65 ms a call
#: against 7.5 ms). The subprocesses the tests start are given one thread by the tests.
XDIST = "PYTEST_XDIST_WORKER" in os.environ
if XDIST:
    numba.set_num_threads(1)


@pytest.fixture
def all_threads() -> Iterator[int]:
    """Run the test on every thread Numba has (``NUMBA_NUM_THREADS``), then restore."""
    before = numba.get_num_threads()
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    try:
        yield numba.config.NUMBA_NUM_THREADS
    finally:
        numba.set_num_threads(before)


#: Modules holding the suite's longest tests (deck runs of 1000 steps, demos and restarts in
#: subprocesses, runs on 1, 2 and 3 ranks; 20-60 s each on a quiet 2-core host), run first:
#: pytest-xdist hands tests out in collection order, so a long test collected last keeps one
#: worker busy while the other idles. Whole modules move, so module fixtures are built once.
#: Only the order changes; a module missing here runs where it is collected.
LONG_MODULES = (
    "test_deck_bird.py", "test_demos.py", "test_restart.py", "test_sph_mpi.py",
    "test_sph_reorder.py", "test_sph_fluids.py", "test_shells.py", "test_fem_kernels.py",
    "test_sph_dynamics.py", "test_adaptive_sph.py", "test_deck_run.py", "test_fem_dynamics.py",
)  # fmt: skip


def _long_first(item: pytest.Item) -> int:
    name = item.path.name
    return LONG_MODULES.index(name) if name in LONG_MODULES else len(LONG_MODULES)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    items.sort(key=_long_first)  # stable: the collection order within each group
    if MPI.COMM_WORLD.size == 1:
        return
    skip = pytest.mark.skip(reason="serial-only test (run without mpiexec)")
    for item in items:
        if "serial" in item.keywords:
            item.add_marker(skip)
    _share_comm_free(items, MPI.COMM_WORLD)


def _share_comm_free(items: list[pytest.Item], comm: MPI.Comm) -> None:
    """Under mpiexec, give the k-th ``comm_free`` test to rank k mod size; the others skip it.

    Such a test computes the same on every rank: run on all of them, the MPI pass paid its
    time once per rank (the keyword fuzzing alone 12 s a rank). The collection order is the
    same on every rank, so each test runs exactly once. A test marked so by mistake that calls
    a collective hangs on its rank until the pass's timeout: the mark is checked by the run.
    """
    shared = [it for it in items if "comm_free" in it.keywords and "serial" not in it.keywords]
    for k, item in enumerate(shared):
        owner = k % comm.size
        if owner != comm.rank:
            item.add_marker(pytest.mark.skip(reason=f"comm-free test: rank {owner} runs it"))


@pytest.fixture(autouse=True, scope="session")
def _scratch_cwd(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    comm = MPI.COMM_WORLD
    folder = str(tmp_path_factory.mktemp("cwd")) if comm.rank == 0 else None
    folder = comm.bcast(folder, root=0)
    old = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(old)
