"""Coupling: particle-to-facet contact (nodes to surface), rigid walls, solid-to-SPH conversion."""

from __future__ import annotations

from fenics_sph.coupling.adaptive import AdaptiveSolidToSPH
from fenics_sph.coupling.contact import NodesToSurfaceContact
from fenics_sph.coupling.walls import RigidWall

__all__ = ["AdaptiveSolidToSPH", "NodesToSurfaceContact", "RigidWall"]
