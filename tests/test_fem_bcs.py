"""Loads, constraints, instability errors and MPI consistency of the brick parts."""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from fem_helpers import box, run

from fenics_sph.fem import (
    FacetPressure,
    FixedNodes,
    Gravity,
    InstabilityError,
    NeoHookean,
    NodalForce,
    SolidPart,
)
from fenics_sph.materials import Elastic
from fenics_sph.parts import Part

ALU = Elastic(2700.0, e=70.0e9, pr=0.33)
OFF = (0.0, 0.0)


def _sum_owned(part, arr):
    return np.array(part.comm.allreduce(arr[: part.n_owned].sum(axis=0), op=MPI.SUM))


@pytest.mark.parametrize("cell", ["hexahedron", "tetrahedron"])
def test_pressure_and_gravity_resultants(cell):
    """p on the face x = 1 (area 0.5) gives the resultant -p A e_x; gravity adds M g."""
    comm = MPI.COMM_WORLD
    msh = box(comm, (3, 2, 2), lengths=(1.0, 1.0, 0.5), cell=cell)
    part = SolidPart(msh, ALU, bulk_viscosity=OFF)
    p = 2.0e6
    part.add_load(FacetPressure(part.locate_boundary_facets(lambda x: np.isclose(x[0], 1.0)),
                                lambda t: p * t))  # fmt: skip
    g = np.array([0.0, 0.0, -9.81])
    part.add_load(Gravity(g))
    part.compute_forces(2.0, 0.0)
    total = _sum_owned(part, part.f)
    mass = 2700.0 * 0.5
    np.testing.assert_allclose(total, [-2.0 * p * 0.5, 0.0, mass * g[2]], rtol=1e-12, atol=1e-6)


def test_free_fall_and_nodal_force():
    """Gravity and a nodal force on an unconstrained body: the centre of mass moves with
    a = g + F / M exactly (internal forces sum to zero), x_c = a t^2 / 2 to O(dt)."""
    comm = MPI.COMM_WORLD
    msh = box(comm, (2, 2, 2))
    part = SolidPart(msh, ALU, bulk_viscosity=OFF)
    assert isinstance(part, Part)
    g = np.array([0.0, -9.81, 0.0])
    part.add_load(Gravity(g))
    corner = part.locate_nodes(lambda x: np.isclose(x[0], 1) & np.isclose(x[1], 1)
                               & np.isclose(x[2], 1))  # fmt: skip
    force = np.array([1.0e3, 0.0, 0.0])
    part.add_load(NodalForce(corner, force))
    mass = 2700.0
    dt = 0.5 * part.stable_dt()
    nsteps = 50
    run(part, dt, nsteps)
    a = g + force / mass
    momentum = _sum_owned(part, part.m[:, None] * part.v)
    np.testing.assert_allclose(momentum / mass, a * nsteps * dt, rtol=1e-10, atol=1e-15)
    xc = _sum_owned(part, part.m[:, None] * (part.x - part.x0)) / mass
    # central difference: x_N = a dt^2 N (N + 1) / 2 for the centre of mass
    np.testing.assert_allclose(xc, a * dt**2 * nsteps * (nsteps + 1) / 2, rtol=1e-9, atol=1e-15)
    work = comm.allreduce(part.energies()["external_work"], op=MPI.SUM)
    ke = comm.allreduce(part.kinetic_energy(), op=MPI.SUM)
    assert work == pytest.approx(ke + part.comm.allreduce(part.energies()["internal"]), rel=0.05)


@pytest.mark.parametrize("material", [ALU, NeoHookean(2700.0, e=70.0e9, pr=0.33)])
def test_instability_names_element_and_time(material):
    """A step 30 x too large inverts elements: InstabilityError with element and time."""
    comm = MPI.COMM_WORLD
    msh = box(comm, (4, 2, 2))
    part = SolidPart(msh, material, bulk_viscosity=OFF)
    part.add_bc(FixedNodes(part.locate_nodes(lambda x: np.isclose(x[0], 0.0))))
    part.set_velocity(lambda x: np.stack([0 * x[0], 0 * x[0], 50.0 * x[0]]))
    with pytest.raises(InstabilityError, match=r"t=.*element \d+ \(input cell \d+\)"):
        run(part, 30.0 * part.stable_dt(), 200)


@pytest.mark.parametrize("ghosts", [True, False])
def test_same_answer_on_one_and_n_ranks(ghosts):
    """200 steps of a clamped, pressure-loaded, gravity-loaded block on COMM_WORLD against the
    same run on COMM_SELF on every rank: displacements equal to 1e-10 (relative)."""
    world = MPI.COMM_WORLD

    def simulate(comm):
        msh = box(comm, (6, 3, 3), lengths=(3.0, 1.0, 1.0), ghosts=ghosts)
        part = SolidPart(msh, ALU)
        part.add_bc(FixedNodes(part.locate_nodes(lambda x: np.isclose(x[0], 0.0))))
        part.add_load(FacetPressure(part.locate_boundary_facets(lambda x: np.isclose(x[2], 1.0)),
                                    lambda t: 1.0e8 * min(t / 2e-5, 1.0)))  # fmt: skip
        part.add_load(Gravity([0.0, 0.0, -1.0e4]))
        run(part, 2.0e-7 * 0.9 / 0.9, 200)
        return part

    dist = simulate(world)
    ref = simulate(MPI.COMM_SELF)
    # match nodes by reference coordinates
    key = np.round(ref.x0 * 1000).astype(np.int64)
    index = {tuple(k): i for i, k in enumerate(key)}
    rows = [index[tuple(k)] for k in np.round(dist.x0 * 1000).astype(np.int64)]
    u_dist = dist.x - dist.x0
    u_ref = (ref.x - ref.x0)[rows]
    scale = world.allreduce(np.abs(u_ref).max(), op=MPI.MAX)
    assert scale > 1e-6
    err = world.allreduce(np.abs(u_dist - u_ref).max(), op=MPI.MAX)
    assert err < 1e-10 * scale


