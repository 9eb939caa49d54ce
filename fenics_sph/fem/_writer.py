"""ParaView output of an FE part (bricks or shells): VTX series and the deformed mesh (private)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import dolfinx
import numpy as np

from fenics_sph.io.mesh_vtk import MeshWriter


class FEPartWriter:
    """Time series of an FE part, written at the driver's output times.

    * ``{name}.bp`` (``dolfinx.io.VTXWriter``): the node ``Function`` s on the reference mesh
      (warp by ``displacement`` in ParaView);
    * ``{name}_cells.bp``: the part's ``cell_fields()`` as DG0 functions;
    * ``mesh_{name}_<step>.vtu/.pvtu`` and ``mesh_{name}.pvd``: the deformed mesh with node and
      cell fields, the files the run's ``simulation.pvd`` lists beside the particles.
    """

    def __init__(
        self,
        part: Any,
        directory: Path,
        *,
        node_functions: Sequence[Any],
        cell_type: str,
        cells: np.ndarray,
        vtk_order: bool,
        mesh_fields: Callable[[], tuple[dict[str, np.ndarray], dict[str, np.ndarray]]],
    ) -> None:
        """Open the series (collective over the part's communicator).

        Args:
            part: the part (``mesh``, ``comm``, ``name``, ``n_cells``, ``x``,
                ``update_functions()``, ``cell_fields()``).
            directory: output folder.
            node_functions: the ``Function`` s of the VTX node series.
            cell_type: the mesh writer's cell type.
            cells: (n_cells, k) owned cells as indices into ``part.x``.
            vtk_order: ``cells`` are already in VTK's node order.
            mesh_fields: returns the (node, cell) fields of the deformed-mesh files.
        """
        self.part = part
        self.directory = directory
        self.last_time: float | None = None
        comm = part.comm
        if comm.rank == 0:
            directory.mkdir(parents=True, exist_ok=True)
        comm.Barrier()
        q0 = dolfinx.fem.functionspace(part.mesh, ("DG", 0))
        self._cell_dofs = q0.dofmap.list[: part.n_cells, 0]
        self._cells = {key: dolfinx.fem.Function(q0, name=key) for key in part.cell_fields()}
        # ADIOS2 files cannot be continued through VTXWriter: a restarted run writes new ones
        from fenics_sph.io.checkpoint import restart_tag

        tag = restart_tag()
        stem = part.name if tag is None else f"{part.name}_{tag}"
        self.node_path = directory / f"{stem}.bp"
        self.cell_path = directory / f"{stem}_cells.bp"
        self._nodes = dolfinx.io.VTXWriter(comm, self.node_path, list(node_functions),
                                           engine="BP4")  # fmt: skip
        self._cellw = dolfinx.io.VTXWriter(
            comm, self.cell_path, list(self._cells.values()), engine="BP4"
        )
        self._mesh_cells = cells
        self._mesh_fields = mesh_fields
        self._mesh = MeshWriter(directory, f"mesh_{part.name}", cell_type, comm=comm,
                                vtk_order=vtk_order)  # fmt: skip

    @property
    def last_file(self) -> str | None:
        """This part's ``.vtu``/``.pvtu`` of the last output step (for ``simulation.pvd``)."""
        return self._mesh.last_file

    def write(self, t: float) -> None:
        """Write the state at time ``t`` (collective)."""
        self.last_time = t
        part = self.part
        part.update_functions()
        for key, val in part.cell_fields().items():
            fn = self._cells[key]
            fn.x.array[self._cell_dofs] = val
            fn.x.scatter_forward()
        self._nodes.write(t)
        self._cellw.write(t)
        point_data, cell_data = self._mesh_fields()
        self._mesh.write(t, part.x, self._mesh_cells, point_data=point_data, cell_data=cell_data)

    def close(self, *, final_csv: bool = True) -> dict[str, str]:
        """Close the VTX files; returns the files written."""
        del final_csv
        self._nodes.close()
        self._cellw.close()
        name = self.part.name
        return {
            f"{name}_bp": str(self.node_path),
            f"{name}_cells_bp": str(self.cell_path),
            f"mesh_{name}_pvd": str(self._mesh.pvd_path),
        }
