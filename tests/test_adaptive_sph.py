"""Failed bricks become SPH particles (*DEFINE_ADAPTIVE_SOLID_TO_SPH, ICPL 0).

The self-stretched bar of ``test_fem_erosion``, translating at U: every cell that fails turns
into NQ^3 particles (under ``mpiexec -n 2`` of a distributed SPH part: the cells' ranks gather
the new states and each rank fills the rows it owns). Through every conversion the total mass
and linear momentum of nodes and active particles are unchanged to 1e-10 (the particles take
the mass the nodes give up, with the element's velocity field at their Gauss points); the
particles carry the cell's pressure, energy and history, and the energy balance (the
interpolation's lost kinetic energy booked as eroded) closes within 1 %.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from fem_helpers import box

from fenics_sph.coupling.adaptive import AdaptiveSolidToSPH
from fenics_sph.fem import SolidPart
from fenics_sph.materials import JohnsonCook, Material
from fenics_sph.simulation import Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.part import SPHPart

RHO0, G, A, B = 7850.0, 80.0e9, 400.0e6, 300.0e6
L, W, NX = 0.1, 0.005, 20
V0, U = 200.0, 30.0


COMM = MPI.COMM_WORLD


def _model(nq):
    comm = COMM
    msh = box(comm, (NX, 2, 2), (L, W, W), ghosts=False)
    mat = Material(JohnsonCook(RHO0, g=G, a=A, b=B, n=0.5, pr=0.3, d1=0.04))
    solid = SolidPart(msh, mat)
    solid.set_velocity(lambda x: np.stack([V0 * (2.0 * x[0] / L - 1.0) + U, 0 * x[0], 0 * x[0]]))
    conv = AdaptiveSolidToSPH(solid, nq=nq, pid=2)
    sph = SPHPart(conv.particles, {2: mat}, formulation=Formulation.AVERAGED, comm=comm)
    conv.bind(sph)
    return solid, sph, conv


def _totals(solid, sph):
    """Mass and momentum of the owned nodes and owned active particles, over the ranks."""
    no = solid.n_owned
    act = sph.active
    n = sph.n_owned
    m = float(solid.m[:no].sum()) + float(sph.m[:n][act].sum())
    mom = solid.m[:no] @ solid.v[:no] + sph.m[:n][act] @ sph.v[:n][act]
    return COMM.allreduce(m), COMM.allreduce(mom)


@pytest.mark.parametrize("nq", [1, 2])
def test_conversion_conserves_mass_and_momentum(nq):
    solid, sph, conv = _model(nq)
    checks = []
    converted: list[int] = []
    inner = conv.convert

    def convert(cells):
        before = _totals(solid, sph)
        p_cells = solid.point_stress[1][cells * solid.n_points].copy()
        e_cells = solid._e[cells * solid.n_points].copy()
        inner(cells)
        after = _totals(solid, sph)
        gids = (solid._cell_offset + cells) * nq**3
        own = sph.ps.gid[: sph.n_owned]
        hit = np.isin(gids, own)
        rows = [int(np.flatnonzero(own == g)[0]) for g in gids[hit]]
        converted.extend(int(c) for c in cells)
        checks.append((before, after, p_cells[hit], e_cells[hit], sph.ps.p[rows].copy(),
                       sph.ps.e[rows].copy()))  # fmt: skip

    solid.on_erode = convert
    sim = Simulation([solid, sph], comm=COMM, progress=False)
    m0, p0 = _totals(solid, sph)
    summary = sim.run(30.0e-6)
    assert conv.n_converted > 0 and checks
    scale = m0 * (V0 + U)
    worst = [0.0, 0.0]
    for (mb, pb), (ma, pa), p_cells, e_cells, p_part, e_part in checks:
        worst[0] = max(worst[0], abs(ma - mb) / m0)
        worst[1] = max(worst[1], float(np.max(np.abs(pa - pb))) / scale)
        # the first particle of each cell took the cell's pressure and specific energy
        np.testing.assert_array_equal(p_part, p_cells)
        np.testing.assert_array_equal(e_part, e_cells)
    print(
        f"conversions {len(checks)}, cells {conv.n_converted}, worst mass {worst[0]:.2e}, "
        f"momentum {worst[1]:.2e}"
    )
    assert worst[0] <= 1e-10 and worst[1] <= 1e-10
    # the particles of a converted cell have its mass and its history (the damage)
    k = nq**3
    done = COMM.allgather([solid._cell_offset + c for c in converted])
    first = min(g for lst in done for g in lst)
    rows = np.flatnonzero(np.isin(sph.ps.gid[: sph.n_owned], first * k + np.arange(k)))
    assert COMM.allreduce(int(rows.size)) == k
    assert sph.active[rows].all()
    assert np.all(sph.hist[rows, 3] >= 1.0)  # the cell's Johnson-Cook damage came along
    vol0 = (L / NX) * (W / 2) ** 2
    assert COMM.allreduce(float(sph.m[rows].sum())) == pytest.approx(RHO0 * vol0, rel=1e-12)
    # over the run, momentum and mass stay (free bodies, equal and opposite forces)
    m1, p1 = _totals(solid, sph)
    assert abs(m1 - m0) <= 1e-10 * m0
    assert np.max(np.abs(p1 - p0)) <= 1e-8 * scale
    assert abs(summary.energies["energy_ratio"] - 1.0) < 0.01
