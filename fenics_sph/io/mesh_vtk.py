"""FE mesh output for ParaView, and one collection for every part of a run.

:class:`MeshWriter` writes the current configuration of a brick or shell part as VTK XML
UnstructuredGrid files (``.vtu`` on one rank; one piece per rank and a ``.pvtu`` index on
several), with node and cell fields, and keeps its own ``<name>.pvd``.

:class:`SeriesIndex` keeps ``simulation.pvd``, a single ParaView collection that lists, at every
output time, the file of each part (particles and meshes, one ``part`` index each): opening it
shows the whole run as one time series, as LS-DYNA's d3plot does.

Arrays are raw little-endian binary in an ``AppendedData`` section (UInt64 headers), the layout
VTK writes by default; meshio reads the files back.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from fenics_sph.io import checkpoint as _ckpt
from fenics_sph.io.particles_vtk import (
    ResumableSeries,
    TensorFormat,
    _as_vtk_array,
    _pvd_text,
    _write_pvtu,
    _write_text,
    _write_unstructured,
)

__all__ = ["VTK_CELL_TYPES", "MeshWriter", "SeriesIndex"]

VTK_CELL_TYPES = {"triangle": 5, "quadrilateral": 9, "tetrahedron": 10, "hexahedron": 12}
"""VTK cell type numbers of the cells FE parts use."""

_TO_VTK = {
    # DOLFINx/basix numbers hexahedra and quadrilaterals in tensor order, VTK counter-clockwise
    "hexahedron": np.array([0, 1, 3, 2, 4, 5, 7, 6]),
    "quadrilateral": np.array([0, 1, 3, 2]),
    "tetrahedron": np.arange(4),
    "triangle": np.arange(3),
}


class MeshWriter(ResumableSeries):
    """Write an FE part's mesh in its current configuration as a ParaView time series.

    Every :meth:`write` writes ``<name>_<step>.vtu`` (one rank) or the pieces
    ``<name>_<step>_p<rank>.vtu`` and ``<name>_<step>.pvtu`` (several ranks), and rank 0
    rewrites ``<name>.pvd``. Collective over ``comm``.
    """

    def __init__(
        self,
        directory: str | Path,
        name: str,
        cell_type: str,
        *,
        comm: MPI.Comm,
        tensor: TensorFormat = TensorFormat.SYMMETRIC,
        vtk_order: bool = False,
    ) -> None:
        """Prepare the series.

        Args:
            directory: output folder (created by rank 0).
            name: file stem.
            cell_type: ``"hexahedron"``, ``"tetrahedron"``, ``"quadrilateral"`` or
                ``"triangle"`` (node order of DOLFINx/basix).
            comm: communicator of the mesh.
            tensor: how (n, 3, 3) fields are written.
            vtk_order: the cells given to :meth:`write` are already in VTK's (cyclic) node
                order, not in DOLFINx's tensor order.

        Raises:
            ValueError: an unknown cell type or an empty name.
        """
        if cell_type not in VTK_CELL_TYPES:
            raise ValueError(
                f"MeshWriter: cell_type must be one of {sorted(VTK_CELL_TYPES)}, got {cell_type!r}"
            )
        if not name:
            raise ValueError("MeshWriter: name must not be empty")
        self.directory = Path(directory)
        self.name = name
        self.cell_type = cell_type
        self.comm = comm
        self.tensor = TensorFormat(tensor)
        self._perm = np.arange(_TO_VTK[cell_type].size) if vtk_order else _TO_VTK[cell_type]
        self._times: list[float] = []
        self._files: list[str] = []
        if comm.rank == 0:
            self.directory.mkdir(parents=True, exist_ok=True)
        comm.Barrier()
        self._resume_series()

    @property
    def pvd_path(self) -> Path:
        """Path of the part's own ``.pvd`` collection."""
        return self.directory / f"{self.name}.pvd"

    @property
    def last_file(self) -> str | None:
        """File (relative to the directory) of the last step written, or None."""
        return self._files[-1] if self._files else None

    def write(
        self,
        t: float,
        points: npt.ArrayLike,
        cells: npt.ArrayLike,
        *,
        point_data: Mapping[str, npt.ArrayLike] | None = None,
        cell_data: Mapping[str, npt.ArrayLike] | None = None,
    ) -> str:
        """Write one time step (collective).

        Args:
            t: time.
            points: (n, gdim) node positions of this rank's piece (gdim <= 3).
            cells: (nc, k) indices into ``points`` in DOLFINx order (owned cells only, so that
                no cell is written twice).
            point_data: name -> (n,), (n, k) or (n, 3, 3) node fields.
            cell_data: name -> (nc,), (nc, k) or (nc, 3, 3) cell fields.

        Returns:
            The file listed in the ``.pvd`` for this step.
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or not 1 <= pts.shape[1] <= 3:
            raise ValueError(f"MeshWriter({self.name}): points must be (n, 1..3), got {pts.shape}")
        n, gdim = pts.shape
        p3 = np.zeros((n, 3), dtype="<f8")
        p3[:, :gdim] = pts
        conn = np.asarray(cells, dtype=np.int64)
        perm = self._perm
        if conn.ndim != 2 or conn.shape[1] != perm.size:
            raise ValueError(
                f"MeshWriter({self.name}): {self.cell_type} cells must be (nc, {perm.size}), "
                f"got {conn.shape}"
            )
        if conn.size and (conn.min() < 0 or conn.max() >= n):
            raise ValueError(f"MeshWriter({self.name}): cell node index outside 0..{n - 1}")
        nc = conn.shape[0]
        pdata = {
            k: _as_vtk_array(k, v, n, gdim, self.tensor) for k, v in (point_data or {}).items()
        }
        cdata = {
            k: _as_vtk_array(k, v, nc, gdim, self.tensor) for k, v in (cell_data or {}).items()
        }
        step = len(self._times)
        stem = f"{self.name}_{step:06d}"
        vtk_type = VTK_CELL_TYPES[self.cell_type]
        if self.comm.size == 1:
            fname = f"{stem}.vtu"
            _write_unstructured(self.directory / fname, p3, conn[:, perm], vtk_type, pdata, cdata)
        else:
            piece = f"{stem}_p{self.comm.rank}.vtu"
            _write_unstructured(self.directory / piece, p3, conn[:, perm], vtk_type, pdata, cdata)
            fname = f"{stem}.pvtu"
            self.comm.Barrier()
            if self.comm.rank == 0:
                _write_pvtu(self.directory / fname, stem, self.comm.size, pdata, cdata)
        self._times.append(float(t))
        self._files.append(fname)
        if self.comm.rank == 0:
            entries = [(tt, 0, f) for tt, f in zip(self._times, self._files, strict=True)]
            _write_text(self.pvd_path, _pvd_text(entries))
        return fname


class SeriesIndex:
    """``simulation.pvd``: every part's file at every output time, in one ParaView collection.

    Each part is a ``part`` index of the collection, so ParaView shows particles and meshes
    together and steps through them with one time slider.
    """

    def __init__(self, path: str | Path, *, comm: MPI.Comm) -> None:
        """Args: path: the collection file (written by rank 0); comm: the run's communicator."""
        self.path = Path(path)
        self.comm = comm
        self._entries: list[tuple[float, int, str]] = []
        resume = _ckpt.track(self.path, self)  # a restarted run continues the collection
        if resume is not None:
            self._entries = [(float(t), int(k), str(f)) for t, k, f in resume["entries"]]

    def series_state(self) -> dict[str, list[tuple[float, int, str]]]:
        """The rows written so far (for a checkpoint)."""
        return {"entries": list(self._entries)}

    def add(self, t: float, files: Sequence[str | None]) -> None:
        """Record one output time: ``files[k]`` is part k's file (relative path) or None."""
        for k, f in enumerate(files):
            if f is not None:
                self._entries.append((float(t), k, str(f)))
        if self.comm.rank == 0:
            _write_text(self.path, _pvd_text(self._entries))

    @property
    def entries(self) -> list[tuple[float, int, str]]:
        """(time, part index, file) rows written so far."""
        return list(self._entries)
