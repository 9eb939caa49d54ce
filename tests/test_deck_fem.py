"""FE parts and particle-to-solid contacts built from keyword decks, run and checked.

The shipped deck (an SPH steel sphere onto a clamped steel plate) must build the counts and
masses its text gives; a coarse short run of it keeps the energy balance, no particle crosses
the plate's surface, and with the clamps removed the total momentum is conserved. An elastic
brick bar onto a stonewall (a deck written here) rebounds at its impact speed after the
contact time 2 L / c. Node conditions land on the deck's nodes after DOLFINx distributes the
cells (the same test under ``mpiexec -n 2``).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import re
import warnings
from pathlib import Path

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.cli import EXIT_DECK_ERROR, main
from fenics_sph.deck.build import build_simulation
from fenics_sph.fem import ElementFormulation, HourglassType
from fenics_sph.io.history import read_csv
from fenics_sph.keyword import KeywordError, parse_deck, read_deck

ROOT = Path(__file__).resolve().parent.parent
DECK = ROOT / "demos" / "decks" / "sph_projectile_plate.k"
BIRD = ROOT / "tests" / "data" / "decks" / "bird_strike_composite_wing.k"
COMM = MPI.COMM_WORLD
RANK0 = COMM.rank == 0


def _generator():
    spec = importlib.util.spec_from_file_location(
        "make_projectile_plate", ROOT / "demos" / "decks" / "make_projectile_plate.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _shared(path: Path) -> Path:
    return COMM.bcast(path, root=0)


def _block(text: str, keyword: str) -> list[str]:
    """The data lines of the first block ``*keyword`` (comments skipped)."""
    lines = text.splitlines()
    start = lines.index(f"*{keyword}") + 1
    out = []
    for ln in lines[start:]:
        if ln.startswith("*"):
            break
        if not ln.startswith("$"):
            out.append(ln)
    return out


# --------------------------------------------------------------------------- the shipped deck


def test_shipped_deck_builds_the_counts_and_masses_of_its_text():
    """Counts and masses read off the deck's columns (not through the reader): every
    *ELEMENT_SPH card is a particle of its MASS; the plate is 24 x 24 x 3 mm of steel
    (RO 7.85e-3 g/mm^3) in 24 x 24 x 3 hexahedra on 25 x 25 x 4 nodes, its 384 side nodes
    clamped; the particles start at 250 m/s."""
    text = DECK.read_text()
    sph_cards = _block(text, "ELEMENT_SPH")
    masses = np.array([float(ln[16:32]) for ln in sph_cards])
    n_hex = len(_block(text, "ELEMENT_SOLID"))
    deck = read_deck(DECK)
    sim, info = build_simulation(deck, comm=COMM)
    sph, plate = sim.parts
    assert info.n_particles == COMM.allreduce(sph.n_owned) == len(sph_cards) == 552
    assert COMM.size == 1 or sph.n_owned < 552  # the particles are distributed too
    assert info.total_mass == pytest.approx(masses.sum(), rel=1e-12)
    assert info.n_elements == n_hex == 24 * 24 * 3
    (fe,) = info.fe_parts
    assert fe.pid == 2 and fe.n_nodes == 25 * 25 * 4 and fe.n_elements == n_hex
    # lumped masses sum to the plate's mass on any number of ranks
    assert fe.mass == pytest.approx(7.85e-3 * 24 * 24 * 3, rel=1e-12)
    assert COMM.allreduce(float(plate.m[: plate.n_owned].sum())) == pytest.approx(fe.mass, 1e-12)
    assert fe.n_fixed == 4 * 25 * 4 - 4 * 4
    assert plate.element is ElementFormulation.ONE_POINT
    # the part's *HOURGLASS (HGID 1: IHQ 5, QM 1) overrides *CONTROL_HOURGLASS (QH 0.1)
    assert plate.hourglass.type is HourglassType.STIFFNESS and plate.hourglass.qm == 1.0
    np.testing.assert_allclose(sph.v, np.broadcast_to((0.0, 0.0, -250.0), sph.v.shape))
    assert float(np.abs(plate.v).max()) == 0.0
    assert info.initial_kinetic_energy == pytest.approx(0.5 * masses.sum() * 250.0**2, 1e-12)
    # one contact: the particles (SSTYP 3, part 1) against part 2, SOFT 1, VDC 10 %
    (contact,) = sim.contacts
    assert contact.master is plate and contact.slave is sph
    assert (contact.soft, contact.sofscl, contact.vdc, contact.fs) == (1, 0.3, 0.1, 0.1)
    assert info.not_simulated == []
    # the first step: TSSFAC 0.8 x the smaller of the particles' and the hexahedra's steps
    dt_sph = COMM.allreduce(sph.stable_dt(), op=MPI.MIN)
    assert info.dt_estimate == pytest.approx(0.8 * min(dt_sph, fe.stable_dt), 1e-12)


def _coarse(tmp: Path | None, *, clamped: bool, end_time: float):
    gen = _generator()
    args = argparse.Namespace(radius=2.5, dx_sph=0.625, velocity=250.0, gap=0.05, width=16.0,
                              thick=3.0, cells=12, layers=2, end_time=end_time, qm=1.0)  # fmt: skip
    text = gen.deck_text(args)
    if not clamped:
        text = re.sub(r"\*BOUNDARY_SPC_SET\n.*\n.*\n", "", text)
    deck = parse_deck(text, source="coarse.k")
    sim, info = build_simulation(deck, comm=COMM, output_dir=tmp)
    depth = []
    sim.add_callback(lambda s: depth.append(s.contacts[0].max_penetration))
    res = sim.run(info.end_time)
    return sim, info, res, depth


def test_coarse_shipped_deck_keeps_its_energy_balance_and_its_particles_above_the_plate(tmp_path):
    """220 steps of the impact (to 0.02 ms: the sphere has dented the plate and slowed down).
    The energy ratio stays within 1 % (measured 1.001); no particle centre ever goes behind
    the plate's faces: the penetration stays below the contact thickness (half the spacing);
    matsum.csv and nodes_final.csv hold the parts and nodes of the deck."""
    out = _shared(tmp_path / "out")
    sim, info, res, depth = _coarse(out, clamped=True, end_time=0.02)
    e = res.energies
    _, plate = sim.parts
    assert res.steps > 150
    assert e["energy_ratio"] == pytest.approx(1.0, abs=0.01)
    assert max(depth) < float(sim.contacts[0].thickness.max())
    ke0 = info.initial_kinetic_energy
    assert e["kinetic"] < 0.5 * ke0 and e["internal"] > 0.3 * ke0  # the plate yields
    assert COMM.allreduce(float(plate.history[:, 0].max()), op=MPI.MAX) > 0.0
    if RANK0:
        nodes = read_csv(out / "nodes_final.csv")
        assert nodes["id"].size == 13 * 13 * 3 and set(nodes["part"].tolist()) == {2}
        np.testing.assert_array_equal(np.sort(nodes["id"]), np.arange(1, 13 * 13 * 3 + 1))
        edge = (np.abs(np.abs(nodes["x"]) - 8.0) < 1e-12) | (np.abs(np.abs(nodes["y"]) - 8.0)
                                                             < 1e-12)  # fmt: skip
        assert edge.sum() == 4 * 13 * 3 - 4 * 3
        assert float(np.abs(nodes["vz"][edge]).max()) == 0.0  # clamped
        assert float(nodes["uz"].min()) < -0.1  # dented (mm)
        ms = read_csv(out / "matsum.csv")
        first = ms["t"] == 0.0
        np.testing.assert_array_equal(ms["part"][first], [1, 2])
        assert ms["mass"][first][1] == pytest.approx(info.fe_mass, rel=1e-12)
        assert ms["kinetic"][first][0] == pytest.approx(ke0, rel=1e-12)
        last = ms["t"] == ms["t"].max()
        g = read_csv(out / "glstat.csv")
        assert ms["hourglass"][last].sum() == pytest.approx(g["hourglass"][-1], rel=1e-12)
        assert ms["internal"][last].sum() == pytest.approx(g["internal"][-1], rel=1e-12)


def test_without_clamps_the_contact_conserves_the_total_momentum():
    """The contact forces are equal and opposite and the SPH pair forces antisymmetric: with
    the plate free, sum m v of particles and nodes stays at its initial value to round-off."""
    sim, _, res, _ = _coarse(None, clamped=False, end_time=0.01)
    sph, plate = sim.parts
    assert res.steps > 50
    p0 = -250.0 * COMM.allreduce(float(sph.m.sum()))
    p = sim.momentum()
    assert COMM.allreduce(float(np.abs(plate.v).max()), op=MPI.MAX) > 1.0  # the plate moves
    assert p[2] == pytest.approx(p0, rel=1e-11)
    assert np.abs(p[:2]).max() < 1e-11 * abs(p0)


# --------------------------------------------------------------------------- FE-only decks


def _bar(*, n_len=40, n_across=2, length=0.1, width=0.01, v0=10.0, e=210e9, rho=7850.0,
         t_end=60e-6, tc_top=0, wall=True, extra="", elform=1, q="1.0e-6    1.0e-6",
         vx0=0.0):  # fmt: skip
    """An elastic steel bar (SI units) of hexahedra along z, its bottom face at z = 0."""
    nx = n_across
    ids = {}
    rows = []
    for kz in range(n_len + 1):
        for j in range(nx + 1):
            for i in range(nx + 1):
                ids[i, j, kz] = len(ids) + 1
                tc = tc_top if kz == n_len else 0
                rows.append(f"{ids[i, j, kz]:8d}{i * width / nx:16.8e}{j * width / nx:16.8e}"
                            f"{kz * length / n_len:16.8e}{tc:8d}{0:8d}\n")  # fmt: skip
    els = []
    for kz in range(n_len):
        for j in range(nx):
            for i in range(nx):
                n = [ids[i, j, kz], ids[i + 1, j, kz], ids[i + 1, j + 1, kz], ids[i, j + 1, kz],
                     ids[i, j, kz + 1], ids[i + 1, j, kz + 1], ids[i + 1, j + 1, kz + 1],
                     ids[i, j + 1, kz + 1]]  # fmt: skip
                els.append(f"{len(els) + 1:8d}{1:8d}" + "".join(f"{k:8d}" for k in n) + "\n")
    wall_card = ("*RIGIDWALL_PLANAR\n         0\n       0.0       0.0       0.0       0.0       "
                 "0.0       1.0\n") if wall else ""  # fmt: skip
    text = f"""*KEYWORD
