"""The bird-strike deck: an SPH bird (MAT_NULL + EOS_GRUNEISEN) onto a composite wing of shells.

tests/data/decks/bird_strike_composite_wing.k (ansys/example-data, see SOURCES.md there): 701 SPH
particles at 125 m/s (mm, s, tonne), 2304 ``*ELEMENT_SHELL_OFFSET_COMPOSITE`` shells in five
parts (four stiffeners and a skin that share nodes), MAT 54 and MAT 58 plies,
``*BOUNDARY_SPC_SET`` and ``*CONTACT_AUTOMATIC_NODES_TO_SURFACE_ID`` (node set of particles
against a part set of the shells). Counts, masses and areas are read off the deck text here,
independently of the keyword reader.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from pathlib import Path

from mpi4py import MPI

import numpy as np
import pytest

import fenics_sph  # noqa: F401  (imports mpi4py/dolfinx_solver first)
from fenics_sph.coupling import ShellFacesContact
from fenics_sph.deck.build import build_simulation
from fenics_sph.fem import ShellPart
from fenics_sph.keyword import read_deck
from fenics_sph.materials.laminate import ply_invariants, ply_stiffness, quasi_isotropic

COMM = MPI.COMM_WORLD
DECK = Path(__file__).parent / "data" / "decks" / "bird_strike_composite_wing.k"

#: steps of the run test (the issue asks for the first 1000; about 30 s here)
BIRD_STEPS = int(os.environ.get("FENICS_SPH_BIRD_STEPS", "1000"))
EPS = np.sqrt(np.finfo(float).eps)


# --------------------------------------------------------------------------- the deck's text


def _blocks(text: str) -> dict[str, list[list[str]]]:
    """Keyword -> list of blocks, each the data lines (comments dropped)."""
    out: dict[str, list[list[str]]] = {}
    cur: list[str] | None = None
    for line in text.splitlines():
        if line.startswith("*"):
            cur = []
            out.setdefault(line[1:].split()[0].upper(), []).append(cur)
        elif cur is not None and not line.startswith("$"):
            cur.append(line)
    return out


@pytest.fixture(scope="module")
def text_facts() -> dict:
    """Counts, masses and coordinates parsed from the deck text with fixed columns."""
    blocks = _blocks(DECK.read_text())
    nodes = {}
    for block in blocks["NODE"]:
        for ln in block:
            if ln.strip():
                nodes[int(ln[0:8])] = [float(ln[8:24]), float(ln[24:40]), float(ln[40:56])]
    sph = [ln for b in blocks["ELEMENT_SPH"] for ln in b if ln.strip()]
    sph_mass = np.array([float(ln[16:32]) for ln in sph])
    sph_pid = {int(ln[8:16]) for ln in sph}
    shells = []
    for block in blocks["ELEMENT_SHELL_OFFSET_COMPOSITE"]:
        ln = block[0]
        shells.append([int(ln[k : k + 8]) for k in range(0, 48, 8)])
    mat_ro = {}
    for b in (b for k, bs in blocks.items() if k.startswith("MAT_") for b in bs):
        mat_ro[int(b[0][0:10])] = float(b[0][10:20])
    parts = {}
    for b in blocks["PART"]:
        fields = b[1]
        parts[int(fields[0:10])] = int(fields[20:30])  # pid -> mid
    node_sets = {}
    for kw in ("SET_NODE_LIST", "SET_NODE_LIST_TITLE"):
        for b in blocks.get(kw, []):
            b = b[1:] if kw.endswith("TITLE") else b
            ids = [int(ln[k : k + 10]) for ln in b[1:] for k in range(0, 80, 10)
                   if ln[k : k + 10].strip() and int(ln[k : k + 10])]  # fmt: skip
            node_sets[int(b[0][0:10])] = ids
    (pid_bird,) = sph_pid
    ro_bird = mat_ro[parts[pid_bird]]
    return {
        "nodes": nodes,
        "n_sph": len(sph),
        "bird_mass": float(
            np.abs(sph_mass[sph_mass < 0]).sum() * ro_bird + sph_mass[sph_mass > 0].sum()
        ),
        "shells": np.array(shells, dtype=np.int64),
        "n_spc": len(node_sets[int(blocks["BOUNDARY_SPC_SET"][0][0][0:10])]),
    }


@pytest.fixture(scope="module")
def built():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        deck = read_deck(DECK)
        sim, info = build_simulation(deck, comm=COMM, output_dir=None, progress=False)
    return deck, sim, info


# --------------------------------------------------------------------------- laminate


def _rotated_qbar(q11: float, q22: float, q12: float, q66: float, theta: float) -> np.ndarray:
    """[[Qbar11, Qbar12, Qbar16], [., Qbar22, Qbar26], [., ., Qbar66]] by rotating the
    plane-stress stiffness as a 4th-order tensor, ``C'_ijkl = R_ip R_jq R_kr R_ls C_pqrs``."""
    cten = np.zeros((2, 2, 2, 2))
    cten[0, 0, 0, 0], cten[1, 1, 1, 1] = q11, q22
    cten[0, 0, 1, 1] = cten[1, 1, 0, 0] = q12
    cten[0, 1, 0, 1] = cten[0, 1, 1, 0] = cten[1, 0, 0, 1] = cten[1, 0, 1, 0] = q66
    c, s = math.cos(theta), math.sin(theta)
    r = np.array([[c, -s], [s, c]])
    cr = np.einsum("ip,jq,kr,ls,pqrs->ijkl", r, r, r, r, cten)
    v = [(0, 0), (1, 1), (0, 1)]
    return np.array([[cr[a + b] for b in v] for a in v])


