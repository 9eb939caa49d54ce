"""Coupling: particle-to-facet contact (shells' faces too), rigid walls, solid-to-SPH."""

from __future__ import annotations

from fenics_sph.coupling.adaptive import AdaptiveSolidToSPH
from fenics_sph.coupling.contact import NodesToSurfaceContact
from fenics_sph.coupling.shell_contact import ShellFacesContact
from fenics_sph.coupling.walls import RigidWall

__all__ = ["AdaptiveSolidToSPH", "NodesToSurfaceContact", "RigidWall", "ShellFacesContact"]
