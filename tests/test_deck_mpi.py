"""Keyword-deck runs with the particles distributed over MPI ranks: the same results on 1 and 2.

The deck is the shipped projectile-plate deck's generator at a coarse resolution with the
sphere split into two SPH parts (1: the lower half, 3: the upper half, another yield stress
and a sideways velocity), the contact's slaves part 1 only (a subset of the SPH part), and a
rigid wall whose slave node set holds the particles with x + y > 0 of both parts. Run as a script
(``python tests/test_deck_mpi.py OUT``, under ``mpiexec`` or not) it builds and runs the deck
with ``build_simulation`` on COMM_WORLD, writes glstat.csv, matsum.csv and particles_final.csv
into OUT and, in OUT/ranks.json, what each rank owned and whether the slave masks followed the
particles. The serial test runs it in-process and on 2 ranks in a subprocess and compares.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

from mpi4py import MPI

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
GENERATOR = ROOT / "demos" / "decks" / "make_projectile_plate.py"
END_TIME = 0.01  # ms: about 110 steps; the wall and the contact both act by then
SIGY3 = 800.0  # MPa, yield stress of part 3 (part 1: 1200)
VX3 = 40.0  # mm/ms (= m/s), sideways velocity of part 3, towards the wall at x_max + GAP
GAP = 0.05  # mm


def _generator():
    spec = importlib.util.spec_from_file_location("make_projectile_plate", GENERATOR)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def deck_text() -> str:
    """The two-part projectile deck with a subset wall and a subset contact."""
    args = argparse.Namespace(radius=2.5, dx_sph=0.625, velocity=250.0, gap=0.05, width=16.0,
                              thick=3.0, cells=8, layers=2, end_time=END_TIME, qm=1.0)  # fmt: skip
    text = _generator().deck_text(args)
    lines = text.splitlines()
    # particle positions from *NODE (ids from 100001), then part 3 = the upper half
    start = lines.index("*NODE") + 2
    xyz = {}
    for ln in lines[start:]:
        if ln.startswith("*"):
            break
        nid = int(ln[:8])
        if nid >= 100001:
            xyz[nid] = (float(ln[8:24]), float(ln[24:40]), float(ln[40:56]))
    x = np.array(list(xyz.values()))
    zc = 0.5 * (x[:, 2].min() + x[:, 2].max())
    upper = {nid for nid, p in xyz.items() if p[2] > zc}
    k = lines.index("*ELEMENT_SPH") + 2
    while not lines[k].startswith("*"):
        nid = int(lines[k][:8])
        if nid in upper:
            lines[k] = lines[k][:8] + f"{3:8d}" + lines[k][16:]
        k += 1
    slaves = sorted(nid for nid, p in xyz.items() if p[0] + p[1] > 0.0)  # across any cut
    wall_x = float(x[:, 0].max()) + GAP
    extra = [
        "*PART",
        "upper half (SPH, softer steel)",
        "         3         1         3         0         0         0         0         0",
        "*MAT_PLASTIC_KINEMATIC",
        f"         3   0.00785  210000.0       0.3{SIGY3:10.1f}    2100.0       1.0",
        "       0.0       0.0       0.0       0.0",
        "*INITIAL_VELOCITY_GENERATION",
        f"         3         2       0.0{VX3:10.1f}       0.0    -250.0         0         0",
        "       0.0       0.0       0.0       0.0       0.0       0.0         0         0",
        "*SET_NODE_LIST",
        "         7       0.0       0.0       0.0       0.0MECH",
    ]
    extra += ["".join(f"{i:10d}" for i in slaves[j : j + 8]) for j in range(0, len(slaves), 8)]
    extra += [
        "*RIGIDWALL_PLANAR",
        "         7",
        f"{wall_x:10.4f}       0.0       0.0{wall_x - 1.0:10.4f}       0.0       0.0       0.0",
    ]
    end = lines.index("*END")
    return "\n".join(lines[:end] + extra + lines[end:]) + "\n"


def run_deck(out: Path, comm: MPI.Comm) -> dict:
    """Build and run the deck on ``comm``; what this rank owned (collective)."""
    import warnings

    from fenics_sph.deck.build import SubsetWall, build_simulation
    from fenics_sph.keyword import parse_deck

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        deck = parse_deck(deck_text(), source="two_parts.k")
    sim, info = build_simulation(deck, comm=comm, output_dir=out)
    sph = sim.parts[0]
    n0 = sph.n_owned
    res = sim.run(info.end_time)
    (wall,) = sim.walls
    assert isinstance(wall, SubsetWall)
    n = sph.n_owned
    gid = sph.ps.gid[:n]
    part = sph.ps.part[:n]
    wall_ids = np.asarray(deck.node_sets[7].ids)
    (contact,) = sim.contacts
    return {
        "n_global": info.n_particles,
        "n_initial": n0,
        "n_final": n,
        "n_migrated": sph.n_migrated,
        "steps": res.steps,
        "wall_energy": res.energies["wall"],
        "contact_force": float(np.linalg.norm(contact.force)),
        # the masks still name the deck's slaves after migration and reordering
        "wall_mask_ok": bool(np.array_equal(wall.slaves["sph"], np.isin(gid, wall_ids))),
        "contact_mask_ok": bool(np.array_equal(contact.slave._mask, part == 1)),
        "n_wall_slaves": int(wall.slaves["sph"].sum()),
    }


def _script(out: str) -> None:
    import numba

    numba.set_num_threads(1)
    world = MPI.COMM_WORLD
    path = Path(world.bcast(out, root=0))
    mine = run_deck(path, world)
    ranks = world.gather(mine, root=0)
    if world.rank == 0:
        (path / "ranks.json").write_text(json.dumps(ranks))


def _columns(path: Path) -> dict[str, np.ndarray]:
    from fenics_sph.io.history import read_csv

    return read_csv(path)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |b| (the largest deviation relative to the column's scale)."""
    scale = float(np.max(np.abs(b))) if b.size else 0.0
    return float(np.max(np.abs(a - b))) / scale if scale > 0.0 else float(np.max(np.abs(a)))


