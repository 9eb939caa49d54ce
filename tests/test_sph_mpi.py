"""Distributed SPH parts (particles over MPI ranks): the same answer on 1, 2 and 3 ranks.

Run as a script (``python tests/test_sph_mpi.py STEPS OUT_PREFIX CASE...``, under ``mpiexec``
or not) it advances small Taylor bars and dam breaks with their particles distributed over
COMM_WORLD (or on COMM_SELF on one rank) and writes each final state by global id; a serial
test below runs it on 3 ranks in one subprocess and compares with the serial states, and under
the suite's ``mpiexec -n 2`` the same cases run in the test's own processes.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.coupling.walls import RigidWall
from fenics_sph.materials.eos import Tait
from fenics_sph.materials.strength import Material, Null, PlasticKinematic
from fenics_sph.simulation import Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.distributed import rcb
from fenics_sph.sph.generators import box, cylinder
from fenics_sph.sph.options import ArtificialViscosity
from fenics_sph.sph.part import SPHPart
from fenics_sph.sph.symmetry import SymmetryPlane

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ("x", "v", "rho", "e", "p", "h", "s", "eps_p")


def taylor_bar(comm: MPI.Comm, dx: float = 0.8e-3, form: Formulation = Formulation.GATHER):
    """Quarter copper Taylor bar (two symmetry planes, a stonewall), LAW3 plasticity."""
    rod = cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 3.2e-3, 32.4e-3, dx=dx, density=8930.0,
                   exact_mass=True, velocity=(0.0, 0.0, -227.0))  # fmt: skip
    rod = rod.subset(np.flatnonzero((rod.x[:, 0] > 0.0) & (rod.x[:, 1] > 0.0)))
    planes = (SymmetryPlane((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
              SymmetryPlane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0)))  # fmt: skip
    copper = Material(PlasticKinematic(8930.0, e=117e9, pr=0.35, sigy=0.4e9, etan=0.1e9,
                                       beta=1.0))  # fmt: skip
    part = SPHPart(rod, copper, formulation=form, viscosity=ArtificialViscosity(1.0, 2.0),
                   symmetry_planes=planes, name="rod", comm=comm)  # fmt: skip
    sim = Simulation([part], comm=comm, walls=[RigidWall((0, 0, 0), (0, 0, 1))],
                     progress=False)  # fmt: skip
    return part, sim


def dam_break(comm: MPI.Comm, a: float = 0.25, dx: float = 0.25 / 16):
    """2D water column (Tait EOS, gravity) in a tank of three mirror walls."""
    g, rho0 = 9.81, 1000.0
    column = box((0.0, 0.0), (a, 2.0 * a), dx=dx, density=rho0)
    c0 = 10.0 * np.sqrt(2.0 * g * a)
    b = rho0 * c0**2 / 7.0
    column.rho[:] = rho0 * (1.0 + rho0 * g * (2.0 * a - column.x[:, 1]) / b) ** (1.0 / 7.0)
    planes = (SymmetryPlane((0.0, 0.0), (0.0, 1.0)), SymmetryPlane((0.0, 0.0), (1.0, 0.0)),
              SymmetryPlane((5.0 * a, 0.0), (-1.0, 0.0)))  # fmt: skip
    part = SPHPart(column, Material(Null(rho0, mu=0.0, pc=-np.inf), Tait(rho0, c0=c0, gamma=7.0)),
                   viscosity=ArtificialViscosity(0.1, 0.0), symmetry_planes=planes,
                   name="water", comm=comm)  # fmt: skip
    sim = Simulation([part], comm=comm, gravity=(0.0, -g), progress=False)
    return part, sim


CASES = {"taylor": taylor_bar, "dam": dam_break}


def gathered_state(part: SPHPart) -> dict[str, np.ndarray]:
    """The owned state of all ranks, sorted by global id, on every rank (collective)."""
    ps, n = part.ps, part.n_owned
    local = {k: getattr(ps, k)[:n] for k in (*FIELDS, "m", "gid", "active")}
    comm = part.comm
    pieces = comm.allgather(local) if part.distributed else [local]
    out = {k: np.concatenate([p[k] for p in pieces]) for k in local}
    order = np.argsort(out["gid"], kind="stable")
    return {k: v[order] for k, v in out.items()}


def _final_state(case: str, steps: int, comm: MPI.Comm) -> dict[str, np.ndarray]:
    """The state of ``case`` after ``steps`` on ``comm``, by global id, on every rank."""
    part, sim = CASES[case](comm)
    for _ in range(steps):
        sim.step()
    state = gathered_state(part)
    e = sim.energies()
    state["energies"] = np.array([e["kinetic"], e["internal"], e["total"]])
    state["momentum"] = sim.momentum()
    state["t"] = np.array(sim.t)
    return state


def _script(steps: int, prefix: str, cases: list[str]) -> None:
    """Run ``cases`` on COMM_WORLD (COMM_SELF alone) and save each as ``PREFIX_CASE.npz``."""
    import numba

    numba.set_num_threads(1)
    world = MPI.COMM_WORLD
    for case in cases:
        state = _final_state(case, steps, world if world.size > 1 else MPI.COMM_SELF)
        if world.rank == 0:
            np.savez(f"{prefix}_{case}.npz", **state)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |b| (the largest deviation relative to the field's scale)."""
    scale = float(np.max(np.abs(b))) if b.size else 0.0
    return float(np.max(np.abs(a - b))) / scale if scale > 0.0 else float(np.max(np.abs(a)))


