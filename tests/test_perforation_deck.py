"""The perforation demo's deck (``demos/decks/make_perforation.py``) in a tiny version.

The quarter model of the Borvik plate test: SPH projectile, symmetry planes (SPH mirror planes
and SPCs on the plate's cut faces), Johnson-Cook plate with damage and erosion, the contact
following the erosion. ``fenics-sph info`` finds nothing in it that is not simulated. A coarse
version with an unclamped plate and a small failure strain (D1 = 0, D2 = 0.02, D3 = -8:
eps_f = 0.02 at zero triaxiality, more in compression) erodes cells under and around the nose
within 20 steps. The nodes of eroded cells keep their masses, so the mass stays; no support
acts along z (the symmetry SPCs fix x and y only; the contact's reactions and the mirror
particles' forces are equal and opposite), so the z momentum stays the projectile's -M V to
round-off; the energy balance closes within 1 % with the eroded energy counted, and the
contact survives its segments being eroded under the particles it holds.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.cli import main
from fenics_sph.deck import build_simulation
from fenics_sph.keyword import read_deck

ROOT = Path(__file__).resolve().parent.parent
RANK0 = MPI.COMM_WORLD.rank == 0


def _make_perforation():
    spec = importlib.util.spec_from_file_location(
        "make_perforation", ROOT / "demos" / "decks" / "make_perforation.py"
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_perforation"] = mod
    spec.loader.exec_module(mod)
    return mod


MP = _make_perforation()
V0 = 300.0
TINY = MP.PerforationSetup(velocity=V0, h=3.0, dx_sph=2.0, r_fine=12.0, r_out=24.0, growth=1.5,
                           length=20.0, clamped=False, max_steps=20, end_time=1.0,
                           damage=(0.0, 0.02, -8.0, 0.0, 0.0))  # fmt: skip


def _deck(tmp_path: Path, setup) -> Path:
    path = MPI.COMM_WORLD.bcast(tmp_path, root=0) / "perforation.k"
    if RANK0:
        path.write_text(MP.deck_text(setup))
    MPI.COMM_WORLD.barrier()
    return path


def test_geometry_of_the_quarter_model():
    """The quarter projectile carries 197 / 4 g within one lattice layer; the plate mesh is
    h in the plug zone and reaches the clamped edge."""
    s = MP.PerforationSetup(h=1.0, dx_sph=1.25, lattice="cubic")
    pts, m = MP.projectile_lattice(s)
    np.testing.assert_array_equal(m, MP.PROJ_RHO * s.dx_sph**3)
    layer = m[np.isclose(pts[:, 2], pts[:, 2].min())].sum()
    assert abs(m.sum() - MP.PROJ_MASS / 4.0) <= 0.5 * layer
    assert np.all(np.hypot(pts[:, 0], pts[:, 1]) <= MP.PROJ_RADIUS)
    assert pts[:, 2].min() == 0.5 * s.dx_sph + s.gap
    xs = MP.graded(s.h, s.r_fine, s.r_out, s.growth)
    assert xs[0] == 0.0 and xs[-1] == s.r_out
    np.testing.assert_allclose(np.diff(xs)[: round(s.r_fine / s.h)], s.h)
    assert np.all(np.diff(xs) > 0.0)


def test_polar_projectile_has_a_round_edge_and_the_cylinder_mass():
    """The polar lattice: every particle of the outer ring at R - dr / 2 (so the nose's edge,
    with the contact thickness dr / 2, is the circle R), each layer the mass of the quarter
    disk RO dx pi R^2 / 4 (the cubic lattice's layer is 3.4 % heavier: its corners reach
    r = 9.88 mm at dx 1.25 and its nose is wider than 20 mm), the quarter 197 / 4 g within a
    layer, and no two particles (mirror images across the symmetry planes included) closer
    than 0.7 dx or a particle farther than 1.1 dx from its nearest neighbour."""
    for dx in (1.25, 1.0, 0.625):
        s = MP.PerforationSetup(dx_sph=dx, lattice="polar")
        pts, m = MP.projectile_lattice(s)
        first = np.isclose(pts[:, 2], pts[:, 2].min())
        xy, ml = pts[first, :2], m[first]
        r = np.hypot(xy[:, 0], xy[:, 1])
        dr = MP.PROJ_RADIUS / round(MP.PROJ_RADIUS / dx)
        outer = r > r.max() - 0.5 * dr
        np.testing.assert_allclose(r[outer], MP.PROJ_RADIUS - 0.5 * dr, rtol=1e-14)
        assert np.all(xy > 0.0)
        disk = MP.PROJ_RHO * dx * math.pi * MP.PROJ_RADIUS**2 / 4.0
        assert ml.sum() == pytest.approx(disk, rel=1e-13)
        assert abs(m.sum() - MP.PROJ_MASS / 4.0) <= 0.5 * ml.sum()
        mirror = np.concatenate([xy, xy * [-1.0, 1.0], xy * [1.0, -1.0], -xy])
        dist = np.linalg.norm(xy[:, None, :] - mirror[None, :, :], axis=2)
        dist[dist < 1e-12] = np.inf
        nearest = dist.min(axis=1)
        assert nearest.min() >= 0.7 * dx and nearest.max() <= 1.1 * dx
    cubic, mc = MP.projectile_lattice(MP.PerforationSetup(dx_sph=1.25, lattice="cubic"))
    layer = np.isclose(cubic[:, 2], cubic[:, 2].min())
    assert mc[layer].sum() > 1.03 * MP.PROJ_RHO * 1.25 * math.pi * MP.PROJ_RADIUS**2 / 4.0


@pytest.mark.parametrize("adaptive", [False, True])
def test_info_simulates_the_whole_deck(tmp_path, capsys, adaptive):
    """The deck (MAT 107 bricks, no EOS) is simulated whole, with the debris conversion too."""
    deck = _deck(tmp_path, MP.PerforationSetup(h=3.0, dx_sph=5.0, adaptive=adaptive))
    assert main(["info", str(deck)]) == 0
    out = capsys.readouterr().out
    if RANK0:
        assert "not simulated (0):" in out
        assert "symmetry planes: 2" in out
        assert ("SPH particles of part 3 reserved" in out) == adaptive


def test_tiny_deck_conserves_mass_and_momentum_through_erosion(tmp_path):
    deck = _deck(tmp_path, TINY)
    comm = MPI.COMM_WORLD
    sim, info = build_simulation(read_deck(deck), comm=comm, output_dir=deck.parent / "out")
    proj = next(p for p in sim.parts if hasattr(p, "ps"))
    plate = next(p for p in sim.parts if hasattr(p, "n_eroded"))

    def sums():
        npo, nfo = proj.n_owned, plate.n_owned
        m = np.array([proj.m[:npo].sum(), plate.m[:nfo].sum()])
        pz = np.array([proj.m[:npo] @ proj.v[:npo, 2], plate.m[:nfo] @ plate.v[:nfo, 2]])
        return comm.allreduce(m, op=MPI.SUM), comm.allreduce(pz, op=MPI.SUM)

    m0, p0 = sums()
    assert np.isclose(p0[0], -m0[0] * V0, rtol=1e-14) and p0[1] == 0.0
    summary = sim.run(info.end_time, max_steps=info.max_steps)
    assert summary.steps == 20
    eroded = comm.allreduce(int(plate.n_eroded), op=MPI.SUM)
    assert eroded > 0
    m1, p1 = sums()
    assert abs(m1.sum() - m0.sum()) <= 1e-12 * m0.sum()
    assert abs(m1[1] - m0[1]) <= 1e-12 * m0[1]  # the eroded cells' nodes stay
    assert abs(p1.sum() - p0.sum()) <= 1e-10 * abs(p0.sum())
    assert p1[1] < -0.01 * abs(p0[0])  # the plate took momentum: the contact acted
    en = summary.energies
    assert en["eroded_internal"] > 0.0
    assert abs(en["energy_ratio"] - 1.0) < 0.01


def test_ogrid_plate_mesh_quality():
    """The O-grid quarter plate: every corner Jacobian positive and not sheared past 45 deg
    (scaled >= 0.7), cells nearly square in plan (aspect <= 4) across the fine band, spacing h
    there radially and through the thickness, the quarter disk's volume, and the node sets."""
    for h in (1.0, 0.5, 0.33):
        s = MP.PerforationSetup(h=h)
        nodes, hexes = MP.plate_mesh(s)
        jac, aspect = MP.hex_quality(nodes, hexes)
        assert jac.min() > 0.7
        centre = nodes[hexes].mean(axis=1)
        r = np.hypot(centre[:, 0], centre[:, 1])
        band = (r > s.band[0]) & (r < s.band[1])
        assert aspect[band].max() <= 4.0
        assert aspect.max() <= 20.0
        nz = round(MP.PLATE_THICK / h)
        assert hexes.shape[0] % nz == 0
        rr = np.unique(np.round(np.hypot(nodes[:, 0], nodes[:, 1]), 9))
        in_band = rr[(rr >= s.band[0] - 1e-9) & (rr <= s.band[1] + 1e-9)]
        np.testing.assert_allclose(np.diff(in_band), (s.band[1] - s.band[0]) / round(6.0 / h))
        # the prisms' volumes (shoelace area of the bottom quad times the layer height) fill
        # the polygonal quarter disk inscribed in r_out (2 n sectors) times the thickness
        x, y, z = (nodes[hexes][:, :, k] for k in range(3))
        area = 0.5 * sum(x[:, i] * y[:, (i + 1) % 4] - x[:, (i + 1) % 4] * y[:, i]
                         for i in range(4))  # fmt: skip
        assert area.min() > 0.0  # counter-clockwise seen from +z
        vol = area * (z[:, 4] - z[:, 0])
        sectors = 2 * MP.n_core(s)
        poly = 0.5 * s.r_out**2 * sectors * math.sin(0.5 * math.pi / sectors) * MP.PLATE_THICK
        assert abs(vol.sum() - poly) < 1e-9 * poly
        # symmetry planes exactly at 0, outer ring at r_out
        assert np.count_nonzero(nodes[:, 0] == 0.0) == np.count_nonzero(nodes[:, 1] == 0.0)
        assert np.isclose(np.hypot(nodes[:, 0], nodes[:, 1]).max(), s.r_out)


