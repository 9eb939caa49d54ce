"""Serial and parallel variants of the prange kernels: which one runs, same results, cached."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from fenics_sph._numba_cache import PARALLEL_MIN_ENV, parallel_min, set_parallel_min
from fenics_sph.sph._neighbour_kernels import max_motion

pytestmark = pytest.mark.serial


@pytest.fixture
def restore_threshold():
    yield
    set_parallel_min(None)


def _motion_case(n: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(3)
    x_ref = rng.random((n, 3))
    x = x_ref + 1e-3 * rng.standard_normal((n, 3))
    h_ref = np.full(n, 0.1)
    h = h_ref + 1e-4 * rng.random(n)
    return x, x_ref, h, h_ref


def test_the_work_size_picks_the_variant(restore_threshold):
    assert parallel_min() is None  # unset: each kernel's own threshold
    n = max_motion.min_size
    assert max_motion.variant(n - 1) is max_motion.serial
    assert max_motion.variant(n) is max_motion.parallel
    set_parallel_min(1000)
    assert parallel_min() == 1000
    assert max_motion.variant(999) is max_motion.serial
    assert max_motion.variant(1000) is max_motion.parallel
    set_parallel_min(0)
    assert max_motion.variant(0) is max_motion.parallel


def test_both_variants_give_the_brute_force_maxima(restore_threshold, all_threads):
    x, x_ref, h, h_ref = _motion_case(4000)
    d_exact = np.sqrt(((x - x_ref) ** 2).sum(axis=1)).max()
    dh_exact = (h - h_ref).max()
    set_parallel_min(10**9)
    serial = max_motion(x, x_ref, h, h_ref)
    set_parallel_min(0)
    parallel = max_motion(x, x_ref, h, h_ref)
    for d, dh in (serial, parallel):  # a maximum does not depend on the order of reduction
        assert d == d_exact
        assert dh == dh_exact
    assert max_motion.serial.signatures and max_motion.parallel.signatures


@pytest.mark.parametrize("raw", ["many", "-3", "1e4"])
def test_a_bad_threshold_names_the_variable(monkeypatch, raw):
    monkeypatch.setenv(PARALLEL_MIN_ENV, raw)
    with pytest.raises(ValueError, match=PARALLEL_MIN_ENV):
        set_parallel_min(None)
    monkeypatch.delenv(PARALLEL_MIN_ENV)
    set_parallel_min(None)


PROBE = """
import numpy as np
from fenics_sph.sph._neighbour_kernels import max_motion
x = np.zeros((5, 3)); h = np.ones(5)
max_motion(x, x, h, h)
st = max_motion.serial.stats
print(sum(st.cache_hits.values()), sum(st.cache_misses.values()), max_motion._parallel is None)
"""


def test_the_serial_variant_loads_from_the_cache_in_a_new_process(tmp_path):
    """The serial copy has its own qualname, so its cache entry is found again and not mixed up
    with the parallel one's (Numba's cache key holds no ``parallel`` flag)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), NUMBA_NUM_THREADS="1")
    env.pop(PARALLEL_MIN_ENV, None)

    def run() -> list[str]:
        out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                             text=True, check=True)  # fmt: skip
        return out.stdout.split()

    assert run() == ["0", "1", "True"]  # compiled, only the serial variant
    assert run() == ["1", "0", "True"]  # loaded from the cache


@pytest.mark.parametrize("element", ["SELECTIVE_REDUCED", "FULL"])
def test_fully_integrated_bricks_count_their_work_in_cells_and_nodes(element, monkeypatch):
    """ELFORM 2 / -2: the kernel's variant follows the part's cells and nodes, as for ELFORM 1.

    Their point arrays have 8 rows a hexahedron; measured by them, a part of 512 cells ran,
    and on its first run compiled, the parallel variant (20 s of compile on a loaded host, and
    no faster on the one thread a part below ``FE_PARALLEL_MIN`` cells gets).
    """
    from mpi4py import MPI

    import dolfinx
    from fem_helpers import distort

    from fenics_sph.fem import SolidPart, _kernels
    from fenics_sph.fem.solid import ElementFormulation
    from fenics_sph.materials import Elastic

    msh = dolfinx.mesh.create_box(MPI.COMM_SELF, [[0, 0, 0], [1, 1, 1]], [8, 8, 8],
                                  dolfinx.mesh.CellType.hexahedron)  # fmt: skip
    distort(msh, 0.05)
    part = SolidPart(msh, Elastic(7800.0, e=2.0e11, pr=0.3), element=ElementFormulation[element])
    kernel = _kernels.hex8_step
    nodes, cells = part.x.shape[0], part._kcells.shape[0]
    points = part.point_stress[0].shape[0]
    assert max(nodes, cells) < _kernels.FE_PARALLEL_MIN <= points  # the case of the bug
    sizes: list[int] = []
    variant = kernel.variant
    monkeypatch.setattr(kernel, "variant", lambda n: sizes.append(n) or variant(n))
    part.v[:] = np.random.default_rng(5).standard_normal(part.v.shape)
    part.compute_forces(1.0e-7, 1.0e-7)
    assert sizes == [max(nodes, cells)]
    assert variant(sizes[0]) is kernel.serial
    assert np.isfinite(part.f).all() and np.abs(part.f).max() > 0.0