def test_a_driver_of_the_owned_rows_gives_the_all_rows_answer():
    """Simulation's driver (it advances the owned rows, passes ``part.v[:n_owned]`` to
    ``constrain``; the ghosts are refreshed by ``compute_forces`` and their forces are not sent
    back) against a driver of all rows: 150 steps of a clamped, pressure- and gravity-loaded
    block give the same positions and owned forces to 1e-12; on 2 ranks the ghost rows of
    ``f`` keep this rank's partial sums."""
    comm = MPI.COMM_WORLD

    def make():
        part = SolidPart(box(comm, (6, 3, 3), lengths=(3.0, 1.0, 1.0)), ALU)
        part.add_bc(FixedNodes(part.locate_nodes(lambda x: np.isclose(x[0], 0.0))))
        part.add_load(FacetPressure(part.locate_boundary_facets(lambda x: np.isclose(x[2], 1.0)),
                                    lambda t: 1.0e8 * min(t / 2e-5, 1.0)))  # fmt: skip
        part.add_load(Gravity([0.0, 0.0, -1.0e4]))
        return part

    dt, nsteps = 2.0e-7, 150
    full = make()
    run(full, dt, nsteps)
    part = make()
    no = part.n_owned
    t = 0.0
    for n in range(nsteps):
        part.compute_forces(t, dt if n else 0.0)
        part.v[:no] += dt * part.f[:no] / part.m[:no, None]
        part.constrain(t, part.v[:no])
        part.x[:no] += dt * part.v[:no]
        t += dt
    full.compute_forces(t, dt)  # the forces at the last positions, on both
    part.compute_forces(t, dt)
    scale = comm.allreduce(np.abs(full.x - full.x0).max(), op=MPI.MAX)
    assert scale > 1e-6
    assert comm.allreduce(np.abs(part.x[:no] - full.x[:no]).max(), op=MPI.MAX) < 1e-12 * scale
    fscale = comm.allreduce(np.abs(full.f[:no]).max(), op=MPI.MAX)
    ferr = comm.allreduce(np.abs(part.f[:no] - full.f[:no]).max(), op=MPI.MAX)
    assert ferr < 1e-12 * fscale
    if comm.size > 1:  # the ghosts' partial sums (the all-rows driver's are complete)
        partial = np.abs(part.f[no:] - full.f[no:]).max(initial=0.0) > 1e-6 * fscale
        assert comm.allreduce(partial, op=MPI.LOR)


def test_a_free_fall_keeps_its_kinetic_energy_through_changes_of_the_step():
    """Leapfrog kinetic energy with a changing step: a free body under gravity (no internal
    force) has v^{n+1/2} = g t^{n+1/2} exactly, so its kinetic energy at t^n is m |g t^n|^2 / 2
    and equals the work of gravity, whatever the steps. A run to an end time that cuts its last
    step to a seventh of the others must report that to round-off; the offset of the first
    half kick alone left the cut step 6e-4 short (a body pressed on a wall: a 1.2 % jump)."""
    from fenics_sph.simulation import Simulation

    comm = MPI.COMM_WORLD
    part = SolidPart(box(comm, (2, 2, 2)), ALU, bulk_viscosity=OFF)
    g = np.array([0.0, -9.81, 0.0])
    sim = Simulation([part], comm=comm, gravity=g, progress=False)
    sim.step()
    dt = sim.dt
    sim.run(sim.t + (18.0 + 1.0 / 7.0) * dt)
    assert sim.step_count == 20 and sim.dt == pytest.approx(dt / 7.0, rel=1e-6)
    mass = float(comm.allreduce(part.m[: part.n_owned].sum(), op=MPI.SUM))
    exact = 0.5 * mass * float(g @ g) * sim.t**2
    assert sim.kinetic_energy() == pytest.approx(exact, rel=1e-12)
    e = sim.energies()
    assert e["external_work"] == pytest.approx(exact, rel=1e-12)
    assert e["energy_ratio"] == pytest.approx(1.0, abs=1e-12)


def test_a_clamped_column_keeps_its_energy_balance_through_a_cut_last_step():
    """The same with constraints: a column clamped at its base and loaded by its weight. A
    fixed node's reaction moves nothing, so the kinetic-energy offset of a change of the step
    counts only the components the kick set. A run to an end time whose last step is a seventh
    of the others keeps the energy ratio within 1e-6 of its previous step (the offset of the
    first kick only: a 2.0e-3 jump; the offset over every node, reactions included: -0.11)."""
    from fenics_sph.simulation import Simulation

    comm = MPI.COMM_WORLD
    part = SolidPart(box(comm, (2, 2, 6)), ALU, bulk_viscosity=OFF)
    no = part.n_owned
    part.add_bc(FixedNodes(np.flatnonzero(np.abs(part.x[:no, 2]) < 1e-9).astype(np.int32)))
    sim = Simulation([part], comm=comm, gravity=(0.0, 0.0, -9.81e4), progress=False)
    ratios: list[float] = []
    sim.add_callback(lambda s: ratios.append(s.energies()["energy_ratio"]))
    for _ in range(40):
        sim.step()
    dt = sim.dt
    sim.run(sim.t + (5.0 + 1.0 / 7.0) * dt)
    assert sim.dt < 0.2 * dt  # the last step was cut
    assert max(abs(r - 1.0) for r in ratios) < 1e-3
    assert abs(ratios[-1] - ratios[-2]) < 1e-6
