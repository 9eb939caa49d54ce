"""Contact with an eroding brick part (*CONTACT_ERODING_NODES_TO_SURFACE).

A slab of 4 x 4 x 2 bricks loses its top layer; the master surface is rebuilt from the cells
left: the facets the deleted cells exposed (the middle plane) become segments with outward
(+z) normals, the deleted cells' own exterior facets go, and a particle over the middle plane
finds its segment at the right distance. Under ``mpiexec -n 2`` the layer's cells and the
exposed facets are spread over the ranks (the per-facet counts are summed on the facet map).
"""

from __future__ import annotations

from mpi4py import MPI

import dolfinx
import numpy as np

from fenics_sph.coupling.contact import NodesToSurfaceContact
from fenics_sph.fem import SolidPart
from fenics_sph.materials import Failure, Material, PlasticKinematic
from fenics_sph.sph.generators import box
from fenics_sph.sph.part import SPHPart

N, H = 4, 0.01  # cells per side, cell size (m)


def test_exposed_facets_become_segments():
    comm = MPI.COMM_WORLD
    msh = dolfinx.mesh.create_box(comm, [[0.0, 0.0, 0.0], [N * H, N * H, 2 * H]], [N, N, 2],
                                  dolfinx.mesh.CellType.hexahedron)  # fmt: skip
    mat = Material(PlasticKinematic(7850.0, e=2.0e11, pr=0.3, sigy=3.0e8),
                   failure=Failure(failtm=1.0))  # fmt: skip
    slab = SolidPart(msh, mat)
    ps = box([0.5 * H, 0.5 * H, 1.2 * H], [1.5 * H, 1.5 * H, 1.3 * H], dx=H, density=7850.0)
    probe = SPHPart(ps, Material(PlasticKinematic(7850.0, e=2.0e11, pr=0.3, sigy=3.0e8)))
    contact = NodesToSurfaceContact(probe, slab, thickness=0.3 * H)
    n0 = contact.facet_nodes.shape[0]
    assert n0 == 2 * N * N + 4 * N * 2  # the whole slab's exterior
    assert not contact.update_surface()  # nothing eroded yet
    # delete the top layer: its points reach their failure status
    top = slab.mesh.geometry.x[slab.mesh.geometry.dofmaps[0][: slab.n_cells]][:, :, 2].mean(1) > H
    off = slab._foff
    nq = slab.n_points
    slab.history[np.repeat(top, nq), off + 2] = 2.0
    slab._fail_and_erode(0.0, 1.0e-7)
    assert slab.n_eroded == int(top.sum())
    assert contact.update_surface()
    n1 = contact.facet_nodes.shape[0]
    assert n1 == 2 * N * N + 4 * N  # the remaining one-layer slab's exterior
    xs = contact.surface_x[contact.facet_nodes]  # (nf, 4, 3)
    assert xs[:, :, 2].max() == H  # nothing above the middle plane
    upper = np.all(np.isclose(xs[:, :, 2], H), axis=1)
    assert upper.sum() == N * N
    nrm = np.cross(xs[upper, 1] - xs[upper, 0], xs[upper, -1] - xs[upper, 0])
    assert np.all(nrm[:, 2] > 0.0)  # outward: up, away from the cells left
    seg, dist, _, _ = contact.nearest(np.array([[1.5 * H, 1.5 * H, 1.2 * H]]), 0.5 * H)
    assert seg[0] >= 0 and abs(dist[0] - 0.2 * H) < 1e-12


def test_penetration_into_an_exposed_face_is_ignored_then_grows():
    """A particle inside the top layer, within reach of the middle plane: when the layer erodes,
    the face it exposes does not throw the particle out with a spring compressed from nothing
    (its penetration is kept as an initial one, LS-DYNA IGNORE = 1); pushed further in, the
    particle feels the spring of the extra penetration only."""
    comm = MPI.COMM_WORLD
    msh = dolfinx.mesh.create_box(comm, [[0.0, 0.0, 0.0], [N * H, N * H, 2 * H]], [N, N, 2],
                                  dolfinx.mesh.CellType.hexahedron)  # fmt: skip
    mat = Material(PlasticKinematic(7850.0, e=2.0e11, pr=0.3, sigy=3.0e8),
                   failure=Failure(failtm=1.0))  # fmt: skip
    slab = SolidPart(msh, mat)
    ps = box([1.5 * H, 1.5 * H, 1.1 * H], [2.5 * H, 2.5 * H, 1.2 * H], dx=H, density=7850.0)
    probe = SPHPart(ps, Material(PlasticKinematic(7850.0, e=2.0e11, pr=0.3, sigy=3.0e8)))
    contact = NodesToSurfaceContact(probe, slab, thickness=0.3 * H)
    dt = 1.0e-7
    contact.apply(0.0, dt)
    assert contact.n_contacts == 0  # 0.9 H under the top face (totals over the ranks)
    top = slab.mesh.geometry.x[slab.mesh.geometry.dofmaps[0][: slab.n_cells]][:, :, 2].mean(1) > H
    slab.history[np.repeat(top, slab.n_points), slab._foff + 2] = 2.0
    slab._fail_and_erode(dt, dt)
    contact.apply(dt, dt)  # the middle plane is exposed: 0.1 H from the particle, t = 0.3 H
    assert contact.n_contacts == 0 and contact.force[2] == 0.0
    pushed = []
    for step in (1, 2):
        probe.x[: probe.n_owned, 2] -= 0.01 * H
        contact.apply((1 + step) * dt, dt)
        pushed.append(contact.force[2])
    assert pushed[0] > 0.0 and np.isclose(pushed[1], 2.0 * pushed[0], rtol=1e-9)
