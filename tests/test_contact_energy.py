"""Energy of the particle-to-brick contact with every SOFT: sweep, the issue's script, the stop.

A block of SPH particles lands on a hexahedral slab. Over stiffness ratios 1e-4 to 1e4 between
the two sides, two impact speeds and two particle sizes, with SOFT 0, 1 and 2, the glstat
energy ratio stays within 1 % at every step, and the contact energy (the integrated work of the
pair forces) equals the energy its penalty springs store (``k d^2 / 2``, path independent) to
1 % of the total: the contact neither creates nor loses energy. The issue's script (a soft
10 MPa block at 5 m/s on a 70 GPa slab, SOFT 0 defaults, gravity) created 22 % with the
master's stiffness alone; now every SOFT keeps it within 1 %. A contact whose time-step bound
is ignored reverses particles in one step; the run stops, naming the contact, the particle
and the segment, with the last good state written.
"""

from __future__ import annotations

import re

from mpi4py import MPI

import dolfinx
import numpy as np
import pytest

from fenics_sph.coupling.contact import NodesToSurfaceContact
from fenics_sph.errors import InstabilityError
from fenics_sph.fem import SolidPart
from fenics_sph.materials.strength import Elastic, Material
from fenics_sph.simulation import Output, Simulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.part import SPHPart

E_SLAB, RHO_SLAB, NU_SLAB = 70.0e9, 2700.0, 0.33  # aluminium
RHO_SPH, NU_SPH = 1000.0, 0.3


def _slab(comm, lower, upper, n):
    msh = dolfinx.mesh.create_box(comm, [lower, upper], n, dolfinx.mesh.CellType.hexahedron)
    return SolidPart(msh, Elastic(RHO_SLAB, e=E_SLAB, pr=NU_SLAB), name="slab")


def _block(lower, upper, dx, e, speed):
    ps = box(lower, upper, dx=dx, density=RHO_SPH, velocity=[0.0, 0.0, -speed])
    return SPHPart(ps, Material(Elastic(RHO_SPH, e=e, pr=NU_SPH)), name="block",
                   comm=MPI.COMM_SELF)  # fmt: skip


def _watch(sim, contact):
    """Per step: the contact energy and the energy its springs store."""
    rows: list[tuple[float, float]] = []
    sim.add_callback(lambda s: rows.append((contact.energy(), contact.stored_energy)))
    return rows


@pytest.mark.parametrize("dx", [2.0e-3, 8.0e-3])
@pytest.mark.parametrize("speed", [1.0, 5.0])
@pytest.mark.parametrize("ratio", [1e-4, 1e-2, 1.0, 1e2, 1e4])
@pytest.mark.parametrize("soft", [0, 1, 2])
def test_energy_sweep(soft, ratio, speed, dx):
    """Within 1 % of the total at every step: the energy ratio, and contact energy - stored.

    E_sph / E_slab = ``ratio``; a column of 2 x 2 x 10 particles touching the slab at t = 0
    (lowest centres at the contact thickness dx / 2), 150 steps. Worst deviations of the
    ratio over the sweep, measured: 1.1e-3 (SOFT 0), 7.1e-3 (SOFT 1), 5.0e-3 (SOFT 2), dips
    while the bottom layer is compressed; the contact's own balance is the second assertion.
    """
    slab = _slab(MPI.COMM_WORLD, [-0.02, -0.02, -0.01], [0.02, 0.02, 0.0], [2, 2, 1])
    block = _block([-dx, -dx, 0.0], [dx, dx, 10 * dx], dx, E_SLAB * ratio, speed)
    contact = NodesToSurfaceContact(block, slab, soft=soft)
    sim = Simulation([block, slab], comm=MPI.COMM_WORLD, contacts=[contact], progress=False)
    rows = _watch(sim, contact)
    touched = []
    sim.add_callback(lambda s: touched.append(contact.n_contacts))
    sim.run(1.0, max_steps=150)
    e0 = sim.history["total"][0]
    assert max(touched) == 4  # the bottom layer is in contact
    ratio_dev = np.abs(np.asarray(sim.history["energy_ratio"]) - 1.0).max()
    assert ratio_dev < 0.01
    work, stored = np.asarray(rows).T
    assert stored.max() > 1e-3 * e0
    assert np.abs(work - stored).max() < 0.01 * e0


def _issue_script(comm, soft, **kwargs):
    """The issue's script: 10 x 10 x 2 aluminium hexahedra, a 10 MPa block at 5 m/s, gravity."""
    slab = _slab(comm, [0.0, 0.0, -0.02], [0.1, 0.1, 0.0], [10, 10, 2])
    block = _block([0.03, 0.03, 0.0], [0.07, 0.07, 0.02], 4.0e-3, 10.0e6, 5.0)
    contact = NodesToSurfaceContact(block, slab, soft=soft, **kwargs)
    sim = Simulation([block, slab], comm=comm, contacts=[contact], gravity=[0.0, 0.0, -9.81],
                     progress=False)  # fmt: skip
    return sim, block, contact


