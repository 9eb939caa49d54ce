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


def _check_points(h, off, failed, bound=1.1):
    """GISSMO's closed forms on the sound points of the flat curve, D = 1 on the failed (at a
    plastic strain of at most ``bound`` eps_f)."""
    eps, dam = h[~failed, 0], h[~failed, off]
    np.testing.assert_allclose(dam, (eps / EPS_F_STEEL) ** 2, rtol=1e-12, atol=1e-15)
    past = eps > ECRIT_STEEL
    assert (h[~failed][past, off + INSTABILITY_COLUMN] == 1.0).all()
    np.testing.assert_allclose(h[~failed][past, off + DCRIT_COLUMN], 0.25, rtol=1e-12)
    assert (h[failed, off] == 1.0).all()
    seen = h[failed, off + 1]  # the plastic strain of the failing pass
    assert seen.min() >= EPS_F_STEEL and seen.max() < bound * EPS_F_STEEL


EPS_F_STEEL, ECRIT_STEEL = 0.02, 0.01
STEEL_FAIL = Failure(gissmo_strain=((-1.0, EPS_F_STEEL), (1.0, EPS_F_STEEL)), dmgexp=2.0,
                     ecrit=ECRIT_STEEL)  # fmt: skip


def test_total_lagrangian_bar_fails_at_the_gissmo_strain():
    """test_total_lagrangian_failure's stretched MAT 3 bar with GISSMO instead of FS."""
    from fenics_sph.sph.total_lagrangian import TotalLagrangianSPHPart

    rho, length, w, v0 = 7850.0, 0.04, 0.004, 60.0
    ps = box((0.0, 0.0, 0.0), (length, w, w), dx=1.0e-3, density=rho)
    ps.v[:, 0] = v0 * (2.0 * ps.x[:, 0] / length - 1.0)
    mat = Material(PlasticKinematic(rho, e=200e9, pr=0.3, sigy=400e6, etan=1e9, beta=1.0),
                   failure=STEEL_FAIL)  # fmt: skip
    part = TotalLagrangianSPHPart(ps, mat)
    summary = Simulation([part], comm=MPI.COMM_SELF, progress=False).run(25.0e-6)
    n, off = part.n_owned, part._foff
    failed = part.hist[:n, off + 2] != 0.0
    assert 0 < failed.sum() < n
    _check_points(part.hist[:n], off, failed)
    assert abs(summary.energies["energy_ratio"] - 1.0) < 0.01


def test_shell_strip_fails_at_the_gissmo_strain():
    """test_shell_erosion's self-stretched strip (3 points through the thickness) with GISSMO:
    the plane-stress update runs inside the fading. A step's plastic increment reaches 3.5e-3
    in this strip (as much with MAT 3's FS instead), so the failing step is checked by its
    start: each point fails in the step that takes its plastic strain past eps_f."""
    from fenics_sph.fem.shell import ShellPart, shell_rectangle

    length, v0 = 0.1, 200.0
    msh = shell_rectangle(MPI.COMM_SELF, (0.0, 0.0), (length, 0.01), (20, 2))
    mat = Material(PlasticKinematic(7850.0, e=2.0e11, pr=0.3, sigy=4.0e8), failure=STEEL_FAIL)
    part = ShellPart(msh, mat, thickness=0.002, nip=3)
    part.set_velocity(lambda x: np.stack([v0 * (2.0 * x[0] / length - 1.0), 0 * x[0], 0 * x[0]]))
    off = part._foff
    before = np.full(part.history.shape[0], np.nan)
    prev = {"eps": part.history[:, 0].copy(), "failed": np.zeros(before.size, bool)}

    def probe(sim):
        failed = part.history[:, off + 2] != 0.0
        before[failed & ~prev["failed"]] = prev["eps"][failed & ~prev["failed"]]
        prev["eps"], prev["failed"] = part.history[:, 0].copy(), failed

    sim = Simulation([part], comm=MPI.COMM_SELF, progress=False)
    sim.add_callback(probe)
    summary = sim.run(40.0e-6)
    h = part.history
    failed = h[:, off + 2] != 0.0
    assert failed.any() and 0 < part.n_eroded < part.n_cells
    _check_points(h, off, failed, bound=1.2)
    assert (before[failed] < EPS_F_STEEL).all()
    assert abs(summary.energies["energy_ratio"] - 1.0) < 0.01
