"""SPH particles that fail (IEROD): deactivation with the eroded energies counted.

The 1D plastic impact of ``test_sph_solids`` with a failure strain FS: the particles by the
wall pass FS. IEROD 2 takes each of them out of every sum in the step its plastic strain
crosses FS and books its kinetic and internal energy as eroded (the energy balance, counting
them, closes as well as without failure); IEROD 1 keeps them without deviator or tension.
"""

from __future__ import annotations

import math

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.coupling.walls import RigidWall
from fenics_sph.materials.strength import Material, PlasticKinematic
from fenics_sph.simulation import Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.options import ArtificialViscosity
from fenics_sph.sph.part import SPHPart

E, NU, RHO, SIGY = 1.0, 0.3, 1.0, 1.0e-3
FS = 0.004


def _impact(erosion):
    k = E / (3 * (1 - 2 * NU))
    g = E / (2 * (1 + NU))
    c = math.sqrt((k + 4.0 / 3.0 * g) / RHO)
    v_hel = (1 - NU) / (1 - 2 * NU) * SIGY / (RHO * c)
    v0 = 6.0 * v_hel
    dx = 1.0 / 200
    ps = box([0.0], [1.0], dx=dx, density=RHO, velocity=[-v0])
    mat = Material(PlasticKinematic(RHO, e=E, pr=NU, sigy=SIGY, etan=0.01 * E, beta=1.0, fs=FS))
    part = SPHPart(ps, mat, formulation=Formulation.AVERAGED, viscosity=ArtificialViscosity(),
                   erosion=erosion)  # fmt: skip
    sim = Simulation([part], comm=MPI.COMM_SELF, progress=False,
                     walls=[RigidWall((0.5 * dx,), (1.0,))])  # fmt: skip
    summary = sim.run(1.5 / c)
    return part, summary


def test_ierod2_deactivates_at_the_failure_strain():
    part, summary = _impact(2)
    act = part.active
    eps = part.hist[:, 0]
    assert (~act).any(), "no particle failed"
    assert np.all(eps[~act] >= FS) and np.all(eps[act] < FS)
    en = summary.energies
    assert en["eroded_kinetic"] + en["eroded_internal"] > 0.0
    assert part.n_failed == int((~act).sum())
    ratio = np.asarray(summary.history["energy_ratio"])
    assert np.max(np.abs(ratio - 1.0)) < 0.02


def test_ierod1_keeps_failed_particles_without_deviator_or_tension():
    part, summary = _impact(1)
    eps = part.hist[:, 0]
    failed = eps >= FS
    assert failed.any()
    assert part.active.all()
    n = part.n_owned
    assert np.all(part.ps.s[:n][failed] == 0.0) and np.all(part.ps.p[:n][failed] >= 0.0)
    assert summary.energies["eroded_kinetic"] == 0.0
    ratio = np.asarray(summary.history["energy_ratio"])
    assert np.max(np.abs(ratio - 1.0)) < 0.02


def test_bad_ierod():
    ps = box([0.0], [1.0], dx=0.1, density=RHO)
    with pytest.raises(ValueError, match="IEROD"):
        SPHPart(ps, Material(PlasticKinematic(RHO, e=E, pr=NU, sigy=SIGY)), erosion=3)