def _stiffness(consts: tuple[float, ...]) -> np.ndarray:
    return np.array(ply_stiffness(*consts))


@pytest.mark.parametrize("consts", [(121000.0, 8600.0, 0.0191901, 4700.0),  # MAT 54 of the deck
                                    (61340.0, 61340.0, 0.04, 3300.0),  # MAT 58 of the deck
                                    (200.0, 200.0, 0.3, 200.0 / 2.6)])  # isotropic  # fmt: skip
def test_invariants_are_the_angle_average_of_qbar(consts):
    """U1, U4, U5 are the averages over the angle of the rotated Qbar11, Qbar12, Qbar66."""
    q = _stiffness(consts)
    # Q11 = EA / (1 - nu_ab nu_ba), nu_ab = PRBA EA / EB: check against the compliance
    ea, eb, prba, gab = consts
    comp = np.array([[1 / ea, -prba / eb], [-prba / eb, 1 / eb]])  # S12 = -nu_ba / EB... sym
    comp[0, 1] = comp[1, 0] = -prba * ea / eb / ea  # -nu_ab / EA = -nu_ba / EB
    qq = np.linalg.inv(comp)
    assert np.allclose([qq[0, 0], qq[1, 1], qq[0, 1]], q[:3], rtol=1e-12) and q[3] == gab
    theta = np.linspace(0.0, np.pi, 720, endpoint=False)  # exact for cos 2t, cos 4t
    avg = sum(_rotated_qbar(*q, t) for t in theta) / theta.size
    u1, _u2, _u3, u4, u5 = ply_invariants(*consts)
    scale = float(q.max())
    assert abs(avg[0, 0] - u1) < 1e-12 * scale and abs(avg[1, 1] - u1) < 1e-12 * scale
    assert abs(avg[0, 1] - u4) < 1e-12 * scale and abs(avg[2, 2] - u5) < 1e-12 * scale
    assert abs(avg[0, 2]) < 1e-12 * scale and abs(avg[1, 2]) < 1e-12 * scale
    e, nu = quasi_isotropic(u1, u4)
    assert abs(u5 - e / (2 * (1 + nu))) < 1e-12 * scale  # G of the isotropic laminate
    if consts[0] == consts[1] and abs(consts[3] - consts[0] / 2.6) < 1e-9:
        assert abs(e - consts[0]) < 1e-12 * consts[0] and abs(nu - 0.3) < 1e-12


def test_quasi_isotropic_stack_is_exact():
    """A [0/60/-60] stack of the deck's MAT 54 ply: A / h equals the isotropic E, nu."""
    consts = (121000.0, 8600.0, 0.0191901, 4700.0)
    q = _stiffness(consts)
    a = sum(_rotated_qbar(*q, math.radians(d)) for d in (0.0, 60.0, -60.0)) / 3.0
    u = ply_invariants(*consts)
    e, nu = quasi_isotropic(u[0], u[3])
    iso = e / (1 - nu * nu) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])
    assert np.abs(a - iso).max() < 1e-10 * q[0]


# --------------------------------------------------------------------------- the build


