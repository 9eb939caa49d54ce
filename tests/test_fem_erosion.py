"""Brick erosion: a bar stretched by its own inertia fails where the damage law says.

A free steel bar of one-point hexahedra starts with the velocity field ``v_x = v0 (2 x / L - 1)``
(uniform stretching, no boundary condition, no external work). Every cell fails, each at the
plastic strain the Johnson-Cook law gives for its path (the cells next to the ends, where the
perfectly plastic bar necks, first); deleted cells leave the force pass and their internal
energy goes to ``eroded_internal``, and the energy balance of the driver, counting it, stays
within 1 % after the bar has broken into free pieces.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from fem_helpers import box

from fenics_sph.fem import SolidPart
from fenics_sph.materials import JohnsonCook, Material
from fenics_sph.simulation import Simulation

RHO0, G, A, B = 7850.0, 80.0e9, 400.0e6, 300.0e6
L, W, NX = 0.1, 0.005, 20
V0 = 200.0


def _bar(comm, **jc):
    msh = box(comm, (NX, 2, 2), (L, W, W), ghosts=False)
    mat = Material(JohnsonCook(RHO0, g=G, a=A, b=B, n=0.5, pr=0.3, **jc))
    part = SolidPart(msh, mat)
    part.set_velocity(lambda x: np.stack([V0 * (2.0 * x[0] / L - 1.0), 0 * x[0], 0 * x[0]]))
    return part


def _run(part, t_end, comm):
    """Run; for every cell the plastic strain before and after the step that eroded it."""
    before = np.full(part.n_cells, np.nan)
    after = np.full(part.n_cells, np.nan)
    prev = {"eps": part.history[:, 0].copy(), "eroded": part.eroded.copy()}

    def probe(sim):
        new = part.eroded & ~prev["eroded"]
        before[new] = prev["eps"][new]
        after[new] = part.history[new, 0]
        prev["eps"] = part.history[:, 0].copy()
        prev["eroded"] = part.eroded.copy()

    sim = Simulation([part], comm=comm, progress=False)
    sim.add_callback(probe)
    summary = sim.run(t_end)
    return summary, before, after


def test_bar_fails_at_the_failure_strain():
    comm = MPI.COMM_SELF
    eps_f = 0.04  # D2 = 0: the failure strain of any path
    part = _bar(comm, d1=eps_f)
    summary, before, after = _run(part, 40.0e-6, comm)
    # a cell failed exactly when, and in the step, its plastic strain crossed eps_f (D2 = 0:
    # D = eps_p / eps_f), and the others are below it
    gone = part.eroded
    assert 0 < part.n_eroded < part.n_cells
    assert np.all(before[gone] < eps_f) and np.all(after[gone] >= eps_f)
    eps = part.history[:, 0]
    assert np.all(eps[~gone] < eps_f)
    # D = eps_p / eps_f, held at 1 (MAT 15's critical damage) in the step a cell fails
    np.testing.assert_allclose(part.history[:, 3], np.minimum(eps / eps_f, 1.0), rtol=1e-12)
    assert np.all(part.history[gone, 3] == 1.0)
    # the eroded cells carry no stress; the energy balance closes with the eroded energy
    s, p = part.point_stress
    assert np.all(s[gone] == 0.0) and np.all(p[gone] == 0.0)
    en = summary.energies
    assert en["eroded_internal"] > 0.05 * summary.history["kinetic"][0]
    assert abs(en["energy_ratio"] - 1.0) < 0.01
    assert float(np.sum(part.m)) == pytest.approx(RHO0 * L * W * W, rel=1e-12)
    assert (
        np.abs(summary.history["total"][-1] - summary.history["total"][0])
        < 0.01 * (summary.history["total"][0])
    )


def test_bar_johnson_cook_tension_triaxiality():
    """With D2 != 0 the damage follows the tension branch eps_f(sigma* = 1/3) (within 5 %)."""
    comm = MPI.COMM_SELF
    d1, d2, d3 = 0.01, 0.1, -1.5
    part = _bar(comm, d1=d1, d2=d2, d3=d3)
    summary, before, after = _run(part, 40.0e-6, comm)
    assert part.n_eroded > 0
    eps_f = d1 + d2 * np.exp(d3 / 3.0)
    done = np.isfinite(after)
    assert np.all(before[done] < 1.05 * eps_f) and np.all(after[done] > 0.95 * eps_f)
    assert abs(summary.energies["energy_ratio"] - 1.0) < 0.01


def test_no_erosion_without_damage():
    comm = MPI.COMM_SELF
    part = _bar(comm)
    assert part.failure is None
    summary, _, after = _run(part, 20.0e-6, comm)
    assert not np.isfinite(after).any()
    assert summary.energies["eroded_internal"] == 0.0


def test_erod_keeps_cells():
    comm = MPI.COMM_SELF
    part = _bar(comm, d1=0.05, erode=False)
    _run(part, 15.0e-6, comm)
    assert part.n_eroded == 0
    status = part.history[:, 5]  # eps_p, temperature, failed | damage, eps_p seen, status
    assert (status == 1.0).any()  # failed, kept, carrying no deviator
    s, _ = part.point_stress
    assert np.all(s[status == 1.0] == 0.0)