$ units: m, s, kg
*CONTROL_TERMINATION
{t_end:10.3e}
*CONTROL_BULK_VISCOSITY
    {q}
*PART
bar
         1         1         1
*SECTION_SOLID
         1{elform:10d}
*MAT_ELASTIC
         1{rho:10.4g}{e:10.4g}       0.0
*INITIAL_VELOCITY_GENERATION
         1         2       0.0{vx0:10.4g}       0.0{-v0:10.4g}
       0.0       0.0       0.0       0.0       0.0       0.0
{wall_card}{extra}*NODE
{"".join(rows)}*ELEMENT_SOLID
{"".join(els)}*END
"""
    return text, ids


def test_an_elastic_bar_rebounds_from_a_stonewall_after_2l_over_c():
    """A free bar (PR = 0, so c = sqrt(E / rho)) hitting a rigid wall at v0 stays in contact for
    2 L / c and leaves at v0 (one-dimensional wave theory). 40 one-point hexahedra along the bar:
    the contact time is resolved to a step (dt / T = 1.1 %) and the stonewall takes the kinetic
    energy of the node layer it stops (a mass fraction 1 / (2 n), 1.3 % here) plus dispersion:
    3 % bounds both. The energy balance, the wall's work included, closes within 1 %."""
    text, _ = _bar()
    sim, info = build_simulation(parse_deck(text, source="bar.k"), comm=COMM)
    (bar,) = sim.parts
    assert COMM.allreduce(bar.n_cells) == 2 * 2 * 40
    touching = []
    sim.add_callback(lambda s: touching.append((s.t, float(s.wall_forces[0][2]) > 0.0)))
    res = sim.run(info.end_time)
    mass = 7850.0 * 0.1 * 0.01**2
    assert info.fe_mass == pytest.approx(mass, rel=1e-12)
    assert info.initial_kinetic_energy == pytest.approx(0.5 * mass * 10.0**2, rel=1e-12)
    t_contact = max(t for t, on in touching if on)
    t_exact = 2 * 0.1 / math.sqrt(210e9 / 7850.0)
    assert t_contact == pytest.approx(t_exact, rel=0.03)
    assert info.end_time > 1.5 * t_exact  # the bar has left the wall
    assert sim.momentum()[2] / mass == pytest.approx(10.0, rel=0.03)
    assert res.energies["energy_ratio"] == pytest.approx(1.0, abs=0.01)
    assert res.energies["wall"] > 0.0


