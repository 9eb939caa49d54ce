"""Cell-ordered particle storage: the same physics in another memory order.

An SPH part stores its owned particles in Morton order of cells at every neighbour-list build
(``reorder=True``, the default). The state of a run with it, matched by global id, must equal a
run without it to round-off (only the summation order of the pair sums differs), for a fluid
with mirror walls and for an elastic solid (stress and its history permuted with the
particles); the rows must really be permuted, and the output names each particle by its id.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.materials.eos import Tait
from fenics_sph.materials.strength import Elastic, Material, Null
from fenics_sph.simulation import Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.options import ArtificialViscosity
from fenics_sph.sph.part import SPHPart
from fenics_sph.sph.symmetry import SymmetryPlane

FIELDS = ("x", "v", "rho", "e", "p", "h", "s")


def _fluid(reorder: bool) -> tuple[SPHPart, tuple[float, ...]]:
    """A 2D water column of 32 x 48 particles falling in a box of mirror walls."""
    ps = box((0.0, 0.0), (0.4, 0.6), dx=0.0125, density=1000.0, cslh=1.3)
    ps.v[:, 0] = 0.5 * np.sin(7.0 * ps.x[:, 1])  # shear: the particles mix and lists rebuild
    mat = Material(Null(1000.0, pc=-np.inf), Tait(1000.0, c0=30.0))
    planes = (
        SymmetryPlane((0.0, 0.0), (1.0, 0.0)),
        SymmetryPlane((1.0, 0.0), (-1.0, 0.0)),
        SymmetryPlane((0.0, 0.0), (0.0, 1.0)),
    )
    part = SPHPart(ps, mat, viscosity=ArtificialViscosity(0.1, 0.0), symmetry_planes=planes,
                   reorder=reorder)  # fmt: skip
    return part, (0.0, -9.81)


def _solid(reorder: bool) -> tuple[SPHPart, None]:
    """A 3D elastic block of 8^3 averaged particles with a smooth velocity field."""
    ps = box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), dx=0.125, density=1000.0, cslh=1.3)
    x = ps.x
    ps.v[:] = 2.0 * np.c_[np.sin(np.pi * x[:, 1]), np.sin(np.pi * x[:, 2]), np.sin(np.pi * x[:, 0])]
    mat = Material(Elastic(1000.0, e=1.0e6, pr=0.3))
    part = SPHPart(ps, mat, formulation=Formulation.AVERAGED,
                   viscosity=ArtificialViscosity(1.0, 1.0), reorder=reorder)  # fmt: skip
    return part, None


def _run(make, reorder: bool, steps: int) -> tuple[SPHPart, dict[str, np.ndarray]]:
    part, g = make(reorder)
    sim = Simulation([part], comm=MPI.COMM_SELF, gravity=g, progress=False)
    sim.run(1e9, max_steps=steps)
    n = part.n_owned
    order = np.argsort(part.ps.gid[:n])  # rows by global id
    out = {k: np.array(getattr(part.ps, k)[:n][order]) for k in FIELDS}
    out["f"] = np.array(part.f[order])
    out["energies"] = np.array([sim.energies()[k] for k in ("kinetic", "internal", "viscous")])
    return part, out


@pytest.mark.parametrize("make", [_fluid, _solid], ids=["fluid_2d", "solid_3d"])
def test_reordered_run_equals_the_unordered_one(make):
    steps = 60
    plain, ref = _run(make, False, steps)
    part, got = _run(make, True, steps)
    n = part.n_owned
    # the storage really is another order (and the unordered run kept the given one)
    assert np.array_equal(plain.ps.gid[:n], np.arange(n))
    assert not np.array_equal(part.ps.gid[:n], np.arange(n))
    assert part.n_rebuilds >= 2, "the run must rebuild (and reorder) more than once"
    assert np.array_equal(np.sort(part.ps.gid[:n]), np.arange(n))
    for k, a in ref.items():
        scale = max(float(np.abs(a).max()), 1e-300)
        err = float(np.abs(got[k] - a).max()) / scale
        assert err < 1e-12, f"{k}: relative difference {err:.3e} after reordering"


def test_reordered_rows_are_near_in_memory():
    """Particles given in random order: after the build, list neighbours sit near in memory."""
    rng = np.random.default_rng(5)

    def built(reorder: bool) -> SPHPart:
        ps = box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), dx=0.0625, density=1000.0, cslh=1.3)
        ps = ps.subset(rng.permutation(ps.n))
        part = SPHPart(ps, Material(Elastic(1000.0, e=1.0e6, pr=0.3)), reorder=reorder)
        Simulation([part], comm=MPI.COMM_SELF, progress=False).run(1e9, max_steps=1)
        return part

    def spread(p: SPHPart) -> float:
        off, idx = p._half
        i = np.repeat(np.arange(p.n_owned), np.diff(off))
        return float(np.median(np.abs(idx - i)))

    plain = spread(built(False))
    ordered = spread(built(True))
    assert plain > 1000.0  # (random order: a third of the 4096 rows apart)
    assert ordered < 0.05 * plain


def test_output_fields_follow_the_ids():
    """Each output row is the particle its id names: the ids are a permutation, and the
    positions of the id-ordered rows are the lattice's (one step of a resting column moves
    particles by far less than the spacing)."""
    ps = box((0.0, 0.0), (0.2, 0.3), dx=0.0125, density=1000.0, cslh=1.3)
    x0 = ps.x.copy()
    mat = Material(Null(1000.0, pc=-np.inf), Tait(1000.0, c0=30.0))
    part = SPHPart(ps, mat)
    sim = Simulation([part], comm=MPI.COMM_SELF, gravity=(0.0, -9.81), progress=False)
    sim.run(1e9, max_steps=1)
    f = part.output_fields()
    ids = f["id"]
    assert not np.array_equal(ids, np.arange(ids.size))
    assert np.abs(part.x - x0[ids]).max() < 1e-3 * 0.0125


def test_paraview_rows_of_a_one_rank_part_are_in_id_order(tmp_path):
    """The written points are the particles in the order given (by id), at their positions."""
    import meshio

    from fenics_sph.simulation import Output

    ps = box((0.0, 0.0), (0.2, 0.3), dx=0.0125, density=1000.0, cslh=1.3)
    mat = Material(Null(1000.0, pc=-np.inf), Tait(1000.0, c0=30.0))
    part = SPHPart(ps, mat)
    out = Output(tmp_path / "out", dt_out=0.0)
    sim = Simulation([part], comm=MPI.COMM_SELF, gravity=(0.0, -9.81), progress=False,
                     output=out)  # fmt: skip
    sim.run(1e9, max_steps=2)
    assert not np.array_equal(part.ps.gid[: part.n_owned], np.arange(part.n_owned))
    last = sorted((tmp_path / "out").rglob("particles_sph*.vtu"))[-1]
    m = meshio.read(last)
    gid = np.asarray(m.point_data["gid"]).ravel()
    assert np.array_equal(gid, np.arange(part.n_owned))
    rows = np.argsort(part.ps.gid[: part.n_owned])
    assert np.abs(m.points[:, :2] - part.x[rows]).max() < 1e-12


def test_a_reserve_of_inactive_rows_stays_put_and_the_run_is_the_same():
    """The elastic block with a third of its particles inactive (an adaptive part's reserve),
    activated in two batches during the run: reordered, the state by id equals the unordered
    run's to round-off, the inactive rows stay after the listed block, and a rebuild with no
    new particle moves no inactive row (only the listed block is permuted)."""

    def run(reorder):
        part, _ = _solid(reorder)
        n = part.n_owned
        gid = part.ps.gid[:n]
        reserve = (gid % 3) == 0
        part.ps.active[:n][reserve] = False
        part.ps.v[:n][reserve] = 0.0
        windows = []
        permute = part._permute

        def record(perm, lo=0, hi=None, *rest):
            windows.append((lo, hi, int(part.ps.active[:n].sum()), part._stale_seen))
            part._stale_seen = False
            permute(perm, lo, hi, *rest)

        part._permute = record
        part._stale_seen = True
        sim = Simulation([part], comm=MPI.COMM_SELF, progress=False)
        tail = []
        for batch in (1, 2):
            sim.run(1e9, max_steps=20 * batch)
            rows = np.flatnonzero(np.isin(part.ps.gid[:n], np.flatnonzero(reserve)[batch::3]))
            part.activate(rows)
            part._stale_seen = True  # the next rebuild brings the batch in
            tail.append(part.ps.gid[:n][~part.ps.active[:n]].copy())
        sim.run(1e9, max_steps=60)
        order = np.argsort(part.ps.gid[:n])
        out = {k: np.array(getattr(part.ps, k)[:n][order]) for k in FIELDS}
        out["active"] = part.ps.active[:n][order].copy()
        part.windows = windows
        return part, out, tail

    _, ref, _ = run(False)
    part, got, tail = run(True)
    n = part.n_owned
    act = part.ps.active[:n]
    k = int(act.sum())
    assert act[:k].all() and not act[k:].any()  # the listed block first, the reserve after
    assert part.n_rebuilds >= 4
    np.testing.assert_array_equal(got["active"], ref["active"])
    for key in FIELDS:
        a = ref[key]
        scale = max(float(np.abs(a).max()), 1e-300)
        assert float(np.abs(got[key] - a).max()) / scale < 1e-12, key
    assert tail[0].size > tail[1].size > 0
    # a rebuild after an activation may reach into the reserve; the others stay in the block
    quiet = [(hi, k) for lo, hi, k, new in part.windows if not new]
    assert quiet and all(hi <= k for hi, k in quiet)