# --- 1, 2 and 3 ranks give the same state ---------------------------------------------------
def _assert_same_state(got: dict[str, np.ndarray], ref: dict[str, np.ndarray], what: str) -> None:
    """The distributed state ``got`` equals the serial ``ref`` to 1e-10 (ids, fields, sums)."""
    np.testing.assert_array_equal(got["gid"], ref["gid"])  # none lost, none duplicated
    np.testing.assert_array_equal(got["active"], ref["active"])
    assert float(got["t"]) == pytest.approx(float(ref["t"]), rel=1e-12)
    for k in FIELDS:
        assert _rel(got[k], ref[k]) < 1e-10, (what, k, _rel(got[k], ref[k]))
    assert _rel(got["energies"], ref["energies"]) < 1e-10, what
    # momentum against the sum of |m v| (its components may cancel)
    scale = float(np.sum(ref["m"] * np.linalg.norm(ref["v"], axis=1)))
    assert np.max(np.abs(got["momentum"] - ref["momentum"])) < 1e-10 * scale, what


@pytest.mark.serial
def test_three_ranks_agree_after_200_steps(tmp_path: Path) -> None:
    """Both cases after 200 steps on 3 ranks (an odd count: uneven cuts) equal the serial
    (COMM_SELF) state to 1e-10. One ``mpiexec`` runs both cases (a process start and its
    imports cost more than these small runs); two ranks are the suite's MPI pass, below."""
    refs = {case: _final_state(case, 200, MPI.COMM_SELF) for case in CASES}
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="passive")
    prefix = str(tmp_path / "ranks3")
    cmd = [str(Path(sys.executable).parent / "mpiexec"), "-n", "3", sys.executable,
           str(Path(__file__).resolve()), "200", prefix, *CASES]  # fmt: skip
    subprocess.run(cmd, check=True, cwd=ROOT, env=env, timeout=600)
    for case, ref in refs.items():
        _assert_same_state(dict(np.load(f"{prefix}_{case}.npz")), ref, f"{case}, 3 ranks")


@pytest.mark.skipif(MPI.COMM_WORLD.size == 1, reason="needs mpiexec -n 2 or more")
@pytest.mark.parametrize("case", list(CASES))
def test_ranks_agree_after_200_steps(case: str) -> None:
    """The state after 200 steps on the run's ranks equals the serial (COMM_SELF) one to
    1e-10 (each rank also runs the serial case)."""
    ref = _final_state(case, 200, MPI.COMM_SELF)
    got = _final_state(case, 200, MPI.COMM_WORLD)
    _assert_same_state(got, ref, f"{case}, {MPI.COMM_WORLD.size} ranks")


# --- in-process tests under the suite's mpiexec -n 2 -----------------------------------------
WORLD = MPI.COMM_WORLD
multi_rank = pytest.mark.skipif(WORLD.size == 1, reason="needs mpiexec -n 2 or more")


@multi_rank
def test_rcb_balances_weights() -> None:
    """Weighted RCB: every rank's box holds 1/P of the weight (to one point's weight)."""
    rng = np.random.default_rng(7 + WORLD.rank)
    x = rng.random((2000, 3)) * np.array([3.0, 1.0, 0.5])
    w = 1.0 + rng.random(2000)
    tree = rcb(x, w, WORLD)
    own = tree.owners(x)
    inside = np.all((x >= tree.lo[own]) & (x < tree.hi[own]), axis=1)
    assert WORLD.allreduce(int(np.count_nonzero(~inside)), op=MPI.SUM) == 0
    wr = np.bincount(own, weights=w, minlength=WORLD.size)
    wr = WORLD.allreduce(wr, op=MPI.SUM)
    target = wr.sum() / WORLD.size
    assert np.abs(wr - target).max() <= 2.0 * WORLD.allreduce(float(w.max()), op=MPI.MAX)
    # the boxes tile space: the first cut is along the longest axis
    assert tree.axis[0] == 0