@pytest.mark.parametrize("icpl", [0, 1])
def test_contact_skips_the_reserve_exactly(tmp_path, monkeypatch, icpl):
    """The converting tiny deck (ICPL 0, or ICPL 1 with IOPT 0, the debris tied to the
    plate): the contact loops over the SPH part's listed prefix only (the reserve of inactive
    debris rows after it), and gives the run that loops over every row: the same particles,
    nodes and contact energy to the bit."""
    from dataclasses import replace

    from fenics_sph.sph.part import SPHPart

    deck = _deck(tmp_path, replace(TINY, adaptive=True))
    if icpl and RANK0:
        lines = deck.read_text().splitlines()
        k = lines.index("*DEFINE_ADAPTIVE_SOLID_TO_SPH") + 2
        lines[k] = lines[k][:50] + f"{1:10d}"  # ICPL 1, IOPT blank (0)
        deck.write_text("\n".join(lines) + "\n")
    MPI.COMM_WORLD.barrier()
    comm = MPI.COMM_WORLD

    def run():
        sim, info = build_simulation(read_deck(deck), comm=comm, output_dir=None)
        sph = next(p for p in sim.parts if hasattr(p, "ps"))
        contact = next(c for c in sim.contacts if hasattr(c, "_extent"))
        assert sum(type(c).__name__ == "SolidTie" for c in sim.contacts) == icpl
        left_out = []
        sim.add_callback(lambda s: left_out.append(sph.n_owned - contact._extent))
        sim.run(info.end_time, max_steps=info.max_steps)
        n = sph.n_owned
        order = np.argsort(sph.ps.gid[:n])
        fe = next(p for p in sim.parts if hasattr(p, "n_eroded"))
        return (
            sph.x[:n][order],
            sph.v[:n][order],
            fe.x,
            contact.energy(),
            comm.allreduce(max(left_out), op=MPI.MAX),
            int((sph.active & (sph.ps.part[:n] == 3)).sum()),
        )  # (the debris of part 3)

    prefix = run()
    monkeypatch.setattr(SPHPart, "active_extent", property(lambda self: self.n_owned))
    every = run()
    assert prefix[4] > 0 and every[4] == 0  # reserve rows left out of the loop, or not
    assert comm.allreduce(prefix[5]) > 0  # debris particles became active
    for a, b in zip(prefix[:4], every[:4], strict=True):
        np.testing.assert_array_equal(a, b)