@pytest.mark.serial
def test_a_deck_on_two_ranks_gives_the_serial_energies_part_sums_and_particles(tmp_path):
    """Two SPH parts, a wall on a slave set and a contact on part 1 only: glstat.csv,
    matsum.csv (per part) and particles_final.csv of 2 ranks equal the serial ones to 1e-10
    of each column's scale; each rank owned a share of the particles, some migrated, and the
    wall's and contact's slave masks followed them."""
    serial = tmp_path / "serial"
    (ref,) = [run_deck(serial, MPI.COMM_WORLD)]
    two = tmp_path / "two"
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="passive")
    cmd = [str(Path(sys.executable).parent / "mpiexec"), "-n", "2", sys.executable,
           "-m", "mpi4py", str(Path(__file__).resolve()), str(two)]  # fmt: skip
    subprocess.run(cmd, check=True, cwd=ROOT, env=env, timeout=600)
    ranks = json.loads((two / "ranks.json").read_text())

    # the run did what the test is about: both slave subsets acted
    assert ref["wall_energy"] > 0.0 and ref["contact_force"] > 0.0
    assert ref["wall_mask_ok"] and ref["contact_mask_ok"]
    n = ref["n_global"]
    assert ref["n_initial"] == ref["n_final"] == n
    # distributed: every rank owns a share, none is lost or duplicated, some moved ranks
    assert [r["n_global"] for r in ranks] == [n, n]
    assert all(0 < r["n_initial"] < n and 0 < r["n_final"] < n for r in ranks)
    assert sum(r["n_final"] for r in ranks) == n
    assert sum(r["n_migrated"] for r in ranks) > 0
    assert all(r["wall_mask_ok"] and r["contact_mask_ok"] for r in ranks)
    assert sum(r["n_wall_slaves"] for r in ranks) == ref["n_wall_slaves"]
    assert ranks[0]["steps"] == ref["steps"]

    g1, g2 = _columns(serial / "glstat.csv"), _columns(two / "glstat.csv")
    assert g1.keys() == g2.keys() and g1["t"].shape == g2["t"].shape
    for k in g1:
        assert _rel(g2[k], g1[k]) < 1e-10, ("glstat", k, _rel(g2[k], g1[k]))
    m1, m2 = _columns(serial / "matsum.csv"), _columns(two / "matsum.csv")
    assert m1.keys() == m2.keys()
    np.testing.assert_array_equal(m2["part"], m1["part"])
    assert set(m1["part"].tolist()) == {1, 2, 3}
    momentum = ("x_momentum", "y_momentum", "z_momentum")
    for pid in (1, 2, 3):
        rows = m1["part"] == pid
        for k in m1.keys() - set(momentum):
            assert _rel(m2[k][rows], m1[k][rows]) < 1e-10, ("matsum", pid, k)
        # momentum against the part's largest component (a zero one is round-off noise)
        mom1 = np.stack([m1[k][rows] for k in momentum])
        mom2 = np.stack([m2[k][rows] for k in momentum])
        assert np.max(np.abs(mom2 - mom1)) < 1e-10 * np.max(np.abs(mom1)), ("momentum", pid)
    p1, p2 = _columns(serial / "particles_final.csv"), _columns(two / "particles_final.csv")
    assert p1.keys() == p2.keys()
    np.testing.assert_array_equal(p1["id"], np.sort(p1["id"]))  # in global id order
    np.testing.assert_array_equal(p2["id"], p1["id"])
    np.testing.assert_array_equal(p2["part"], p1["part"])
    assert set(p1["part"].tolist()) == {1, 3} and p1["id"].size == n
    for k in p1:
        assert _rel(p2[k], p1[k]) < 1e-10, ("particles_final", k, _rel(p2[k], p1[k]))


if __name__ == "__main__":
    _script(sys.argv[1])
