"""Coupling: particle-to-facet contact (shells' faces too), rigid walls, solid-to-SPH.

The classes load with their modules on first use (PEP 562): a particle-only script that
imports :mod:`fenics_sph.coupling.walls` does not import DOLFINx and the element kernels
through the contact and adaptive modules (1-1.5 s of a process start).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from fenics_sph.coupling.adaptive import AdaptiveSolidToSPH
    from fenics_sph.coupling.contact import NodesToSurfaceContact
    from fenics_sph.coupling.shell_contact import ShellFacesContact
    from fenics_sph.coupling.walls import RigidWall

_MODULES = {
    "AdaptiveSolidToSPH": "fenics_sph.coupling.adaptive",
    "NodesToSurfaceContact": "fenics_sph.coupling.contact",
    "ShellFacesContact": "fenics_sph.coupling.shell_contact",
    "RigidWall": "fenics_sph.coupling.walls",
}

__all__ = ["AdaptiveSolidToSPH", "NodesToSurfaceContact", "RigidWall", "ShellFacesContact"]


def __getattr__(name: str) -> Any:
    """The public class ``name``, imported from its module on first access."""
    if name in _MODULES:
        value = getattr(importlib.import_module(_MODULES[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
