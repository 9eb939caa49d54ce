"""SPH particles against both faces of a shell plate: momentum to round-off, no pass-through."""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.coupling.shell_contact import ShellFacesContact
from fenics_sph.fem.shell import ShellPart, shell_rectangle
from fenics_sph.materials.strength import Elastic, Material
from fenics_sph.simulation import Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.part import SPHPart

RHO, NU = 1000.0, 0.3
DX = 1.0e-2
THICK = 5.0e-3


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_particles_bounce_off_shell_face(side):
    """A cube of 8 particles thrown at a free plate from above (top face) or below (bottom
    face): total momentum is conserved to 1e-10, the particles come back, and no particle
    centre ever gets closer to the mid-surface than half the thickness."""
    comm = MPI.COMM_WORLD
    speed = 1.0
    msh = shell_rectangle(comm, (-0.1, -0.1), (0.1, 0.1), (8, 8))
    plate = ShellPart(msh, Elastic(RHO, e=1.0e8, pr=NU), thickness=THICK, name="plate")
    gap = 0.5 * THICK + 0.5 * DX + 1e-3  # centre height where the contact starts, plus 1 mm
    z0 = gap if side > 0 else -gap - DX
    ps = box([-DX, -DX, z0], [DX, DX, z0 + DX], dx=DX, density=RHO,
             velocity=[0.0, 0.0, -side * speed])  # fmt: skip
    cube = SPHPart(ps, Material(Elastic(RHO, e=1.0e6, pr=NU)), formulation=Formulation.AVERAGED,
                   comm=MPI.COMM_SELF)  # fmt: skip
    contact = ShellFacesContact(cube, plate)
    sim = Simulation([cube, plate], comm=comm, contacts=[contact], progress=False)
    sim.step()
    p0 = sim.momentum()
    scale = float(cube.m.sum()) * speed
    worst = np.inf
    drift = 0.0

    def probe(s: Simulation) -> None:
        nonlocal worst, drift
        drift = max(drift, float(np.abs(s.momentum() - p0).max()) / scale)
        no = plate.n_owned
        zp = comm.allreduce(float(np.abs(plate.x[:no, 2]).max()) if no else 0.0, op=MPI.MAX)
        zc = cube.x[:, 2].min() if side > 0 else -cube.x[:, 2].max()
        worst = min(worst, float(zc) - zp)  # centre to mid-surface, plate deflection included

    sim.add_callback(probe)
    hits = []
    sim.add_callback(lambda s: hits.append(contact.n_contacts))
    sim.run(0.03)
    assert max(hits) > 0
    assert drift < 1e-10
    assert worst > 0.5 * THICK
    assert side * cube.v[:, 2].mean() > 0.0  # bounced back
    print(
        f"side {side}: momentum drift {drift:.2e}, closest centre {worst:.4e} m, "
        f"contacts {max(hits)}, rebound {side * cube.v[:, 2].mean():.3f} m/s"
    )
