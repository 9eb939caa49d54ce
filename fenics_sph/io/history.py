"""Time histories as CSV files: global energies (LS-DYNA's glstat), per-part sums (matsum).

Only rank 0 writes; recording is collective, because the numbers each rank passes are its own
contributions and are summed over the communicator. Numbers are written with ``repr`` (the
shortest text that reads back to the same float64), so a CSV round trip is exact.

Energy balance, as LS-DYNA's glstat reports it::

    total        = kinetic + internal + contact + hourglass + viscous + rigidwall
                   + eroded_internal + eroded_kinetic
    energy_ratio = total / (total_0 + external_work)

where total_0 is the total of the first recorded row and external_work the work done on the
model by external forces since the start (cumulative: applied loads, gravity, prescribed
motion). LS-DYNA's total is the sum of internal, kinetic, contact (sliding interface),
hourglass, system damping and rigid-wall energies, and the column glstat labels "total energy /
initial energy" is in fact total / (initial total + external work) (DYNAmore/Ansys support notes
"Total energy" and "Energy data", dynasupport.com). A conservative run keeps energy_ratio at 1;
below 1 energy is lost (dissipation not accounted for in any column), above 1 energy is created
(instability, or contact penetration detected late). ``energy_ratio`` is NaN where the
denominator is zero.
"""

from __future__ import annotations

import csv
import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, TYPE_CHECKING

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from fenics_sph.io import checkpoint as _ckpt

if TYPE_CHECKING:
    from fenics_sph.parts import ParticleArrays

__all__ = [
    "ENERGY_COLUMNS",
    "PART_COLUMNS",
    "EnergyHistory",
    "PartHistory",
    "plot_energies",
    "read_csv",
    "write_csv",
]

ENERGY_COLUMNS = (
    "t",
    "step",
    "dt",
    "kinetic",
    "internal",
    "contact",
    "hourglass",
    "viscous",
    "rigidwall",
    "eroded_internal",
    "eroded_kinetic",
    "external_work",
    "total",
    "energy_ratio",
)
"""Columns of an :class:`EnergyHistory` file, before any extra columns."""

PART_COLUMNS = (
    "t",
    "step",
    "part",
    "mass",
    "kinetic",
    "internal",
    "hourglass",
    "x_momentum",
    "y_momentum",
    "z_momentum",
)
"""Columns of a :class:`PartHistory` file, before any extra columns."""

_INT = re.compile(r"^[+-]?\d+$")


def _fmt(v: float | int) -> str:
    if isinstance(v, int | np.integer):
        return str(int(v))
    return repr(float(v))


def _check_names(names: Sequence[str], reserved: Sequence[str], what: str) -> tuple[str, ...]:
    out = tuple(names)
    for k in out:
        if not isinstance(k, str) or not k or "," in k or "\n" in k:
            raise ValueError(f"{what}: column names must be non-empty, without commas: {k!r}")
        if k in reserved:
            raise ValueError(f"{what}: extra column {k!r} clashes with a standard column")
    if len(set(out)) != len(out):
        raise ValueError(f"{what}: extra columns repeat a name: {out}")
    return out


class _CsvTable:
    """A CSV file that rank 0 writes row by row (header first, flushed after every row)."""

    def __init__(self, path: str | os.PathLike[str], header: Sequence[str], comm: MPI.Comm):
        self.comm = comm
        self.path = Path(comm.bcast(str(path), root=0))
        self.header = tuple(header)
        self._file: IO[str] | None = None
        self.rows = 0
        # a restarted run continues the table after the rows of its checkpoint
        resume = _ckpt.track(self.path, self)
        error = None
        if comm.rank == 0:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                line = ",".join(self.header)
                if resume is not None and _ckpt.keep_lines(self.path, line, int(resume["rows"])):
                    self._file = open(self.path, "a", newline="")
                else:
                    resume = None
                    self._file = open(self.path, "w", newline="")  # kept open: a row a record
                    self._file.write(line + "\n")
                self._file.flush()
            except OSError as exc:
                error = f"cannot write {self.path}: {exc}"
        error, resume = comm.bcast((error, resume), root=0)
        if error is not None:
            raise OSError(error)
        self.rows = int(resume["rows"]) if resume is not None else 0
        self._closed = False

    def series_state(self) -> dict[str, int]:
        """The rows written so far (for a checkpoint)."""
        return {"rows": self.rows}

    def write_rows(self, rows: Sequence[Sequence[float | int]]) -> None:
        if self._closed:
            raise RuntimeError(f"{self.path}: write after close()")
        if self._file is not None:
            for row in rows:
                self._file.write(",".join(_fmt(v) for v in row) + "\n")
            self._file.flush()
        self.rows += len(rows)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        _ckpt.untrack(self.path)
        self._closed = True


