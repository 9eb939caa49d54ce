"""*MAT_ADD_EROSION MXEPS / MNEPS on FE solids against the principal stretches of a known F.

The nodes of an elastic block are placed by a homogeneous deformation ``x = R F X`` (no
dynamics: the velocities stay zero, so the step adds no stress) and the part's failure pass
runs. Every cell must erode exactly when the logarithmic principal strain of ``F`` passes the
limit: for simple shear ``F = I + gamma e_x (x) e_y`` the largest stretch solves
``lambda - 1 / lambda = gamma``, so ``eps_1 = asinh(gamma / 2)`` and MXEPS = 0.1 is reached at
``gamma = 2 sinh(0.1) = 0.20033``; the engineering (``lambda - 1``) or Green (``(lambda^2 - 1)
/ 2``) strain would reach 0.1 before ``gamma = 0.1995``. The rigid rotation ``R`` on top must
change nothing. For uniaxial compression ``F = diag(lambda, 1, 1)``, MNEPS = -0.1 is reached
at ``lambda = exp(-0.1)``.
"""

from __future__ import annotations

import math

from mpi4py import MPI

import numpy as np
import pytest
from fem_helpers import box

from fenics_sph.fem import ElementFormulation, SolidPart
from fenics_sph.materials import Elastic, Material
from fenics_sph.materials.failure import Failure

FORMS = [
    ("hexahedron", ElementFormulation.ONE_POINT),
    ("hexahedron", ElementFormulation.SELECTIVE_REDUCED),
    ("hexahedron", ElementFormulation.FULL),
    ("tetrahedron", ElementFormulation.TET),
]


def _rotation(axis, angle):
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx


def _part(cell, form, failure):
    msh = box(MPI.COMM_SELF, (2, 2, 2), (0.01, 0.01, 0.01), cell=cell, ghosts=False)
    mat = Material(Elastic(7800.0, e=200.0e9, pr=0.3), failure=failure)
    return SolidPart(msh, mat, element=form)


def _eroded_after(part, f):
    """Place the nodes at x = f X (f includes the rotation) and run one failure pass."""
    part.x[:] = part.x0 @ f.T
    part.compute_forces(1.0e-7, 1.0e-7)
    return part.eroded.copy()


@pytest.mark.parametrize(("cell", "form"), FORMS)
def test_mxeps_erodes_at_the_log_principal_strain_of_simple_shear(cell, form):
    gamma_f = 2.0 * math.sinh(0.1)
    rot = _rotation((1.0, 2.0, -0.5), 0.7)
    part = _part(cell, form, Failure(mxeps=0.1))
    assert part.history.shape[1] == 1 + 5  # eps_p, then damage, seen, status, eps_1, eps_3
    for gamma in (0.19, 0.1995, 0.9999 * gamma_f):
        f = np.eye(3)
        f[0, 1] = gamma
        assert not _eroded_after(part, rot @ f).any(), gamma
        eps1 = part.history[:, 4]
        np.testing.assert_allclose(eps1, math.asinh(gamma / 2.0), rtol=1e-12)
    f = np.eye(3)
    f[0, 1] = 1.0001 * gamma_f
    assert _eroded_after(part, rot @ f).all()
    assert part.n_eroded == part.n_cells


@pytest.mark.parametrize(("cell", "form"), FORMS[:1] + FORMS[3:])
def test_mneps_erodes_at_the_log_principal_strain_of_compression(cell, form):
    part = _part(cell, form, Failure(mneps=-0.1))
    lam_f = math.exp(-0.1)
    assert not _eroded_after(part, np.diag([1.0001 * lam_f, 1.0, 1.0])).any()
    np.testing.assert_allclose(part.history[:, 5], math.log(1.0001 * lam_f), rtol=1e-12)
    assert _eroded_after(part, np.diag([0.9999 * lam_f, 1.0, 1.0])).all()


def test_sph_parts_warn_that_they_do_not_evaluate_strains():
    from fenics_sph.sph.generators import box as particle_box
    from fenics_sph.sph.part import SPHPart

    ps = particle_box((0.0, 0.0, 0.0), (0.01, 0.01, 0.01), dx=0.002, density=7800.0)
    mat = Material(Elastic(7800.0, e=200.0e9, pr=0.3), failure=Failure(mxeps=0.1))
    with pytest.warns(UserWarning, match="MXEPS / MNEPS .* FE solid parts only"):
        SPHPart(ps, mat)
