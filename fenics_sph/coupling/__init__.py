"""Coupling: particle-to-facet contact (nodes to surface, both faces of shells) and rigid walls."""

from __future__ import annotations

from fenics_sph.coupling.contact import NodesToSurfaceContact
from fenics_sph.coupling.shell_contact import ShellFacesContact
from fenics_sph.coupling.walls import RigidWall

__all__ = ["NodesToSurfaceContact", "RigidWall", "ShellFacesContact"]