def test_bird_deck_builds_with_the_deck_counts(built, text_facts):
    _deck, sim, info = built
    sph = [p for p in sim.parts if hasattr(p, "ps")]
    shells = [p for p in sim.parts if isinstance(p, ShellPart)]
    assert len(sph) == 1 and len(shells) == 1  # the five shell parts share nodes: one mesh
    (shell,) = shells
    assert shell.pids == (1, 2, 3, 4, 5)
    assert info.n_particles == text_facts["n_sph"] == 701
    assert abs(info.total_mass - text_facts["bird_mass"]) < 1e-12 * text_facts["bird_mass"]
    conn = text_facts["shells"][:, 2:]
    assert info.n_elements == conn.shape[0] == 2304
    shell_nodes = np.unique(conn)
    n_nodes = COMM.allreduce(shell.n_owned, op=MPI.SUM)
    assert info.n_fe_nodes == n_nodes == shell_nodes.size
    owned = np.concatenate(COMM.allgather(shell.node_ids[: shell.n_owned]))
    assert np.array_equal(np.sort(owned), shell_nodes)
    # every node where the deck puts it
    x_deck = np.array([text_facts["nodes"][i] for i in shell.node_ids])
    assert np.abs(shell.x0 - x_deck).max() < EPS * 1500.0
    # the 48 triangles (N3 = N4) force a triangle mesh: 48 + 2 x 2256 cells
    n_tri = int((conn[:, 2] == conn[:, 3]).sum())
    assert COMM.allreduce(shell.n_cells, op=MPI.SUM) == n_tri + 2 * (conn.shape[0] - n_tri)
    # the SPC set (24 nodes, translations and rotations)
    fixed_t = np.zeros(shell.x0.shape[0], bool)
    for bc in shell.bcs:
        fixed_t[bc.nodes] = True
    fixed_r = np.zeros_like(fixed_t)
    for bc in shell.rotation_bcs:
        fixed_r[bc.nodes] = True
    n_fix = COMM.allreduce(int(fixed_t[: shell.n_owned].sum()), op=MPI.SUM)
    n_rot = COMM.allreduce(int(fixed_r[: shell.n_owned].sum()), op=MPI.SUM)
    assert n_fix == n_rot == text_facts["n_spc"] == 24
    # one contact, particles against both faces of the merged shell
    (contact,) = sim.contacts
    assert isinstance(contact, ShellFacesContact) and contact.shell is shell


def test_merged_shell_area_and_mass(built, text_facts):
    """Area of the triangle mesh = the quads' areas |d13 x d24| / 2 from the deck's nodes."""
    _deck, sim, info = built
    shell = next(p for p in sim.parts if isinstance(p, ShellPart))
    conn = text_facts["shells"][:, 2:]
    x = np.array([[text_facts["nodes"][i] for i in row] for row in conn])
    a_deck = 0.5 * np.linalg.norm(np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 1]), axis=1).sum()
    p = shell.x0[shell.cells]
    a_mesh = COMM.allreduce(
        0.5 * float(np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()),
        op=MPI.SUM,
    )
    # splitting a warped quad changes its area at second order in the warp: the deck's quads are
    # flat to round-off (the skin is developable), so the areas agree to round-off x cells
    assert abs(a_mesh - a_deck) < 1e-9 * a_deck
    # mass: sum over elements of area x sum of ply thickness x ply RO (MAT 54 7, MAT 58 8)
    deck = _deck
    ro = {7: 1.49e-9, 8: 1.42e-9}
    per = np.array([sum(t * ro[m] for m, t, _b in lay) for lay in deck.shells.layers])
    x2 = deck.nodes.coords[deck.nodes.index(deck.shells.nodes.ravel())].reshape(-1, 4, 3)
    area = 0.5 * np.linalg.norm(np.cross(x2[:, 2] - x2[:, 0], x2[:, 3] - x2[:, 1]), axis=1)
    mass = float(area @ per)
    assert abs(info.fe_mass - mass) < 1e-9 * mass


# --------------------------------------------------------------------------- the run