def test_node_conditions_land_on_the_deck_nodes_after_distribution():
    """On 1 or 2 ranks: *NODE TC 7 (top face) and an SPC set in x (two mid-height nodes) hold
    their velocity components at 0 on every rank and copy, a prescribed motion set (bottom face)
    follows SF x its curve, VAD 0 in z and VAD 2 (the slope of a displacement curve) in x; the
    other nodes keep moving."""
    extra = """*SET_NODE_LIST
        10
        37        38
*BOUNDARY_SPC_SET
        10         0         1         0         0
*SET_NODE_LIST
        11
         1         2         3         4         5         6         7         8
         9
*BOUNDARY_PRESCRIBED_MOTION_SET
        11         3         0         5       2.0
        11         1         2         6       0.5
*DEFINE_CURVE
         5
                 0.0                 0.0
              1.0e-4                10.0
*DEFINE_CURVE
         6
                 0.0                 0.0
              1.0e-4              1.0e-3
"""
    text, ids = _bar(n_len=8, wall=False, tc_top=7, extra=extra, t_end=1.0e-5, vx0=1.0)
    sim, info = build_simulation(parse_deck(text, source="bcs.k"), comm=COMM)
    (bar,) = sim.parts
    assert info.fe_parts[0].n_fixed == 9 + 2 and info.fe_parts[0].n_prescribed == 9
    res = sim.run(info.end_time)
    assert res.steps >= 10
    t_last = res.time - res.dt  # the velocities v^{n+1/2} were set at t^n
    ids_all = bar.node_ids  # owned and ghost rows of this rank
    v = bar.v
    top = ids_all > 8 * 9
    mid = np.isin(ids_all, [37, 38])
    bottom = ids_all <= 9
    ok = [
        np.all(v[top] == 0.0),
        np.all(v[mid, 0] == 0.0),
        np.allclose(v[bottom, 2], 2.0 * 10.0 * t_last / 1.0e-4, rtol=1e-12, atol=0.0),
        np.allclose(v[bottom, 0], 0.5 * 1.0e-3 / 1.0e-4, rtol=1e-12, atol=0.0),
    ]
    assert COMM.allreduce(np.array(ok, dtype=np.int64), op=MPI.SUM).tolist() == [COMM.size] * 4
    # the other nodes move (they started at (1, 0, -10)): a condition on the wrong nodes
    # would zero some of them
    free = ~(top | mid | bottom)
    assert COMM.allreduce(int(np.count_nonzero(free)), op=MPI.SUM) >= 6 * 9 - 2
    assert COMM.allreduce(bool(np.all(v[free, 0] != 0.0) and np.all(v[free, 2] != 0.0)),
                          op=MPI.LAND)  # fmt: skip
    # every deck node is owned once over the ranks
    owned = np.concatenate(COMM.allgather(bar.node_ids[: bar.n_owned]))
    np.testing.assert_array_equal(np.sort(owned), np.arange(1, len(ids) + 1))


