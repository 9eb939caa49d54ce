"""ParaView particle output, CSV tables and energy histories, on one rank and under mpiexec."""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from pathlib import Path

from mpi4py import MPI

import meshio
import numpy as np
import pytest

from fenics_sph.io import (
    ENERGY_COLUMNS,
    PART_COLUMNS,
    EnergyHistory,
    PartHistory,
    ParticleWriter,
    TensorFormat,
    plot_energies,
    read_csv,
    write_csv,
)
from fenics_sph.sph.particles import ParticleSet

COMM = MPI.COMM_WORLD
N = 37


def shared_dir(tmp_path: Path) -> Path:
    """tmp_path differs per rank: collective writers use rank 0's."""
    return Path(COMM.bcast(str(tmp_path), root=0))


def global_data(gdim: int, n: int = N, seed: int = 3) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "x": rng.standard_normal((n, gdim)),
        "rho": rng.random(n) + 1.0,
        "v": rng.standard_normal((n, gdim)),
        "s": rng.standard_normal((n, 3, 3)),
        "part": rng.integers(1, 4, n).astype(np.int32),
        "active": rng.random(n) > 0.3,
    }


def owned_gids(n: int = N, seed: int = 5) -> np.ndarray:
    """This rank's global ids: a round-robin share, shuffled (ranks need not hold sorted ids)."""
    gids = np.arange(COMM.rank, n, COMM.size)
    return np.random.default_rng(seed + COMM.rank).permutation(gids)