@pytest.mark.parametrize("soft", [0, 1, 2])
def test_issue_script_every_soft(soft):
    """200 steps of the issue's script: the contact energy equals its springs' to 1 % of the
    total at every step, the energy ratio within 1 % throughout (measured: 0.99994 at worst with
    SOFT 0, 0.9926 with SOFT 1, whose spring is ten times the particles' own stiffness and
    rings the bottom layer, 0.9931 with SOFT 2), the bottom layer decelerated over more than
    three steps (the first step took -5.00 to +5.27 m/s before), the contact's step bound
    above the step (the parts' step is not reduced by it)."""
    sim, block, contact = _issue_script(MPI.COMM_WORLD, soft)
    bottom = block.x[:, 2] < 2.5e-3
    vz: list[float] = []
    sim.add_callback(lambda s: vz.append(float(block.v[bottom, 2].mean())))
    rows = _watch(sim, contact)
    sim.run(1.0, max_steps=200)
    ratio = np.asarray(sim.history["energy_ratio"])
    e0 = sim.history["total"][0]
    work, stored = np.asarray(rows).T
    assert stored.max() > 1e-2 * e0
    assert np.abs(work - stored).max() < 0.01 * e0
    assert np.abs(ratio - 1.0).max() < 0.01
    assert np.abs(np.diff(vz)).max() < 5.0 / 3.0  # it takes more than 3 steps to stop
    assert min(vz) > -5.0 - 1e-3 and vz[-1] > -5.0 + 0.1  # slowed down
    assert contact.stable_dt() > sim.dt


def test_contact_step_bound_controls_a_stiff_contact():
    """SFS = SFM = 1e5: the contact's 0.8 / omega is below the parts' step and bounds it, and
    the run stays within 1 % (with the bound ignored it stops, see below)."""
    sim, _, _ = _issue_script(MPI.COMM_WORLD, 0, sfs=1e5, sfm=1e5)
    part_dt = []
    sim.add_callback(lambda s: part_dt.append(min(p.stable_dt() for p in s.parts)))
    sim.run(1.0, max_steps=100)
    dts = np.asarray(sim.history["dt"][1:])
    assert dts.min() < 0.5 * sim.tssfac * min(part_dt)  # the contact controls the step
    assert np.abs(np.asarray(sim.history["energy_ratio"]) - 1.0).max() < 0.01


def test_energy_jump_stops_the_run(tmp_path):
    """The master's stiffness alone and no step bound (the code before): the stop names the
    contact, a bottom particle (global id) and its segment (global node ids), and the last
    good state is written."""
    sim, block, contact = _issue_script(MPI.COMM_WORLD, 0, sfs=1e6)
    contact.stable_dt = lambda: float("inf")  # the bound ignored
    out = MPI.COMM_WORLD.bcast(tmp_path, root=0) / "out"  # rank 0's: the driver writes there
    sim.output = Output(out, plot=False, final_csv=False)
    bottom_gids = set(block.ps.gid[block.x[:, 2] < 2.5e-3].tolist())
    with pytest.raises(InstabilityError) as info:
        sim.run(1.0, max_steps=50)
    err = info.value
    pat = (
        r"t=\S+: contact 'contact' (created|lost) \S+ of energy in one step \((\S+) % of the "
        r"total \S+\), most at particle (\d+) against segment (\d+) \(nodes (\d+), (\d+), "
        r"(\d+), (\d+)\): the penalty spring is too stiff for the time step; use SOFT = 1 or "
        r"a smaller SLSFAC/SFS/SFM; last good state \(t=\S+, step \d+\) written to "
    )
    m = re.match(pat, str(err))
    assert m is not None, str(err)
    assert float(m.group(2)) > 1.0
    assert err.entity == "particle" and err.index == int(m.group(3)) and err.part == "contact"
    assert err.index in bottom_gids
    seg = int(m.group(4))
    nodes = [int(m.group(k)) for k in range(5, 9)]
    assert nodes == contact._sgid[contact.facet_nodes[seg]].tolist()
    assert err.last_good is not None
    # the output files are closed by the stop itself (collectively): a VTX writer left to the
    # garbage collector closed at a different moment on each rank and deadlocked the next test
    assert not sim._writers and sim._energy_file is None
    MPI.COMM_WORLD.Barrier()
    assert all((out / f"last_good_{n}.csv").exists() for n in ("block", "slab"))