def test_tetrahedra_from_degenerate_and_ten_node_cards():
    """A unit cube cut into 6 tetrahedra, written as degenerate hexahedra (N4 repeated) and in
    the two-line ten-node format: both give linear tetrahedra (ELFORM 10) of the cube's mass."""
    nodes = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1), (1, 1, 1)]
    node_text = "".join(f"{k + 1:8d}{x:16.1f}{y:16.1f}{z:16.1f}\n" for k, (x, y, z) in
                        enumerate(nodes))  # fmt: skip
    tets = [(1, 2, 4, 8), (1, 2, 6, 8), (1, 3, 4, 8), (1, 3, 7, 8), (1, 5, 6, 8), (1, 5, 7, 8)]
    degenerate = "".join(f"{k + 1:8d}{1:8d}" + "".join(f"{n:8d}" for n in (*t, t[3], t[3], t[3],
                         t[3])) + "\n" for k, t in enumerate(tets))  # fmt: skip
    ten = "".join(f"{k + 1:8d}{1:8d}\n" + "".join(f"{n:8d}" for n in (*t, 0, 0, 0, 0, 0, 0))
                  + "\n" for k, t in enumerate(tets))  # fmt: skip
    for cards, head in ((degenerate, "*ELEMENT_SOLID"), (ten, "*ELEMENT_SOLID (ten nodes format)")):
        text = f"""*KEYWORD
*CONTROL_TERMINATION
    1.0e-3
*PART
cube
         1         1         1
*SECTION_SOLID
         1        10
*MAT_ELASTIC
         1    1000.0     1.0e7       0.3
*NODE
{node_text}{head}
{cards}*END
"""
        sim, info = build_simulation(parse_deck(text, source="tets.k"), comm=COMM)
        (cube,) = sim.parts
        assert cube.element is ElementFormulation.TET
        assert info.n_elements == 6 and info.fe_parts[0].n_nodes == 8
        assert info.fe_mass == pytest.approx(1000.0, rel=1e-12)
        # the one-point tetrahedron's step: the smallest altitude 3 V / max face area over c
        x = np.array(nodes, dtype=float)[np.array(tets) - 1]  # (6, 4, 3)
        vol = np.abs(np.linalg.det(x[:, 1:] - x[:, :1])) / 6.0
        faces = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
        area = np.max([0.5 * np.linalg.norm(np.cross(x[:, b] - x[:, a], x[:, c] - x[:, a]),
                                            axis=1) for a, b, c in faces], axis=0)  # fmt: skip
        c = math.sqrt(1.0e7 * 0.7 / (1.3 * 0.4) / 1000.0)
        assert np.allclose(vol, 1.0 / 6.0)
        assert info.fe_parts[0].stable_dt == pytest.approx(float((3 * vol / area).min()) / c,
                                                           rel=1e-12)  # fmt: skip