def _crossings(shell: ShellPart, x_old: np.ndarray, x_new: np.ndarray) -> int:
    """Particles whose straight path x_old -> x_new crosses a mid-surface triangle of this rank.

    Moller-Trumbore segment-triangle intersection on the current shell configuration, for the
    particles within 60 mm of a shell node (others cannot reach a triangle in one interval).
    """
    xs = shell.x
    # (a node outside the particles' box grown by 60 mm is farther than that from all of them)
    lo, hi = x_new.min(axis=0) - 60.0, x_new.max(axis=0) + 60.0
    near = xs[((xs >= lo) & (xs <= hi)).all(axis=1)]
    d2 = np.full(x_new.shape[0], np.inf)
    for k in range(0, near.shape[0], 512):
        d2 = np.minimum(d2, ((x_new[:, None] - near[None, k : k + 512]) ** 2).sum(-1).min(1))
    cand = np.flatnonzero(d2 < 60.0**2)
    if cand.size == 0 or shell.n_cells == 0:
        return 0
    tri = shell.cells
    if tri.shape[1] == 4:
        tri = np.concatenate([tri[:, [0, 1, 2]], tri[:, [0, 2, 3]]])
    # only the triangles within the candidates' box (+ 60 mm) can be crossed
    pts = np.concatenate([x_old[cand], x_new[cand]])
    lo, hi = pts.min(axis=0) - 60.0, pts.max(axis=0) + 60.0
    cen = xs[tri].mean(axis=1)
    tri = tri[((cen >= lo) & (cen <= hi)).all(axis=1)]
    if tri.shape[0] == 0:
        return 0
    a, b, c = xs[tri[:, 0]], xs[tri[:, 1]], xs[tri[:, 2]]
    e1, e2 = b - a, c - a
    o = x_old[cand][:, None]
    d = (x_new[cand] - x_old[cand])[:, None]
    pv = np.cross(d, e2[None])
    det = np.einsum("pij,ij->pi", pv, e1)
    ok = np.abs(det) > 1e-30
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = o - a[None]
    u = np.einsum("pij,pij->pi", tv, pv) * inv
    qv = np.cross(tv, e1[None])
    v = np.einsum("pij,pij->pi", np.broadcast_to(d, qv.shape), qv) * inv
    s = np.einsum("pij,ij->pi", qv, e2) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (s >= 0) & (s <= 1)
    return int(hit.any(axis=1).sum())


def _all_x(sph) -> np.ndarray:
    """(n_global, 3) positions of every particle by global id, on every rank (collective).

    The particles are distributed under mpiexec; the crossing and gap probes test all of
    them against each rank's own triangles.
    """
    n = sph.n_owned
    pieces = COMM.allgather((sph.ps.gid[:n], sph.x))
    gid = np.concatenate([p[0] for p in pieces])
    x = np.concatenate([p[1] for p in pieces])
    return x[np.argsort(gid)]


def test_bird_strike_first_steps(built):
    """The first BIRD_STEPS steps: stable, energy balanced, the bird hits the wing and no
    particle passes through the shell."""
    _deck, sim, info = built
    sph = next(p for p in sim.parts if hasattr(p, "ps"))
    shell = next(p for p in sim.parts if isinstance(p, ShellPart))
    # when does the bird reach the shell faces? ray along +x (its velocity) from each particle
    v0 = 125000.0  # mm/s, *INITIAL_VELOCITY_GENERATION VX
    assert np.allclose(sph.v[:, 0], v0) and np.abs(sph.v[:, 1:]).max() == 0.0
    gap = _ray_gap(shell, _all_x(sph)) - 0.5 * 25.0 - 0.5 * shell.thickness  # ITHK: half spacing
    gap = COMM.allreduce(gap, op=MPI.MIN)
    t_reach = gap / v0
    dt0 = info.dt_estimate
    assert 0.0 < t_reach < BIRD_STEPS * dt0, "the bird must reach the wing within the run"
    state = {"x": _all_x(sph), "cross": 0, "ratio": [], "fmax": 0.0}
    e_kin0 = sim.kinetic_energy()

    def probe(s):
        if s.step_count % 10:
            return
        x = _all_x(sph)
        state["cross"] += _crossings(shell, state["x"], x)
        state["x"] = x
        state["ratio"].append(s.energies()["energy_ratio"])

    sim.add_callback(probe)
    tic = time.perf_counter()
    summary = sim.run(1.0, max_steps=BIRD_STEPS)
    wall = time.perf_counter() - tic
    crossings = COMM.allreduce(state["cross"], op=MPI.SUM)
    e = summary.energies
    ratios = np.array(state["ratio"])
    if COMM.rank == 0:
        print(
            f"\nbird: {summary.steps} steps to t = {summary.time:.4g} s (reach at "
            f"{t_reach:.3g} s), energy ratio {ratios.min():.5f}..{ratios.max():.5f}, "
            f"kinetic {e['kinetic']:.5g} of {e_kin0:.5g}, internal {e['internal']:.4g}, "
            f"contact {e['contact']:.4g}, viscous {e['viscous']:.4g}, crossings {crossings}, "
            f"{wall:.1f} s wall with the probe"
        )
    assert summary.steps == BIRD_STEPS
    assert np.isfinite(sph.x).all() and np.isfinite(shell.x).all()
    # the bird did hit: the shell took energy (internal + kinetic of the shell)
    e_shell = COMM.allreduce(shell.kinetic_energy(), op=MPI.SUM) + e["internal"]
    assert e_shell > 1e-3 * e_kin0 and e["contact"] > 0.0
    # energy balance: total / (initial + external work); central differences with penalty
    # contact drift by O(1e-4) here (3e-4 measured over 1000 steps): a 1 % bound
    assert np.abs(ratios - 1.0).max() < 0.01
    assert crossings == 0