def _surface_under_particles(dx: float, h: float = 0.5, v0: float = 250.0) -> tuple[float, float]:
    """A slab of particles (spacing dx) at v0 on a fully integrated plate of cells h.

    The demo's materials and contact (MAT 3 plate with Weldox's yield stress, SOFT 1, SOFSCL
    0.3, VDC 10 %) in mm, ms, g; plate 7 x 7 x 2 mm on a fixed base, the slab 5 x 5 x 5 mm over
    its middle, run for 3 us (the ELFORM 2 stop of the demo at h 0.5 came after 3.2 us).
    Returns the highest rise of the plate's top nodes under the slab above their plane and
    their largest |v_z| (over the run and the ranks).
    """
    import dolfinx

    from fenics_sph.coupling.contact import NodesToSurfaceContact
    from fenics_sph.fem import SolidPart
    from fenics_sph.fem.bcs import FixedNodes
    from fenics_sph.fem.solid import ElementFormulation
    from fenics_sph.materials.strength import Material, PlasticKinematic
    from fenics_sph.simulation import Simulation
    from fenics_sph.sph.approximation import Formulation
    from fenics_sph.sph.generators import box
    from fenics_sph.sph.part import SPHPart

    comm = MPI.COMM_WORLD
    half, thick, bhalf = 3.5, 2.0, 2.5
    n = [round(2 * half / h), round(2 * half / h), round(thick / h)]
    msh = dolfinx.mesh.create_box(comm, [[-half, -half, -thick], [half, half, 0.0]], n,
                                  dolfinx.mesh.CellType.hexahedron)  # fmt: skip
    plate = SolidPart(msh, PlasticKinematic(MP.RHO, e=MP.E, pr=MP.NU, sigy=MP.JC_A, etan=800.0),
                      element=ElementFormulation.SELECTIVE_REDUCED, name="plate")  # fmt: skip
    no = plate.n_owned
    plate.add_bc(
        FixedNodes(np.flatnonzero(np.abs(plate.x[:no, 2] + thick) < 1e-9).astype(np.int32))
    )
    ps = box([-bhalf, -bhalf, 0.0], [bhalf, bhalf, 5.0], dx=dx, density=MP.PROJ_RHO,
             velocity=[0.0, 0.0, -v0])  # fmt: skip
    ps.x[:, 2] += 0.5 * dx + 0.01 - ps.x[:, 2].min()
    proj = SPHPart(ps, Material(PlasticKinematic(MP.PROJ_RHO, e=MP.PROJ_E, pr=MP.PROJ_NU,
                                                 sigy=MP.PROJ_SIGY, etan=MP.PROJ_ETAN)),
                   formulation=Formulation.AVERAGED, comm=MPI.COMM_SELF)  # fmt: skip
    contact = NodesToSurfaceContact(proj, plate, soft=1, penalty_scale=0.3, vdc=0.1)
    sim = Simulation([proj, plate], comm=comm, contacts=[contact], progress=False)
    x0 = plate.x[:no].copy()
    top = np.flatnonzero((np.abs(x0[:, 2]) < 1e-9) & (np.abs(x0[:, 0]) < bhalf)
                         & (np.abs(x0[:, 1]) < bhalf))  # fmt: skip
    rise, speed = [0.0], [0.0]

    def probe(s: Simulation) -> None:
        rise.append(float(plate.x[top, 2].max(initial=-np.inf)))
        speed.append(float(np.abs(plate.v[top, 2]).max(initial=0.0)))

    sim.add_callback(probe)
    sim.run(3.0e-3)
    return comm.allreduce(max(rise), op=MPI.MAX), comm.allreduce(max(speed), op=MPI.MAX)


def test_coarse_particles_let_the_plate_surface_extrude():
    """The demo's h 0.5 ELFORM 2 stop, small: the contact holds the surface at the particles only.

    Particles 2.5 h apart (the demo's old 1.25 mm on 0.5 mm cells) squeeze the plate's surface
    nodes between them up past their plane by more than 0.4 h, at up to twice the impact
    speed (the demo's "ringing" at +-500 m/s); at the spacing the deck now gives,
    ``DX_PER_H`` h, the surface stays below its plane and moves at about the impact speed.
    """
    h, v0 = 0.5, 250.0
    rise, speed = _surface_under_particles(2.5 * h, h, v0)
    assert rise > 0.4 * h and speed > 1.6 * v0
    assert MP.PerforationSetup(h=h).dx_sph == MP.DX_PER_H * h
    rise, speed = _surface_under_particles(MP.DX_PER_H * h, h, v0)
    assert rise < 0.02 * h and speed < 1.2 * v0
