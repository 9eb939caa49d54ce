"""Test configuration.

- Serial-only tests are skipped when run on more than one rank.
- Every test runs with the current folder in pytest's temporary tree (one folder, the same on
  every rank), so nothing a test or the library writes relative to the current folder (a
  ``Simulation`` without ``Output`` that goes unstable writes ``fenics_sph_out/``) lands in the
  clone.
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

import pytest
from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

sys.path.insert(0, str(Path(__file__).parent))

_HYPOTHESIS_HOME = tempfile.mkdtemp(prefix="fenics_sph_hypothesis_")
atexit.register(shutil.rmtree, _HYPOTHESIS_HOME, ignore_errors=True)
set_hypothesis_home_dir(_HYPOTHESIS_HOME)
settings.register_profile("fenics_sph", database=None)
settings.load_profile("fenics_sph")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if MPI.COMM_WORLD.size == 1:
        return
    skip = pytest.mark.skip(reason="serial-only test (run without mpiexec)")
    for item in items:
        if "serial" in item.keywords:
            item.add_marker(skip)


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
