"""Nodes-to-surface contact of SPH particles with brick parts: conservation laws and oracles.

A steel sphere of particles hits a steel block (hexahedra) at 5 m/s: linear momentum is
conserved to round-off, no particle centre passes the face (penetration below the contact
thickness) and the glstat energy balance closes within 2 %. A small cube of particles resting
on a fixed block under gravity carries its weight through the contact (1 %); a sliding one
stops after ``v^2 / (2 mu g)`` (Coulomb). The bucket-grid search equals brute force and an exact
NumPy oracle of the closest point on planar segments. Points beside a face, level with its
neighbour, or outside an acute edge of a sheared brick touch with the exact distance to the
brick, and a particle thrown into such an edge bounces off it with its energy. The distributed
block (``mpiexec -n 2``) gives the answer of a block on every rank's COMM_SELF to 1e-10.
"""

from __future__ import annotations

import math

from mpi4py import MPI

import dolfinx
import numpy as np
import pytest

from fenics_sph.coupling.contact import NodesToSurfaceContact
from fenics_sph.fem import SolidPart
from fenics_sph.fem.bcs import FixedNodes
from fenics_sph.materials.strength import Elastic, Material
from fenics_sph.simulation import Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.generators import box, sphere
from fenics_sph.sph.part import SPHPart

RHO, E, NU = 7800.0, 2.0e11, 0.3
DX = 1.0e-3
SPEED = 5.0  # the demo's impact speed


def _block(comm, lower, upper, n, cell="hexahedron", e=E, rho=RHO):
    msh = dolfinx.mesh.create_box(comm, [lower, upper], n, dolfinx.mesh.CellType[cell])
    return SolidPart(msh, Elastic(rho, e=e, pr=NU), name="block")


def _impact(comm: MPI.Comm, t_end: float = 30e-6) -> dict:
    """Sphere (R = 3 dx) on a block 30 x 30 x 6 mm; returns histories and final state."""
    block = _block(comm, [-0.015, -0.015, -0.006], [0.015, 0.015, 0.0], [6, 6, 2])
    ps = sphere([0.0, 0.0, 0.0], 3.0 * DX, dx=DX, density=RHO, velocity=[0.0, 0.0, -SPEED])
    ps.x[:, 2] += -ps.x[:, 2].min() + 0.5 * DX + 2e-6
    ball = SPHPart(
        ps, Material(Elastic(RHO, e=E, pr=NU)), formulation=Formulation.AVERAGED,
        comm=MPI.COMM_SELF,
    )  # fmt: skip
    contact = NodesToSurfaceContact(ball, block)
    sim = Simulation([ball, block], comm=comm, contacts=[contact], progress=False)
    sim.step()
    p0 = sim.momentum()
    hist: dict[str, list[float]] = {"fz": [], "pen": []}

    def probe(s: Simulation) -> None:
        hist["fz"].append(float(contact.force[2]))
        hist["pen"].append(contact.max_penetration)

    sim.add_callback(probe)
    sim.run(t_end)
    return {
        "p0": p0,
        "p1": sim.momentum(),
        "fz": np.array(hist["fz"]),
        "pen": np.array(hist["pen"]),
        "ratio": np.array(sim.history["energy_ratio"]),
        "contact_energy": np.array(sim.history["contact"]),
        "thickness": float(contact.thickness.min()),
        "x": ball.x.copy(),
        "vz": float(np.dot(ball.m, ball.v[:, 2]) / ball.m.sum()),
        "steps": sim.step_count,
    }


@pytest.fixture(scope="module")
def impact() -> dict:
    return _impact(MPI.COMM_WORLD)