class EnergyHistory:
    """Global energy balance over time, one CSV row per record (LS-DYNA's glstat).

    Columns are :data:`ENERGY_COLUMNS` followed by ``extra_columns``; the definitions of
    ``total`` and ``energy_ratio`` are in the module docstring.

    Args:
        path: CSV file (rank 0's path is used; rank 0 writes it).
        comm: communicator over which contributions are summed.
        extra_columns: names of further quantities passed to :meth:`record` as keywords (for
            example ``"x_momentum"``, ``"mass"``), summed over ranks like the energies.
        reduce: if True (default) the values passed to :meth:`record` are this rank's
            contributions and are summed over ``comm``; if False they are already global and
            rank 0's are written.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        comm: MPI.Comm,
        extra_columns: Sequence[str] = (),
        reduce: bool = True,
    ) -> None:
        self.extra_columns = _check_names(extra_columns, ENERGY_COLUMNS, "EnergyHistory")
        self.reduce = bool(reduce)
        self.comm = comm
        self._table = _CsvTable(path, ENERGY_COLUMNS + self.extra_columns, comm)
        self._initial_total: float | None = None

    @property
    def path(self) -> Path:
        """The CSV file."""
        return self._table.path

    @property
    def initial_total(self) -> float | None:
        """Total energy of the first record (None before it)."""
        return self._initial_total

    def record(
        self,
        t: float,
        step: int,
        dt: float,
        *,
        kinetic: float,
        internal: float,
        contact: float = 0.0,
        hourglass: float = 0.0,
        viscous: float = 0.0,
        rigidwall: float = 0.0,
        eroded_internal: float = 0.0,
        eroded_kinetic: float = 0.0,
        external_work: float = 0.0,
        **extra: float,
    ) -> dict[str, float]:
        """Append one row (collective).

        Args:
            t: time.
            step: step number.
            dt: time step.
            kinetic: kinetic energy, sum of m |v|^2 / 2.
            internal: internal (strain and thermal) energy, sum of m e for particles.
            contact: energy stored in contact penalty springs (LS-DYNA's sliding interface).
            hourglass: hourglass control energy.
            viscous: energy dissipated by viscous or damping terms that is not already part of
                ``internal`` (LS-DYNA's system damping energy; pass 0 where the artificial
                viscosity heats the particles, whose internal energy then holds it).
            rigidwall: energy taken by rigid walls (LS-DYNA's stonewall energy).
            eroded_internal: internal energy of the elements and particles eroded so far.
            eroded_kinetic: kinetic energy of the nodes and particles removed so far.
            external_work: cumulative work of external forces since the start.
            **extra: one value for each of ``extra_columns``.

        Returns:
            The row as written, by column name (global sums on every rank).
        """
        missing = set(self.extra_columns) - set(extra)
        unknown = set(extra) - set(self.extra_columns)
        if missing or unknown:
            raise ValueError(
                f"EnergyHistory.record: extra values must match extra_columns "
                f"{self.extra_columns}; missing {sorted(missing)}, unknown {sorted(unknown)}"
            )
        values = np.array(
            [
                kinetic,
                internal,
                contact,
                hourglass,
                viscous,
                rigidwall,
                eroded_internal,
                eroded_kinetic,
                external_work,
            ]
            + [extra[k] for k in self.extra_columns],
            dtype=np.float64,
        )
        if self.reduce:
            self.comm.Allreduce(MPI.IN_PLACE, values, op=MPI.SUM)
        else:
            self.comm.Bcast(values, root=0)
        total = float(values[:8].sum())
        if self._initial_total is None:
            self._initial_total = total
        denominator = self._initial_total + float(values[8])
        ratio = total / denominator if denominator != 0.0 else math.nan
        row: dict[str, float] = {"t": float(t), "step": int(step), "dt": float(dt)}
        row.update(zip(ENERGY_COLUMNS[3:12], values[:9].tolist(), strict=True))
        row["total"] = total
        row["energy_ratio"] = ratio
        row.update(zip(self.extra_columns, values[9:].tolist(), strict=True))
        self._table.write_rows([[row[k] for k in self._table.header]])
        return row

    def close(self) -> None:
        """Close the file (rank 0)."""
        self._table.close()

    def __enter__(self) -> EnergyHistory:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class PartHistory:
    """Per-part sums over time, one CSV row per part per record (LS-DYNA's matsum).

    Columns are :data:`PART_COLUMNS` followed by ``extra_columns``. Values passed to
    :meth:`record` are this rank's contributions, summed over ``comm``.

    Args:
        path: CSV file (rank 0's path is used; rank 0 writes it).
        comm: communicator.
        parts: the part ids, in the order of the arrays passed to :meth:`record`.
        extra_columns: names of further per-part quantities passed to :meth:`record`.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        comm: MPI.Comm,
        parts: Sequence[int],
        extra_columns: Sequence[str] = (),
    ) -> None:
        self.parts = np.asarray(parts, dtype=np.int64).reshape(-1)
        if self.parts.size == 0 or np.unique(self.parts).size != self.parts.size:
            raise ValueError(f"PartHistory: parts must be unique and non-empty, got {parts}")
        self.extra_columns = _check_names(extra_columns, PART_COLUMNS, "PartHistory")
        self.comm = comm
        self._table = _CsvTable(path, PART_COLUMNS + self.extra_columns, comm)

    @property
    def path(self) -> Path:
        """The CSV file."""
        return self._table.path

    def record(
        self,
        t: float,
        step: int,
        *,
        kinetic: npt.ArrayLike,
        internal: npt.ArrayLike,
        mass: npt.ArrayLike | None = None,
        hourglass: npt.ArrayLike | None = None,
        momentum: npt.ArrayLike | None = None,
        **extra: npt.ArrayLike,
    ) -> dict[str, np.ndarray]:
        """Append one row per part (collective).

        Args:
            t: time.
            step: step number.
            kinetic: (n_parts,) float64 kinetic energy of each part on this rank.
            internal: (n_parts,) float64 internal energy.
            mass: (n_parts,) float64 mass (zeros if None).
            hourglass: (n_parts,) float64 hourglass energy (zeros if None).
            momentum: (n_parts, gdim) float64 momentum, gdim <= 3 (zeros if None).
            **extra: (n_parts,) float64 for each of ``extra_columns``.

        Returns:
            The global per-part values by column name, each (n_parts,).
        """
        k = self.parts.size
        missing = set(self.extra_columns) - set(extra)
        unknown = set(extra) - set(self.extra_columns)
        if missing or unknown:
            raise ValueError(
                f"PartHistory.record: extra values must match extra_columns "
                f"{self.extra_columns}; missing {sorted(missing)}, unknown {sorted(unknown)}"
            )

        def column(name: str, a: npt.ArrayLike | None) -> np.ndarray:
            arr = np.zeros(k) if a is None else np.asarray(a, dtype=np.float64)
            if arr.shape != (k,):
                raise ValueError(f"PartHistory.record: {name} must have shape ({k},), got "
                                 f"{arr.shape}")  # fmt: skip
            return arr

        mom = np.zeros((k, 3))
        if momentum is not None:
            m_in = np.asarray(momentum, dtype=np.float64).reshape(k, -1)
            if m_in.shape[1] > 3:
                raise ValueError(f"PartHistory.record: momentum must be ({k}, <=3)")
            mom[:, : m_in.shape[1]] = m_in
        values = np.column_stack(
            [
                column("mass", mass),
                column("kinetic", kinetic),
                column("internal", internal),
                column("hourglass", hourglass),
                mom,
                *(column(n, extra[n]) for n in self.extra_columns),
            ]
        )
        values = np.ascontiguousarray(values)
        self.comm.Allreduce(MPI.IN_PLACE, values, op=MPI.SUM)
        rows = [
            [float(t), int(step), int(p), *values[i].tolist()] for i, p in enumerate(self.parts)
        ]
        self._table.write_rows(rows)
        names = PART_COLUMNS[3:] + self.extra_columns
        return {n: values[:, j].copy() for j, n in enumerate(names)}

    def record_particles(
        self,
        t: float,
        step: int,
        particles: ParticleArrays,
        **extra: npt.ArrayLike,
    ) -> dict[str, np.ndarray]:
        """Record the sums over the owned, active particles of each part (collective).

        mass = sum m, kinetic = sum m |v|^2 / 2, internal = sum m e, momentum = sum m v.

        Args:
            t: time.
            step: step number.
            particles: the particle set (ghosts are skipped).
            **extra: (n_parts,) float64 for each of ``extra_columns``.

        Returns:
            The global per-part values by column name.

        Raises:
            ValueError: on all ranks, if a particle belongs to a part not in ``parts``.
        """
        n = particles.n_owned
        sel = particles.active[:n]
        part = particles.part[:n][sel]
        m = particles.m[:n][sel]
        v = particles.v[:n][sel]
        e = particles.e[:n][sel]
        order = np.argsort(self.parts)
        pos = np.searchsorted(self.parts[order], part)
        pos = np.minimum(pos, self.parts.size - 1)
        known = self.parts[order][pos] == part
        bad = np.array([np.count_nonzero(~known)], dtype=np.int64)
        self.comm.Allreduce(MPI.IN_PLACE, bad, op=MPI.SUM)
        if bad[0]:
            raise ValueError(
                f"PartHistory.record_particles: {int(bad[0])} particles belong to parts not in "
                f"{self.parts.tolist()} (this rank: {sorted(set(part[~known].tolist()))})"
            )
        idx = order[pos]
        k = self.parts.size
        mass = np.bincount(idx, weights=m, minlength=k)
        kinetic = np.bincount(idx, weights=0.5 * m * np.einsum("ij,ij->i", v, v), minlength=k)
        internal = np.bincount(idx, weights=m * e, minlength=k)
        momentum = np.column_stack(
            [np.bincount(idx, weights=m * v[:, d], minlength=k) for d in range(v.shape[1])]
        )
        return self.record(
            t, step, kinetic=kinetic, internal=internal, mass=mass, momentum=momentum, **extra
        )

    def close(self) -> None:
        """Close the file (rank 0)."""
        self._table.close()

    def __enter__(self) -> PartHistory:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _expand_columns(name: str, a: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Split a column: (n,) name; (n, k <= 3) name_x..; (n, k) name_0..; (n, 3, 3) name_xx.."""
    xyz = "xyz"
    if a.ndim == 1:
        return [(name, a)]
    if a.ndim == 2:
        if a.shape[1] <= 3:
            return [(f"{name}_{xyz[j]}", a[:, j]) for j in range(a.shape[1])]
        return [(f"{name}_{j}", a[:, j]) for j in range(a.shape[1])]
    if a.ndim == 3 and a.shape[1:] == (3, 3):
        return [(f"{name}_{xyz[i]}{xyz[j]}", a[:, i, j]) for i in range(3) for j in range(3)]
    raise ValueError(f"write_csv: column {name!r} must be (n,), (n, k) or (n, 3, 3), got {a.shape}")


def write_csv(
    path: str | os.PathLike[str],
    columns: Mapping[str, npt.ArrayLike],
    *,
    comm: MPI.Comm,
    ids: npt.ArrayLike | None = None,
    sort_by: str | None = None,
) -> Path:
    """Gather per-particle (or per-node) columns to rank 0 and write them as one CSV (collective).

    Rows are sorted by ``ids`` when given (and ``gid`` is the first column), or by the integer
    column ``sort_by`` (the column keeps its name and place), so the file is the same for any
    number of ranks; without either rows are in rank order. Array columns are split:
    (n, k <= 3) into ``name_x, name_y, name_z``, other (n, k) into ``name_0 ..``, and (n, 3, 3)
    into ``name_xx, name_xy, .., name_zz``.

    Args:
        path: output CSV (rank 0's path is used).
        columns: name -> (n,), (n, k) or (n, 3, 3) arrays of this rank's entries.
        comm: communicator.
        ids: optional (n,) integer global ids; must be unique over all ranks.
        sort_by: optional name of a (n,) integer column of ids unique over all ranks (not
            with ``ids``).

    Returns:
        The path written.

    Raises:
        ValueError: on all ranks, if any rank's columns are inconsistent or ids repeat.
    """
    out = Path(comm.bcast(str(path), root=0))
    error: str | None = None
    local: list[tuple[str, np.ndarray]] = []
    gid = None
    try:
        arrays = {k: np.asarray(v) for k, v in columns.items()}
        lengths = {a.shape[0] if a.ndim else -1 for a in arrays.values()}
        if ids is not None and sort_by is not None:
            raise ValueError("give ids or sort_by, not both")
        if sort_by is not None and sort_by not in arrays:
            raise ValueError(f"sort_by: no column named {sort_by!r}")
        if ids is not None or sort_by is not None:
            gid = np.asarray(ids if sort_by is None else arrays[sort_by]).reshape(-1)
            if gid.dtype.kind not in "iu":
                raise ValueError(f"ids must be integers, got dtype {gid.dtype}")
            gid = gid.astype(np.int64)
            lengths.add(gid.size)
            if ids is not None and "gid" in arrays:
                raise ValueError("both ids and a column named 'gid' were given")
        if len(lengths) > 1:
            raise ValueError(f"columns (and ids) have different lengths: {sorted(lengths)}")
        for k in columns:
            _check_names([k], (), "write_csv")
            local.extend(_expand_columns(k, arrays[k]))
    except (ValueError, TypeError) as exc:
        error = f"rank {comm.rank}: {exc}"
    names = [k for k, _ in local]
    gathered = comm.allgather((error, names))
    errors = [e for e, _ in gathered if e is not None]
    if errors:
        raise ValueError("write_csv: " + "; ".join(errors))
    if any(n != names for _, n in gathered):
        raise ValueError(f"write_csv: ranks disagree on the columns: {[n for _, n in gathered]}")

    pieces = comm.gather(([a for _, a in local], gid), root=0)
    error = None
    if comm.rank == 0 and pieces is not None:  # gather returns the list on the root only
        cols = [np.concatenate([p[0][j] for p in pieces]) for j in range(len(names))]
        header = list(names)
        if gid is not None:
            all_ids = np.concatenate([p[1] for p in pieces])
            order = np.argsort(all_ids, kind="stable")
            all_ids = all_ids[order]
            if all_ids.size and np.any(np.diff(all_ids) == 0):
                dup = all_ids[1:][np.diff(all_ids) == 0]
                error = f"write_csv: ids repeat over the ranks, e.g. {dup[:5].tolist()}"
            cols = [c[order] for c in cols]
            if sort_by is None:
                cols = [all_ids, *cols]
                header = ["gid", *header]
        if error is None:
            try:
                out.parent.mkdir(parents=True, exist_ok=True)
                with open(out, "w", newline="") as f:
                    f.write(",".join(header) + "\n")
                    text = [[_fmt(v) for v in c.tolist()] for c in cols]
                    for row in zip(*text, strict=True):
                        f.write(",".join(row) + "\n")
            except OSError as exc:
                error = f"write_csv: cannot write {out}: {exc}"
    error = comm.bcast(error, root=0)
    if error is not None:
        raise ValueError(error)
    return out


def read_csv(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a CSV written by this module (not collective).

    Args:
        path: the CSV file, a header line then one row per line.

    Returns:
        Column name -> (n_rows,) array: int64 where every entry is an integer literal,
        float64 otherwise.
    """
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"read_csv: {path} is empty")
    header, body = rows[0], rows[1:]
    for i, r in enumerate(body):
        if len(r) != len(header):
            raise ValueError(f"read_csv: {path}:{i + 2}: {len(r)} fields, header has "
                             f"{len(header)}")  # fmt: skip
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        text = [r[j] for r in body]
        if text and all(_INT.match(s) for s in text):
            out[name] = np.array([int(s) for s in text], dtype=np.int64)
        else:
            out[name] = np.array([float(s) for s in text], dtype=np.float64)
    return out


_ENERGY_STYLES = {
    "kinetic": ("kinetic", "-"),
    "internal": ("internal", "-"),
    "contact": ("contact", "--"),
    "hourglass": ("hourglass", "--"),
    "viscous": ("viscous", "--"),
    "rigidwall": ("rigid wall", "--"),
    "external_work": ("external work", ":"),
    "total": ("total", "-"),
}


def plot_energies(
    csv_path: str | os.PathLike[str],
    png_path: str | os.PathLike[str],
    *,
    title: str | None = None,
    figsize: tuple[float, float] = (8.0, 6.0),
    dpi: int = 100,
) -> Path:
    """Plot an :class:`EnergyHistory` CSV: energies vs time above, energy ratio below.

    Uses matplotlib's Agg canvas directly (no pyplot, no display). Columns that are zero
    throughout are left out, except ``total``. Not collective: call it on one rank.

    Args:
        csv_path: the energy history.
        png_path: output PNG.
        title: figure title (the CSV file name if None).
        figsize: figure size in inches.
        dpi: resolution; the PNG is figsize * dpi pixels.

    Returns:
        The PNG path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    data = read_csv(csv_path)
    missing = [k for k in ("t", "total", "energy_ratio") if k not in data]
    if missing:
        raise ValueError(f"plot_energies: {csv_path} has no column(s) {missing}")
    t = data["t"]
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    ax_e, ax_r = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    for key, (label, style) in _ENERGY_STYLES.items():
        if key in data and (key == "total" or np.any(data[key] != 0.0)):
            ax_e.plot(t, data[key], style, label=label, lw=2.0 if key == "total" else 1.2)
    ax_e.set_ylabel("energy")
    ax_e.legend(loc="best", fontsize="small")
    ax_e.grid(True, alpha=0.3)
    ax_e.set_title(title if title is not None else Path(csv_path).name)
    ax_r.plot(t, data["energy_ratio"], "-k", lw=1.2)
    ax_r.axhline(1.0, color="0.6", lw=0.8)
    ax_r.set_ylabel("energy ratio")
    ax_r.set_xlabel("time")
    ax_r.grid(True, alpha=0.3)
    out = Path(png_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out
