"""Test configuration.

- Serial-only tests are skipped when run on more than one rank.
- Every test runs with the current folder in pytest's temporary tree (one folder, the same on
  every rank), so nothing a test or the library writes relative to the current folder (a
  ``Simulation`` without ``Output`` that goes unstable writes ``fenics_sph_out/``) lands in the
  clone.
- Hypothesis keeps no example database (it would write ``.hypothesis/`` into the clone).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

from mpi4py import MPI

import pytest
from hypothesis import settings

sys.path.insert(0, str(Path(__file__).parent))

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