def _probes(pts, master, t):
    """Resting particles at ``pts`` (a replicated part) and their contact with ``master``."""
    ps = box([0.0, 0.0, 1.0], [0.1 * pts.shape[0], 0.1, 1.1], dx=0.1, density=1.0)
    part = SPHPart(ps, Material(Elastic(1.0, e=1.0, pr=NU)), comm=MPI.COMM_SELF)
    part.x[:] = pts
    part.v[:] = 0.0
    part.f[:] = 0.0
    # the full force from the first pass, and a probe far stiffer than the master: the
    # penalty stiffness is the master segment's (the geometry is what these tests check)
    return part, NodesToSurfaceContact(part, master, thickness=t, ignore_initial=False, sfs=1e15)


def test_impact_momentum(impact):
    """(a) Particles + FE nodes: linear momentum conserved to 1e-10 through the impact."""
    assert impact["fz"].max() > 0.0 and impact["vz"] > 0.0  # it hit and rebounded
    err = np.linalg.norm(impact["p1"] - impact["p0"]) / np.linalg.norm(impact["p0"])
    assert err < 1e-10


def test_impact_no_pass_through(impact):
    """(c) The deepest penetration stays below the contact thickness (centre never crosses)."""
    assert 0.0 < impact["pen"].max() < impact["thickness"]


def test_impact_energy_balance(impact):
    """(d) Elastic impact, no damping: total / initial energy within 2 % at every step."""
    assert impact["contact_energy"].max() > 0.0
    assert np.abs(impact["ratio"] - 1.0).max() < 0.02


def _cube(z0, dx, rho, e, velocity=None):
    ps = box([-dx, -dx, z0], [dx, dx, z0 + 2 * dx], dx=dx, density=rho, velocity=velocity)
    return SPHPart(
        ps, Material(Elastic(rho, e=e, pr=NU)), formulation=Formulation.AVERAGED,
        comm=MPI.COMM_SELF,
    )  # fmt: skip


def _fixed_block(comm, e, rho, n=(4, 4, 1)):
    block = _block(comm, [-0.1, -0.1, -0.05], [0.1, 0.1, 0.0], list(n), e=e, rho=rho)
    nodes = np.arange(block.n_owned, dtype=np.int32)
    block.add_bc(FixedNodes(nodes))
    return block