@multi_rank
def test_rcb_keeps_its_cut_axes_while_extents_are_comparable() -> None:
    """A ball stretched a little along y after a balance along x: afresh the cut flips to y and
    about half the points change rank; with the previous tree it stays along x and the points
    stay where they were (the stretch is symmetric), until y is twice as long."""
    rng = np.random.default_rng(3 + WORLD.rank)
    p = rng.standard_normal((3000, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    x = p * rng.random((3000, 1)) ** (1.0 / 3.0) * np.array([1.02, 1.0, 0.98])
    w = np.ones(3000)
    tree = rcb(x, w, WORLD)
    assert tree.axis[0] == 0
    y = x * np.array([1.0, 1.1, 1.0])
    fresh = rcb(y, w, WORLD)
    kept = rcb(y, w, WORLD, previous=tree)
    assert fresh.axis[0] == 1 and kept.axis[0] == 0
    moved = WORLD.allreduce(int(np.count_nonzero(kept.owners(y) != tree.owners(x))), op=MPI.SUM)
    flipped = WORLD.allreduce(int(np.count_nonzero(fresh.owners(y) != tree.owners(x))), op=MPI.SUM)
    total = 3000 * WORLD.size
    assert moved <= 0.02 * total and flipped >= 0.3 * total
    wr = WORLD.allreduce(np.bincount(kept.owners(y), minlength=WORLD.size), op=MPI.SUM)
    assert np.abs(wr - total / WORLD.size).max() <= 2  # still balanced
    far = rcb(x * np.array([1.0, 2.2, 1.0]), w, WORLD, previous=tree)
    assert far.axis[0] == 1


@multi_rank
def test_migration_keeps_every_particle(tmp_path: Path) -> None:
    """Dam break with a deactivating box: every global id once on one rank after every step."""
    from fenics_sph.io.history import read_csv
    from fenics_sph.simulation import Output
    from fenics_sph.sph.part import Box

    g, rho0, a, dx = 9.81, 1000.0, 0.25, 0.25 / 12
    column = box((0.0, 0.0), (a, 2.0 * a), dx=dx, density=rho0)
    n_all = column.n
    c0 = 10.0 * np.sqrt(2.0 * g * a)
    planes = (SymmetryPlane((0.0, 0.0), (0.0, 1.0)), SymmetryPlane((0.0, 0.0), (1.0, 0.0)))
    # the top row starts outside the box: deactivated at the first step, still counted
    part = SPHPart(column, Material(Null(rho0, mu=0.0, pc=-np.inf), Tait(rho0, c0=c0, gamma=7.0)),
                   viscosity=ArtificialViscosity(0.1, 0.0), symmetry_planes=planes,
                   box=Box((-1.0, -1.0), (2.0, 2.0 * a - dx)), name="water",
                   comm=WORLD, rebalance_every=40)  # fmt: skip
    out = Path(WORLD.bcast(str(tmp_path), root=0)) / "out"
    sim = Simulation([part], comm=WORLD, gravity=(0.0, -g), progress=False,
                     output=Output(out, dt_out=0.02, plot=False))  # fmt: skip
    bad: list[str] = []
    n_inactive: list[int] = []

    def check(s: Simulation) -> None:
        gids = np.concatenate(WORLD.allgather(part.ps.gid[: part.n_owned]))
        if gids.size != n_all or np.unique(gids).size != n_all:
            bad.append(f"step {s.step_count}: {gids.size} ids, {np.unique(gids).size} unique")
        n_inactive.append(WORLD.allreduce(int(np.count_nonzero(~part.active)), op=MPI.SUM))

    sim.add_callback(check)
    summary = sim.run(1.0, max_steps=150)
    assert not bad, bad[:3]
    n_row = int(np.count_nonzero(column.x[:, 1] > 2.0 * a - dx))
    assert n_row > 0 and n_inactive[-1] == n_row and min(n_inactive) == n_row
    assert WORLD.allreduce(part.n_migrated, op=MPI.SUM) > 0  # the flow crossed the cuts
    assert part.n_owned > 0
    assert part.n_rebalances >= 2  # every 40 steps (and whenever the load is uneven)
    # one ParaView series of pieces from all ranks, one CSV with every particle once
    final = read_csv(summary.files["particles_final_water"])
    assert np.array_equal(np.sort(final["id"]), np.arange(n_all))
    pvtu = sorted(out.glob("particles_water_*.pvtu"))
    assert pvtu and len(sorted(out.glob("particles_water_*_p*.vtu"))) == WORLD.size * len(pvtu)


def _taylor_pair(steps: int):
    # renormalised and averaged: the C matrices travel with the ghosts, momentum is exact
    form = Formulation.RENORMALIZED_AVERAGED
    dist, sim_d = taylor_bar(WORLD, form=form)
    ref, sim_r = taylor_bar(MPI.COMM_SELF, form=form)
    for _ in range(steps):
        sim_d.step()
        sim_r.step()
    return dist, sim_d, ref, sim_r


@multi_rank
def test_conservation_matches_serial() -> None:
    """Distributed Taylor bar: mass, momentum, energies and each particle equal COMM_SELF's."""
    dist, sim_d, ref, sim_r = _taylor_pair(120)
    # momentum of the quarter bar: the stonewall and the mirror planes change it, but both runs
    # see the same change
    assert dist.total_mass() == pytest.approx(ref.total_mass(), rel=1e-14)
    pm = float(np.sum(ref.m * np.linalg.norm(ref.v, axis=1)))
    assert np.abs(sim_d.momentum() - sim_r.momentum()).max() < 1e-10 * pm
    ed, er = sim_d.energies(), sim_r.energies()
    assert er["wall"] > 0.0 and er["plastic"] > 0.0
    for k in ("kinetic", "internal", "wall", "plastic", "viscous", "total"):
        assert ed[k] == pytest.approx(er[k], rel=1e-10, abs=1e-10 * er["total"]), k
    # every rank's owned particles equal the serial ones of the same global id
    # (both parts store their particles in cell order: look the ids up through a sort)
    rgid = ref.ps.gid[: ref.n_owned]
    order = np.argsort(rgid)
    idx = order[np.searchsorted(rgid, dist.ps.gid[: dist.n_owned], sorter=order)]
    scale = np.abs(ref.x).max()
    assert np.abs(dist.x - ref.x[idx]).max() <= 1e-10 * scale
    assert WORLD.allreduce(dist.n_owned, op=MPI.SUM) == ref.n_owned


@multi_rank
def test_contact_with_distributed_particles() -> None:
    """Sphere of particles on a distributed brick block: forces as with a COMM_SELF sphere."""
    import dolfinx

    from fenics_sph.coupling.contact import NodesToSurfaceContact
    from fenics_sph.fem import SolidPart
    from fenics_sph.materials.strength import Elastic
    from fenics_sph.sph.generators import sphere

    rho, e, nu, dx = 7800.0, 2.0e11, 0.3, 1.0e-3

    def run(comm: MPI.Comm) -> tuple[np.ndarray, Simulation]:
        msh = dolfinx.mesh.create_box(WORLD, [[-0.015, -0.015, -0.006], [0.015, 0.015, 0.0]],
                                      [6, 6, 2], dolfinx.mesh.CellType.hexahedron)  # fmt: skip
        block = SolidPart(msh, Elastic(rho, e=e, pr=nu), name="block")
        ps = sphere([0.0, 0.0, 0.0], 3.0 * dx, dx=dx, density=rho, velocity=[0.0, 0.0, -5.0])
        ps.x[:, 2] += -ps.x[:, 2].min() + 0.5 * dx + 2e-6
        ball = SPHPart(ps, Material(Elastic(rho, e=e, pr=nu)),
                       formulation=Formulation.AVERAGED, comm=comm)  # fmt: skip
        contact = NodesToSurfaceContact(ball, block)
        sim = Simulation([ball, block], comm=WORLD, contacts=[contact], progress=False)
        fz = []
        sim.add_callback(lambda s: fz.append(float(contact.force[2])))
        sim.run(20e-6)
        return np.array(fz), sim

    fz_d, sim_d = run(WORLD)
    fz_r, sim_r = run(MPI.COMM_SELF)
    assert fz_r.max() > 0.0 and fz_d.shape == fz_r.shape
    assert np.abs(fz_d - fz_r).max() < 1e-10 * fz_r.max()
    p0 = np.abs(sim_r.momentum()).max()
    assert np.abs(sim_d.momentum() - sim_r.momentum()).max() < 1e-10 * max(p0, 1e-30)
    assert sim_d.energies()["contact"] == pytest.approx(sim_r.energies()["contact"], rel=1e-10)


if __name__ == "__main__":
    _script(int(sys.argv[1]), sys.argv[2], sys.argv[3:])
