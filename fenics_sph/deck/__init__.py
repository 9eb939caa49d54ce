"""Deck builders: a keyword deck to parts, contacts, walls and a Simulation.

A deck read by :mod:`fenics_sph.keyword` becomes the parts, contacts, walls and the
:class:`~fenics_sph.simulation.Simulation` that run it.

* :mod:`fenics_sph.deck.build`: :func:`build_simulation`, the SPH parts, rigid walls, gravity,
  and what a deck asks that is not simulated (:class:`BuildInfo`).
* :mod:`fenics_sph.deck.fem`: brick and shell parts and particle-to-FE contacts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from fenics_sph.deck.build import BuildInfo, build_simulation, mesh_report, mesh_summary

if TYPE_CHECKING:  # mypy checks that every class the builders make keeps the driver's contract
    from fenics_sph.coupling import NodesToSurfaceContact, RigidWall, ShellFacesContact
    from fenics_sph.deck.build import SubsetWall
    from fenics_sph.fem import ShellPart, SolidPart
    from fenics_sph.parts import Contact, Part, RotationalPart, Wall
    from fenics_sph.sph.part import SPHPart
    from fenics_sph.sph.total_lagrangian import TotalLagrangianSPHPart

    def _contracts(
        sph: SPHPart,
        tl: TotalLagrangianSPHPart,
        solid: SolidPart,
        shell: ShellPart,
        contact: NodesToSurfaceContact,
        faces: ShellFacesContact,
        wall: RigidWall,
        subset: SubsetWall,
    ) -> tuple[list[Part], RotationalPart, list[Contact], list[Wall]]:
        return [sph, tl, solid, shell], shell, [contact, faces], [wall, subset]


__all__ = ["BuildInfo", "build_simulation", "mesh_report", "mesh_summary"]