# --------------------------------------------------------------------------- errors, reports


def _cube_deck(section: str, element: str = "       1       1       1       2       3       4"
               "       5       6       7       8") -> str:  # fmt: skip
    nodes = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
    node_text = "".join(f"{k + 1:8d}{x:16.1f}{y:16.1f}{z:16.1f}\n" for k, (x, y, z) in
                        enumerate(nodes))  # fmt: skip
    return f"""*KEYWORD
*CONTROL_TERMINATION
    1.0e-3
*PART
cube
         1         7         1
{section}*MAT_ELASTIC
         1    1000.0     1.0e7       0.3
*NODE
{node_text}*ELEMENT_SOLID
{element}
*END
"""


def test_a_solid_part_without_its_section_names_the_file_line_keyword_and_field(tmp_path, capsys):
    """SECID 7 is not defined: ``fenics-sph info`` exits 2 with the line of the *PART card
    that holds SECID (6) and the field; a *SECTION_SPH 7 in its place is refused at the first
    element's card (21), field PID."""
    path = _shared(tmp_path) / "nosection.k"
    if RANK0:
        path.write_text(_cube_deck(""))
    COMM.Barrier()
    assert main(["info", str(path)]) == EXIT_DECK_ERROR
    err = capsys.readouterr().err
    if RANK0:
        assert f"{path}:6: *PART: field SECID: section 7 of part 1 is not defined" in err
    with pytest.raises(KeywordError) as info:
        deck = parse_deck(_cube_deck("*SECTION_SPH\n         7\n"), source="sph_section.k")
        build_simulation(deck, comm=COMM)
    assert str(info.value) == ("sph_section.k:21: *ELEMENT_SOLID: field PID: part 1 has a "
                               "*SECTION_SPH section, not a *SECTION_SOLID")  # fmt: skip


def test_wedges_and_quadratic_tetrahedra_are_refused_with_the_element():
    wedge = "       1       1       1       2       3       3       5       6       7       7"
    deck = parse_deck(_cube_deck("*SECTION_SOLID\n         7         1\n", wedge), source="w.k")
    with pytest.raises(KeywordError, match=r"w\.k:21: \*ELEMENT_SOLID: field N1: element 1 of part "
                       r"1 is a pentahedron \(wedge\) \(6 distinct nodes"):  # fmt: skip
        build_simulation(deck, comm=COMM)
    ten = "       1       1\n       1       2       3       5       0       0       0       0" \
          "       0       0"  # fmt: skip
    text = _cube_deck("*SECTION_SOLID\n         7        16\n", ten)
    text = text.replace("*ELEMENT_SOLID\n", "*ELEMENT_SOLID (ten nodes format)\n")
    deck = parse_deck(text, source="t.k")
    with pytest.raises(
        KeywordError, match=r"t\.k:8: \*SECTION_SOLID: field ELFORM: ELFORM 16 \(quadratic"
    ):
        build_simulation(deck, comm=COMM)


def test_the_bird_strike_deck_builds_its_wing_and_reports_what_is_approximated():
    """The five shell parts share nodes: they become one shell part with one contact against
    its faces; the single-surface contact and the composite damage are reported, not run."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        deck = read_deck(BIRD)
    sim, info = build_simulation(deck, comm=COMM)
    assert info.n_particles == 701 and len(info.fe_parts) == 1 and len(sim.contacts) == 1
    issues = [str(i) for i in info.not_simulated]
    assert any("*CONTACT_AUTOMATIC_SINGLE_SURFACE_ID: this contact type is not simulated" in i
               for i in issues)  # fmt: skip


def test_a_rigid_part_is_reported_and_left_out():
    text = _cube_deck("*SECTION_SOLID\n         7         1\n").replace(
        "*MAT_ELASTIC\n         1    1000.0     1.0e7       0.3\n",
        "*MAT_RIGID\n         1    1000.0     1.0e7       0.3\n",
    )
    deck = parse_deck(text, source="rigid.k")
    with pytest.raises(KeywordError, match=r"no part can be simulated: rigid\.k:4: \*PART: part 1 "
                       r"is rigid \(\*MAT_RIGID, MID 1\)"):  # fmt: skip
        build_simulation(deck, comm=COMM)
