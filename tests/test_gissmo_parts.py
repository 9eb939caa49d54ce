"""GISSMO on an SPH part: the 1D plastic impact of ``test_sph_erosion`` with GISSMO damage.

A flat failure-strain curve (0.004 at every triaxiality) with DMGEXP 2 and ECRIT 0.002: the
particles by the wall are deactivated (IEROD 2) in the step their plastic strain passes 0.004,
every other particle keeps ``D = (eps_p / 0.004)^2`` to round-off and ``D_crit = 0.25`` past
ECRIT; the stress of the faded particles is below the undamaged flow stress, and the energy
balance, counting the eroded energies, closes to 2 %.
"""

from __future__ import annotations

import math

from mpi4py import MPI

import numpy as np

from fenics_sph.coupling.walls import RigidWall
from fenics_sph.materials.failure import DCRIT_COLUMN, INSTABILITY_COLUMN, Failure
from fenics_sph.materials.strength import Material, PlasticKinematic
from fenics_sph.simulation import Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.options import ArtificialViscosity
from fenics_sph.sph.part import SPHPart

E, NU, RHO, SIGY = 1.0, 0.3, 1.0, 1.0e-3
EPS_F, ECRIT = 0.004, 0.002


def test_sph_impact_fails_at_the_gissmo_strain():
    k = E / (3 * (1 - 2 * NU))
    g = E / (2 * (1 + NU))
    c = math.sqrt((k + 4.0 / 3.0 * g) / RHO)
    v_hel = (1 - NU) / (1 - 2 * NU) * SIGY / (RHO * c)
    dx = 1.0 / 200
    ps = box([0.0], [1.0], dx=dx, density=RHO, velocity=[-6.0 * v_hel])
    fail = Failure(gissmo_strain=((-1.0, EPS_F), (1.0, EPS_F)), dmgexp=2.0, ecrit=ECRIT)
    mat = Material(PlasticKinematic(RHO, e=E, pr=NU, sigy=SIGY), failure=fail)
    part = SPHPart(ps, mat, formulation=Formulation.AVERAGED, viscosity=ArtificialViscosity(),
                   erosion=2)  # fmt: skip
    sim = Simulation([part], comm=MPI.COMM_SELF, progress=False,
                     walls=[RigidWall((0.5 * dx,), (1.0,))])  # fmt: skip
    summary = sim.run(1.5 / c)
    n, off = part.n_owned, part._foff
    act = part.active[:n]
    h = part.hist[:n]
    assert (~act).any(), "no particle failed"
    seen = h[~act, off + 1]  # the plastic strain of the pass that failed them
    assert seen.min() >= EPS_F and seen.max() < 1.5 * EPS_F
    assert (h[~act, off] == 1.0).all()
    eps, dam = h[act, 0], h[act, off]
    np.testing.assert_allclose(dam, (eps / EPS_F) ** 2, rtol=1e-12, atol=1e-15)
    past = eps > ECRIT
    assert past.any()
    assert (h[act][past, off + INSTABILITY_COLUMN] == 1.0).all()
    np.testing.assert_allclose(h[act][past, off + DCRIT_COLUMN], 0.25, rtol=1e-12)
    # the faded particles carry less than the (perfectly plastic) flow stress
    q = np.sqrt(1.5 * np.einsum("nij,nij->n", part.ps.s[:n], part.ps.s[:n]))
    fade = 1.0 - (((eps[past] / EPS_F) ** 2 - 0.25) / 0.75)
    assert (q[act][past] <= SIGY * fade * (1.0 + 1e-9) + 1e-12).all()
    ratio = np.asarray(summary.history["energy_ratio"])
    assert np.max(np.abs(ratio - 1.0)) < 0.02
