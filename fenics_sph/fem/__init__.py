"""Brick (solid) parts on DOLFINx meshes: explicit, mass-lumped, large deformation.

LS-DYNA's solid elements (ELFORM 1, 2, -2, 10) as :class:`SolidPart` s offering the
:class:`fenics_sph.parts.Part` protocol: lumped masses (:func:`lumped_mass`), fused Numba
element kernels with Flanagan-Belytschko hourglass control, characteristic-length stable time
steps, boundary conditions and loads (:mod:`fenics_sph.fem.bcs`) and UFL reference forms
(:mod:`fenics_sph.fem.reference`) that the tests compare the kernels with; hexahedral meshes of
simple solids (:func:`cylinder_mesh`). Shell parts (:class:`ShellPart`: Belytschko-Tsay quads,
DSG3 C0 triangles, 6 dofs a node) on manifold meshes (:func:`shell_rectangle`,
:func:`shell_mesh`, :func:`read_shell_mesh`); their faces are contact surfaces through
:class:`fenics_sph.coupling.ShellFacesContact`.
"""

from __future__ import annotations

from fenics_sph.fem.bcs import (
    FacetPressure,
    FixedNodes,
    Gravity,
    NodalForce,
    PrescribedVelocity,
    RigidWallPlanar,
)
from fenics_sph.fem.errors import InstabilityError
from fenics_sph.fem.hyperelastic import NeoHookean
from fenics_sph.fem.mass import lumped_mass
from fenics_sph.fem.meshes import cylinder_mesh
from fenics_sph.fem.shell import (
    ShellFaces,
    ShellFormulation,
    ShellPart,
    ShellPressure,
    read_shell_mesh,
    shell_mesh,
    shell_rectangle,
)
from fenics_sph.fem.solid import (
    ElementFormulation,
    HourglassControl,
    HourglassType,
    SolidPart,
)
from fenics_sph.fem.timestep import characteristic_lengths, element_time_steps

__all__ = [
    "ElementFormulation",
    "FacetPressure",
    "FixedNodes",
    "Gravity",
    "HourglassControl",
    "HourglassType",
    "InstabilityError",
    "NeoHookean",
    "NodalForce",
    "PrescribedVelocity",
    "RigidWallPlanar",
    "ShellFaces",
    "ShellFormulation",
    "ShellPart",
    "ShellPressure",
    "SolidPart",
    "characteristic_lengths",
    "cylinder_mesh",
    "element_time_steps",
    "lumped_mass",
    "read_shell_mesh",
    "shell_mesh",
    "shell_rectangle",
]
