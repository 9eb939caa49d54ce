"""Deck builders: a keyword deck to parts, contacts, walls and a Simulation.

A deck read by :mod:`fenics_sph.keyword` becomes the parts, contacts, walls and the
:class:`~fenics_sph.simulation.Simulation` that run it.

* :mod:`fenics_sph.deck.build`: :func:`build_simulation`, the SPH parts, rigid walls, gravity,
  and what a deck asks that is not simulated (:class:`BuildInfo`).
* :mod:`fenics_sph.deck.fem`: brick and shell parts and particle-to-FE contacts.
"""

from __future__ import annotations

from fenics_sph.deck.build import BuildInfo, build_simulation, mesh_report, mesh_summary

__all__ = ["BuildInfo", "build_simulation", "mesh_report", "mesh_summary"]