def read_step(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
    """Points and point data of one step: a .vtu, or all pieces of a .pvtu (empty ones skipped)."""
    if path.suffix == ".vtu":
        m = meshio.read(path)
        return m.points, dict(m.point_data), [path.name]
    root = ET.parse(path).getroot()
    assert root.get("type") == "PUnstructuredGrid"
    sources = [p.get("Source") for p in root.iter("Piece")]
    points, data = [], {}
    for src in sources:
        piece = path.parent / src
        head = piece.read_bytes().split(b"<AppendedData")[0].decode()
        if 'NumberOfPoints="0"' in head:  # meshio 5.3 cannot read empty pieces
            continue
        m = meshio.read(piece)
        points.append(m.points)
        for k, v in m.point_data.items():
            data.setdefault(k, []).append(v)
    return np.concatenate(points), {k: np.concatenate(v) for k, v in data.items()}, sources


@pytest.mark.parametrize("gdim", [2, 3])
@pytest.mark.parametrize("tensor", list(TensorFormat))
def test_vtu_round_trip(tmp_path, gdim, tensor):
    d = global_data(gdim)
    mine = owned_gids()
    fields = {k: d[k][mine] for k in ("rho", "v", "s", "part", "active")}
    with ParticleWriter(shared_dir(tmp_path), comm=COMM, tensor=tensor) as w:
        listed = w.write(0.5, d["x"][mine], fields, ids=mine)
    assert listed == w.files[0]
    points, data, sources = read_step(listed)
    if COMM.size > 1:
        stem = listed.stem
        assert listed.suffix == ".pvtu"
        assert sources == [f"{stem}_p{r}.vtu" for r in range(COMM.size)]
    gid = data["gid"].ravel()
    assert np.array_equal(np.sort(gid), np.arange(N))  # the union of the pieces is the global set
    order = np.argsort(gid)
    points = points[order]
    data = {k: v[order] for k, v in data.items()}
    # Binary output: exact, not just to round-off.
    assert np.array_equal(points[:, :gdim], d["x"])
    assert np.all(points[:, gdim:] == 0.0)
    assert np.array_equal(data["rho"].ravel(), d["rho"])
    assert data["v"].shape == (N, 3)
    assert np.array_equal(data["v"][:, :gdim], d["v"]) and np.all(data["v"][:, gdim:] == 0)
    if tensor is TensorFormat.FULL:
        assert np.array_equal(data["s"].reshape(N, 3, 3), d["s"])
    else:
        i, j = [0, 1, 2, 0, 1, 0], [0, 1, 2, 1, 2, 2]  # XX, YY, ZZ, XY, YZ, XZ
        assert np.array_equal(data["s"], d["s"][:, i, j])
    assert data["part"].dtype == np.int32
    assert np.array_equal(data["part"].ravel(), d["part"])
    assert np.array_equal(data["active"].ravel(), d["active"].astype(np.uint8))


@pytest.mark.parametrize("gdim", [1, 3])
def test_pvd_lists_times_and_files_with_changing_counts(tmp_path, gdim):
    times = [0.0, 1.0e-3, 2.5e-3 + 1e-17, 7.0]
    counts = [N, 20, 1, 9]  # particles come and go
    d = global_data(gdim)
    directory = shared_dir(tmp_path)
    with ParticleWriter(directory, comm=COMM, name="cloud") as w:
        for t, n in zip(times, counts, strict=True):
            mine = owned_gids(n)
            w.write(t, d["x"][mine], {"rho": d["rho"][mine]}, ids=mine)
    root = ET.parse(directory / "cloud.pvd").getroot()
    assert root.get("type") == "Collection"
    sets = list(root.iter("DataSet"))
    assert [float(s.get("timestep")) for s in sets] == times  # repr round-trips exactly
    suffix = ".vtu" if COMM.size == 1 else ".pvtu"
    assert [s.get("file") for s in sets] == [f"cloud_{k:06d}{suffix}" for k in range(4)]
    for s, n in zip(sets, counts, strict=True):
        points, data, _ = read_step(directory / s.get("file"))
        assert points.shape == (n, 3)
        gid = data["gid"].ravel()
        assert np.array_equal(np.sort(gid), np.arange(n))
        assert np.array_equal(points[np.argsort(gid), :gdim], d["x"][:n])


def test_inconsistent_input_raises_on_every_rank(tmp_path):
    last = COMM.size - 1
    with ParticleWriter(shared_dir(tmp_path), comm=COMM) as w:
        n = 4
        rho = np.ones(n - 1 if COMM.rank == last else n)
        with pytest.raises(ValueError, match=f"rank {last}: .*'rho' must have {n} rows"):
            w.write(0.0, np.zeros((n, 2)), {"rho": rho})
        if COMM.size > 1:  # a field only one rank has
            fields = {"rho": np.ones(n)} | ({"p": np.ones(n)} if COMM.rank == 1 else {})
            with pytest.raises(ValueError, match="ranks disagree"):
                w.write(0.0, np.zeros((n, 2)), fields)
        assert w.times == []  # nothing was recorded for the failed steps
        w.write(0.0, np.zeros((n, 2)), {"rho": np.ones(n)})
    with pytest.raises(RuntimeError, match="after close"):
        w.write(1.0, np.zeros((n, 2)), {"rho": np.ones(n)})


def test_write_particles_writes_owned_with_cauchy_stress(tmp_path):
    rng = np.random.default_rng(11)
    n, n_owned = 6, 4
    s = rng.standard_normal((n, 3, 3))
    p = rng.random(n)
    ps = ParticleSet(
        dim=2,
        x=rng.random((n, 2)),
        v=rng.random((n, 2)),
        m=1.0,
        rho=1.0,
        h=0.1,
        p=p,
        s=s,
        gid=np.arange(n) + 100 * COMM.rank,
        n_owned=n_owned,
    )
    with ParticleWriter(shared_dir(tmp_path), comm=COMM) as w:
        listed = w.write_particles(0.0, ps)
    _, data, _ = read_step(listed)
    assert data["gid"].size == n_owned * COMM.size  # ghosts are not written
    mine = np.flatnonzero((data["gid"].ravel() // 100) == COMM.rank)
    order = mine[np.argsort(data["gid"].ravel()[mine])]
    stress = data["stress"][order].reshape(-1, 3, 3)
    expected = s[:n_owned] - p[:n_owned, None, None] * np.eye(3)
    assert np.array_equal(stress, expected)


def test_write_csv_gathers_in_gid_order(tmp_path):
    d = global_data(3)
    mine = owned_gids()
    path = shared_dir(tmp_path) / "final.csv"
    cols = {"x": d["x"][mine], "rho": d["rho"][mine], "s": d["s"][mine], "part": d["part"][mine]}
    out = write_csv(path, cols, comm=COMM, ids=mine)
    COMM.Barrier()
    table = read_csv(out)
    assert list(table)[:5] == ["gid", "x_x", "x_y", "x_z", "rho"]
    assert np.array_equal(table["gid"], np.arange(N))
    assert table["part"].dtype == np.int64 and np.array_equal(table["part"], d["part"])
    for j, c in enumerate("xyz"):
        assert np.array_equal(table[f"x_{c}"], d["x"][:, j])  # repr: exact round trip
    assert np.array_equal(table["s_yz"], d["s"][:, 1, 2])
    assert np.array_equal(table["rho"], d["rho"])
    # Repeated ids over the ranks are an error everywhere.
    with pytest.raises(ValueError, match="ids repeat"):
        write_csv(path, {"rho": np.ones(2)}, comm=COMM, ids=np.array([0, 0]))


def test_write_csv_sorts_by_an_id_column_in_place(tmp_path):
    """``sort_by``: rows in the order of a column that keeps its name (particles_final.csv)."""
    d = global_data(3)
    mine = owned_gids()  # each rank's ids, shuffled
    path = shared_dir(tmp_path) / "by_id.csv"
    out = write_csv(path, {"rho": d["rho"][mine], "id": mine}, comm=COMM, sort_by="id")
    COMM.Barrier()
    table = read_csv(out)
    assert list(table) == ["rho", "id"]
    assert np.array_equal(table["id"], np.arange(N))
    assert np.array_equal(table["rho"], d["rho"])
    with pytest.raises(ValueError, match="no column named 'gid'"):
        write_csv(path, {"rho": d["rho"][mine]}, comm=COMM, sort_by="gid")


def energy_rows():
    # Per-rank contributions; sums over ranks are exact (binary fractions).
    return [
        dict(t=0.0, step=0, dt=1e-3, kinetic=10.0, internal=0.0, x_momentum=1.0),
        dict(t=1e-3, step=1, dt=1e-3, kinetic=6.0, internal=3.0, hourglass=0.5, x_momentum=1.0),
        dict(
            t=2e-3, step=2, dt=1e-3, kinetic=4.0, internal=7.5, contact=0.25, viscous=0.25,
            rigidwall=0.5, external_work=2.5, x_momentum=1.0,
        ),
    ]  # fmt: skip


def test_energy_history_totals_ratio_and_round_trip(tmp_path):
    path = shared_dir(tmp_path) / "glstat.csv"
    with EnergyHistory(path, comm=COMM, extra_columns=["x_momentum"]) as hist:
        rows = [hist.record(**r) for r in energy_rows()]
    COMM.Barrier()
    size = COMM.size
    assert [r["total"] for r in rows] == [10.0 * size, 9.5 * size, 12.5 * size]
    # energy ratio = total / (initial total + external work): 1, 0.95, 12.5 / (10 + 2.5)
    assert [r["energy_ratio"] for r in rows] == [1.0, 0.95, 1.0]
    assert rows[2]["x_momentum"] == size
    table = read_csv(path)
    assert tuple(table) == (*ENERGY_COLUMNS, "x_momentum")
    assert table["step"].dtype == np.int64
    for k in table:
        assert np.array_equal(table[k], [r[k] for r in rows]), k
    with EnergyHistory(tmp_path / "x.csv", comm=COMM, extra_columns=["m"]) as bad:
        with pytest.raises(ValueError, match="missing"):
            bad.record(0.0, 0, 1.0, kinetic=1.0, internal=0.0)


def test_energy_history_with_global_values(tmp_path):
    path = shared_dir(tmp_path) / "g.csv"
    with EnergyHistory(path, comm=COMM, reduce=False) as hist:
        hist.record(0.0, 0, 0.1, kinetic=2.0, internal=2.0)
        row = hist.record(0.1, 1, 0.1, kinetic=1.0, internal=2.0, external_work=-0.5)
    assert row["total"] == 3.0 and row["energy_ratio"] == 3.0 / 3.5


def test_part_history_sums_per_part(tmp_path):
    rng = np.random.default_rng(2)
    n = 30
    x, v, m, e = rng.random((n, 2)), rng.standard_normal((n, 2)), rng.random(n) + 0.5, rng.random(n)
    part = np.where(np.arange(n) % 3 == 0, 7, 1)
    active = np.arange(n) % 5 != 0
    mine = owned_gids(n)
    ghosts = np.setdiff1d(np.arange(n), mine)[:3]  # ghost copies must not be counted
    idx = np.concatenate([mine, ghosts])
    ps = ParticleSet(
        dim=2, x=x[idx], v=v[idx], m=m[idx], rho=1.0, h=0.1, e=e[idx], part=part[idx],
        gid=idx, active=active[idx], n_owned=mine.size,
    )  # fmt: skip
    path = shared_dir(tmp_path) / "matsum.csv"
    with PartHistory(path, comm=COMM, parts=[7, 1]) as hist:
        got = hist.record_particles(0.25, 3, ps)
        with pytest.raises(ValueError, match="parts not in"):
            bad = ps.copy()
            bad.part[:] = 9 if COMM.rank == 0 else bad.part  # one rank's bad data, all raise
            hist.record_particles(0.5, 4, bad)
    COMM.Barrier()
    for j, p in enumerate([7, 1]):
        sel = (part == p) & active
        assert np.isclose(got["mass"][j], m[sel].sum(), rtol=1e-14, atol=0)
        ke = 0.5 * (m[sel] * (v[sel] ** 2).sum(axis=1)).sum()
        assert np.isclose(got["kinetic"][j], ke, rtol=1e-14, atol=0)
        assert np.isclose(got["internal"][j], (m[sel] * e[sel]).sum(), rtol=1e-14, atol=0)
        assert np.isclose(got["y_momentum"][j], (m[sel] * v[sel, 1]).sum(), rtol=1e-13, atol=0)
        assert got["z_momentum"][j] == 0.0
    table = read_csv(path)
    assert tuple(table) == PART_COLUMNS
    assert np.array_equal(table["part"], [7, 1]) and np.array_equal(table["step"], [3, 3])
    assert np.array_equal(table["kinetic"], got["kinetic"])


def test_plot_energies_writes_a_png(tmp_path):
    csv_path = shared_dir(tmp_path) / "glstat.csv"
    with EnergyHistory(csv_path, comm=COMM, extra_columns=["x_momentum"]) as hist:
        for r in energy_rows():
            hist.record(**r)
    COMM.Barrier()
    png = plot_energies(csv_path, tmp_path / f"energy_{COMM.rank}.png", figsize=(4, 3), dpi=50)
    raw = png.read_bytes()
    assert raw[:8] == b"\x89PNG\r\n\x1a\n"
    assert raw[12:16] == b"IHDR"
    width, height = struct.unpack(">II", raw[16:24])
    assert (width, height) == (200, 150)  # figsize * dpi
    assert len(raw) > 1000