@pytest.mark.parametrize("soft", [0, 1])
def test_resting_weight(soft):
    """(b) 8 particles resting on a fixed block under gravity: contact force = weight (1 %)."""
    rho, e, dx, g = 1000.0, 1.0e6, 1.0e-2, 9.81
    cube = _cube(0.5 * dx, dx, rho, e)  # lowest particles just touch (thickness dx / 2)
    block = _fixed_block(MPI.COMM_WORLD, e, rho)
    contact = NodesToSurfaceContact(cube, block, soft=soft, vdc=0.5)
    sim = Simulation([cube, block], comm=MPI.COMM_WORLD, contacts=[contact],
                     gravity=[0.0, 0.0, -g], progress=False)  # fmt: skip
    forces: list[float] = []
    sim.add_callback(lambda s: forces.append(float(contact.force[2])))
    sim.run(0.4)
    weight = float(cube.m.sum()) * g
    tail = np.array(forces[-len(forces) // 10 :])
    assert contact.n_contacts == 4
    assert np.abs(tail / weight - 1.0).max() < 0.01


def test_sliding_friction():
    """Coulomb friction FS = FD = mu: a cube sliding at v0 stops after v0^2 / (2 mu g) (2 %)."""
    rho, e, dx, g, mu, v0 = 1000.0, 1.0e6, 1.0e-2, 9.81, 0.3, 0.3
    cube = _cube(0.5 * dx, dx, rho, e)
    block = _fixed_block(MPI.COMM_WORLD, e, rho)
    # SFS 10: the master's stiffness governs (the cube's own, a fifth of it, lets the elastic
    # tangential spring ring at 1e-2 v0 after the stop)
    contact = NodesToSurfaceContact(cube, block, vdc=0.5, fs=mu, fd=mu, sfs=10.0)
    sim = Simulation([cube, block], comm=MPI.COMM_WORLD, contacts=[contact],
                     gravity=[0.0, 0.0, -g], progress=False)  # fmt: skip
    sim.run(0.1)  # settle first
    cube.v[:, 0] += v0
    x0 = float(cube.x[:, 0].mean())
    w0 = contact.dissipated_energy
    sim.run(sim.t + 1.3 * v0 / (mu * g))
    slide = float(cube.x[:, 0].mean()) - x0
    assert abs(float(cube.v[:, 0].mean())) < 1e-3 * v0
    assert slide == pytest.approx(v0**2 / (2 * mu * g), rel=0.02)
    # the kinetic energy given went into friction work, counted in the contact energy
    work = contact.dissipated_energy - w0
    assert work == pytest.approx(0.5 * float(cube.m.sum()) * v0**2, rel=0.02)


def _planar_oracle(points, xf):
    """Exact distance of points (k, 3) to planar convex polygons xf (nf, nn, 3)."""
    nn = xf.shape[1]
    nrm = np.cross(xf[:, 1] - xf[:, 0], xf[:, -1] - xf[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    rel = points[:, None, :] - xf[None, :, 0, :]  # (k, nf, 3)
    h = np.einsum("kfc,fc->kf", rel, nrm)
    proj = points[:, None, :] - h[..., None] * nrm[None]
    inside = np.ones(h.shape, dtype=bool)
    best = np.full(h.shape, np.inf)
    for a in range(nn):
        p0 = xf[:, a]
        p1 = xf[:, (a + 1) % nn]
        edge = p1 - p0
        side = np.einsum("fc,kfc->kf", nrm, np.cross(edge[None], proj - p0[None]))
        inside &= side >= 0.0
        s = np.clip(np.einsum("kfc,fc->kf", points[:, None] - p0[None], edge)
                    / np.einsum("fc,fc->f", edge, edge), 0.0, 1.0)  # fmt: skip
        q = p0[None] + s[..., None] * edge[None]
        best = np.minimum(best, np.linalg.norm(points[:, None] - q, axis=2))
    dist = np.where(inside, np.abs(h), best)
    return dist.min(axis=1)


@pytest.mark.parametrize("cell", ["hexahedron", "tetrahedron"])
def test_search_equals_oracles(cell):
    """(e) Grid search = brute force over all segments = exact closest-point oracle."""
    comm = MPI.COMM_WORLD
    block = _block(comm, [0.0, 0.0, 0.0], [1.0, 0.6, 0.4], [5, 3, 2], cell=cell)
    ps = box([0.0, 0.0, 1.0], [0.1, 0.1, 1.1], dx=0.05, density=1.0)
    dummy = SPHPart(ps, Material(Elastic(1.0, e=1.0, pr=NU)), comm=MPI.COMM_SELF)
    contact = NodesToSurfaceContact(dummy, block, thickness=0.05)
    xs, fn = contact.surface_x, contact.facet_nodes
    assert fn.shape[1] == (4 if cell == "hexahedron" else 3)
    # the whole surface is there, every segment outward
    xf = xs[fn]
    nrm = np.cross(xf[:, 1] - xf[:, 0], xf[:, -1] - xf[:, 0])
    area = 0.5 * np.linalg.norm(nrm, axis=1) * (2.0 if fn.shape[1] == 4 else 1.0)
    assert area.sum() == pytest.approx(2 * (0.6 + 0.4 + 0.24), rel=1e-12)
    assert (np.einsum("ij,ij->i", nrm, xf.mean(axis=1) - [0.5, 0.3, 0.2]) > 0.0).all()
    rng = np.random.default_rng(7)
    pts = rng.uniform([-0.1, -0.1, -0.1], [1.1, 0.7, 0.5], size=(2000, 3))
    radius = 0.1
    fac, dist, cp, w = contact.nearest(pts, radius)
    _fb, db = contact.nearest_brute_force(pts)
    near = db < radius * (1.0 - 1e-9)
    assert near.sum() > 500 and (fac[~near & (db > radius * 1.000001)] == -1).all()
    assert np.abs(dist[near] - db[near]).max() < 1e-12
    exact = _planar_oracle(pts[near], xf)
    assert np.abs(dist[near] - exact).max() < 1e-12
    # the closest point is the weighted segment nodes and lies at that distance
    wn = w[near][:, : fn.shape[1]]
    assert np.allclose(wn.sum(axis=1), 1.0, atol=1e-12)
    assert np.abs(np.einsum("ka,kac->kc", wn, xf[fac[near]]) - cp[near]).max() < 1e-12
    assert np.abs(np.linalg.norm(pts[near] - cp[near], axis=1) - dist[near]).max() < 1e-12


def test_beside_a_face_level_with_its_neighbour():
    """(g) Particles outside the block, in the plane of its bottom or top face and at a distance
    d from an end face, touch only that end face: penetration max(t - d, 0) along its normal
    (the exact distance to the box), none along the face whose plane they lie in. Both faces
    are equally far (their common edge); the tie used to go to the in-plane face, and its zero
    signed distance counted as a full-thickness penetration."""
    t = 0.05
    block = _block(MPI.COMM_WORLD, [0.0, 0.0, 0.0], [1.0, 0.6, 0.4], [5, 3, 2])
    d, y, zf = np.meshgrid([0.02, 0.04, 0.06, 0.08], [0.05, 0.17, 0.31, 0.45], [0.0, 0.4],
                           indexing="ij")  # fmt: skip
    d, y, zf = d.ravel(), y.ravel(), zf.ravel()
    pts = np.vstack([np.c_[1.0 + d, y, zf], np.c_[-d, y, zf]])  # beside x = 1 and x = 0
    part, contact = _probes(pts, block, t)
    contact.apply(0.0, 1e-3)
    pen = np.maximum(t - np.r_[d, d], 0.0)
    touching = pen > 0.0
    assert contact.n_contacts == touching.sum()
    assert contact.max_penetration == pytest.approx(pen.max(), rel=1e-12)
    f = part.f
    assert np.abs(f[:, 1:]).max() <= 1e-12 * np.abs(f).max()  # along the end faces' normals
    assert (np.sign(f[touching, 0]) == np.sign(pts[touching, 0] - 0.5)).all()
    k = np.abs(f[touching, 0]) / pen[touching]  # one penalty stiffness for the equal segments
    assert np.abs(k / k[0] - 1.0).max() < 1e-12
    assert (f[~touching] == 0.0).all()


def test_ranks_agree(impact):
    """(f) The block distributed over all ranks gives the COMM_SELF answer to 1e-10."""
    if MPI.COMM_WORLD.size == 1:
        ref = impact
    else:
        ref = _impact(MPI.COMM_SELF)
    scale = np.abs(ref["x"]).max()
    assert np.abs(impact["x"] - ref["x"]).max() < 1e-10 * scale
    assert impact["steps"] == ref["steps"]
    fmax = np.abs(ref["fz"]).max()
    assert np.abs(impact["fz"] - ref["fz"]).max() < 1e-10 * fmax
    assert math.isclose(impact["vz"], ref["vz"], rel_tol=1e-10)


def _sheared_brick(comm, shear, width=0.005):
    """One hexahedron ``width`` x 10 x 10 mm, x += shear * y: acute edges at (0, 0) and the
    opposite one."""
    msh = dolfinx.mesh.create_box(comm, [[0.0, 0.0, 0.0], [width, 0.01, 0.01]], [1, 1, 1],
                                  dolfinx.mesh.CellType.hexahedron)  # fmt: skip
    msh.geometry.x[:, 0] += shear * msh.geometry.x[:, 1]
    return SolidPart(msh, Elastic(1100.0, e=12.0e6, pr=0.4), name="brick")


def _acute_wedges(shear, radii, width=0.005):
    """Points outside the acute edges of :func:`_sheared_brick`, at the given distances from
    them, in the two wedges of their normal cones that lie behind one face's plane
    (``(p - c) . n < 0`` for that face although ``p`` is outside); (k, 3) points, (k,) radii."""
    b = np.array([abs(shear), 1.0]) / math.hypot(shear, 1.0)  # along the acute edge's face
    ang_b = math.atan2(-b[1], -b[0]) % (2 * math.pi)  # the face's extension beyond the edge
    ang_nl = math.atan2(b[0], -b[1]) % (2 * math.pi)  # outward normal of the sheared face
    fans = [np.linspace(ang_b, 1.5 * math.pi, 7)[1:-1], np.linspace(ang_nl, math.pi, 7)[1:-1]]
    ang, rad = np.meshgrid(np.concatenate(fans), radii, indexing="ij")
    ang, rad = ang.ravel(), rad.ravel()
    p = np.c_[rad * np.cos(ang), rad * np.sin(ang)]
    if shear < 0.0:  # the acute edges are then at (width, 0) and (-0.01 shear, 0.01)
        p[:, 0] = -p[:, 0] + width
    centre = np.array([0.5 * (width + shear * 0.01), 0.005])
    p = np.vstack([p, 2.0 * centre - p])  # and at the opposite acute edge
    return np.c_[p, np.full(p.shape[0], 0.005)], np.r_[rad, rad]


@pytest.mark.parametrize("shear", [0.3, -0.3, 2e-3])
def test_outside_an_acute_edge(shear):
    """(h) Points outside an acute edge of a sheared brick (or a right edge off by a fraction of
    a degree, as a bending one-point hexahedron has it), in the part of the edge's normal cone
    that lies behind one face's plane, touch with penetration ``t - r`` (r the distance to the
    edge, the exact distance to the brick) along the line from the edge, and not at all beyond
    r = t. The tie between the two faces (the edge is the closest point of both) used to go to
    the lower-numbered face, and a negative signed distance to its plane counted as a
    penetration of at least the thickness: a particle passing the gate tip of
    ``demo_water_gate.py`` 1-2 thicknesses away got ``k t`` (100 N against 1.7e-5 kg corner
    nodes) out of nothing."""
    t = 1.0e-3
    brick = _sheared_brick(MPI.COMM_WORLD, shear)
    near, r_near = _acute_wedges(shear, [0.2 * t, 0.5 * t, 0.8 * t])
    far, _ = _acute_wedges(shear, [1.05 * t, 1.5 * t, 1.95 * t])
    pts = np.vstack([near, far])
    part, contact = _probes(pts, brick, t)
    contact.apply(0.0, 1e-6)
    n = near.shape[0]
    assert contact.n_contacts == n
    assert contact.max_penetration == pytest.approx(t - r_near.min(), rel=1e-9)
    f = part.f
    assert (f[n:] == 0.0).all()
    c0 = [0.0, 0.0] if shear > 0.0 else [0.005, 0.0]
    c1 = [0.005 + 0.01 * shear, 0.01] if shear > 0.0 else [0.01 * shear, 0.01]
    edge = np.where(pts[:n, 1:2] < 0.005, [*c0, 0.005], [*c1, 0.005])
    out = (pts[:n] - edge) / r_near[:, None]
    fn = np.linalg.norm(f[:n], axis=1)
    assert np.abs(np.einsum("ij,ij->i", f[:n], out) / fn - 1.0).max() < 1e-9  # from the edge
    # the penalty stiffness SLSFAC K A^2 / V of one of the two faces at the edge
    k = fn / (t - r_near)
    bulk = 12.0e6 / (3.0 * (1.0 - 2.0 * 0.4))
    vol = 0.005 * 0.01 * 0.01
    k_faces = [0.1 * bulk * (0.005 * 0.01) ** 2 / vol,
               0.1 * bulk * (0.01 * math.hypot(shear, 1.0) * 0.01) ** 2 / vol]  # fmt: skip
    assert np.isclose(k[:, None], k_faces, rtol=1e-9).any(axis=1).all()


def test_particle_into_an_acute_edge():
    """(i) An SPH particle thrown at 2 m/s into the acute edge of a free one-point brick, first
    through the wedge of (h), bounces off the edge: the glstat energy stays within 3 % of its
    kinetic energy while in contact and 0.5 % after, and the brick's nodes stay slow. The two
    faces at the edge have equal areas (equal penalty stiffness), so the potential is continuous
    where the contact passes from one to the other. The old tie-break gave the particle a
    penetration of the full thickness in the wedge (a force ``k t`` = 2 N on 3.2e-5 kg)."""
    shear, t, speed = 0.3, 1.0e-3, 2.0
    width = 0.01 * math.hypot(shear, 1.0)
    brick = _sheared_brick(MPI.COMM_WORLD, shear, width)
    b = np.array([shear, 1.0, 0.0]) / math.hypot(shear, 1.0)
    nrm = np.array([-b[1], b[0], 0.0])  # outward normal of the sheared face
    ps = box([0.0, 0.0, 0.0], [2 * t, 2 * t, 2 * t], dx=2 * t, density=4000.0)
    # 0.4 t behind the sheared face's plane, 4 t below the edge along it: in the wedge, moving
    # at the edge (it reaches the contact 1.4 t on; it would hit the bottom face at 0.8 t)
    direction = 4.0 * b + 0.4 * nrm
    ps.x[:] = [0.0, 0.0, 0.005] - 4.0 * t * b - 0.4 * t * nrm
    ps.v[:] = speed * direction / np.linalg.norm(direction)
    part = SPHPart(ps, Material(Elastic(4000.0, e=1.0e6, pr=NU)), formulation=Formulation.AVERAGED,
                   comm=MPI.COMM_SELF)  # fmt: skip
    # SLSFAC = 0.01 and a heavy particle: the bounce takes 40 steps (at SLSFAC = 0.1 and water's
    # density 5: the leapfrog's error on a contact that starts and ends within a period is then
    # 20 %, whatever the geometry)
    # SFS 1e3: the particle's own stiffness (E 1 MPa, V^(1/3) = 2 t) would let it through
    # the 1 mm thickness; the brick's governs, as the test intends
    contact = NodesToSurfaceContact(part, brick, thickness=t, penalty_scale=0.01, sfs=1e3)
    # TSSFAC = 0.5: a lone free one-point brick's uniform dilatation has 2 / omega = 0.65 L / c
    # (measured 4.3e-5 s against V / A_max / c = 6.5e-5 s; in meshes the two agree)
    sim = Simulation([part, brick], comm=MPI.COMM_WORLD, contacts=[contact], tssfac=0.5,
                     progress=False)  # fmt: skip
    e0 = 0.5 * float(part.m.sum()) * speed**2
    pen: list[float] = []
    sim.add_callback(lambda s: pen.append(contact.max_penetration))
    sim.run(8.0 * t / speed)
    total = np.asarray(sim.history["total"])
    assert 0.0 < max(pen) < 0.5 * t
    assert float(part.v[0] @ direction) < 0.0  # bounced back
    # the leapfrog's energy error while in contact, (omega dt)^2 / 8 = 0.7 %, then closed again
    assert np.abs(total / e0 - 1.0).max() < 0.03
    assert abs(total[-1] / e0 - 1.0) < 0.005
    v_brick = MPI.COMM_WORLD.allreduce(float(np.abs(brick.v).max(initial=0.0)), op=MPI.MAX)
    assert v_brick < 0.5 * speed  # its momentum allows 0.22 m/s on average