def _ray_gap(shell: ShellPart, x: np.ndarray) -> float:
    """Smallest distance along +x from a particle to a mid-surface triangle of this rank."""
    tri = shell.cells
    if tri.shape[0] == 0:
        return math.inf
    xs = shell.x0
    a, b, c = xs[tri[:, 0]], xs[tri[:, 1]], xs[tri[:, 2]]
    e1, e2 = b - a, c - a
    d = np.array([1.0, 0.0, 0.0])
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", pv, e1)
    ok = np.abs(det) > 1e-30
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = x[:, None] - a[None]
    u = np.einsum("pij,ij->pi", tv, pv) * inv
    qv = np.cross(tv, e1[None])
    v = (qv @ d) * inv
    s = np.einsum("pij,ij->pi", qv, e2) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (s > 0)
    return float(np.where(hit, s, np.inf).min())


# --------------------------------------------------------------------------- merging rules


def _plate_deck(nip2: int = 2, t2: str = "       1.0       1.0       1.0       1.0") -> str:
    """Two elastic shell parts sharing the nodes x = 1 of a 2 x 1 strip of unit quads."""
    nodes = [(1, 0, 0), (2, 1, 0), (3, 2, 0), (4, 0, 1), (5, 1, 1), (6, 2, 1)]
    lines = ["*KEYWORD", "*NODE"]
    lines += [f"{i:8d}{x:16.1f}{y:16.1f}{0.0:16.1f}" for i, x, y in nodes]
    lines += ["*ELEMENT_SHELL", f"{1:8d}{1:8d}{1:8d}{2:8d}{5:8d}{4:8d}",
              f"{2:8d}{2:8d}{2:8d}{3:8d}{6:8d}{5:8d}"]  # fmt: skip
    lines += ["*PART", "plate a", "         1         1         1",
              "*PART", "plate b", "         2         2         1",
              "*SECTION_SHELL", "         1         2    0.8333         2",
              "       2.0       2.0       2.0       2.0",
              "*SECTION_SHELL", f"         2         2    0.8333{nip2:10d}", t2,
              "*MAT_ELASTIC", "         1    7.8e-9  210000.0       0.3",
              "*END"]  # fmt: skip
    return "\n".join(lines) + "\n"


def _build(text: str):
    from fenics_sph.keyword import parse_deck

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        deck = parse_deck(text, source="plate.k")
        return build_simulation(deck, comm=COMM, output_dir=None, end_time=1e-3, progress=False)


def test_shell_parts_sharing_nodes_merge_with_the_mean_thickness():
    """Parts 1 (T1..T4 = 2) and 2 (T1..T4 = 1, 3, 1, 3: mean 2) share two nodes: one mesh."""
    sim, info = _build(_plate_deck(t2="       1.0       3.0       1.0       3.0"))
    (shell,) = sim.parts
    assert shell.pids == (1, 2) and abs(shell.thickness - 2.0) < EPS
    assert info.n_fe_nodes == 6 and info.n_elements == 2
    assert abs(info.fe_mass - 7.8e-9 * 2.0 * 2.0) < EPS * 7.8e-9 * 4.0  # rho t A
    assert shell.young == pytest.approx(210000.0, rel=EPS)  # MAT 1 as a one-ply laminate
    assert any("T1..T4 1, 3, 1, 3 differ: their mean 2" in str(i) for i in info.not_simulated)


def test_shell_parts_that_differ_are_not_merged_and_reported():
    sim, info = _build(_plate_deck(nip2=3))
    assert sorted(p.pids for p in sim.parts) == [(1,), (2,)]
    assert any("share nodes but differ in NIP" in str(i) for i in info.not_simulated)
    # the mean thickness of part 2 (T1..T4 all 1): t 1; of part 1: t 2; both masses rho t A
    assert abs(info.fe_mass - 7.8e-9 * 3.0) < EPS * 7.8e-9 * 3.0
