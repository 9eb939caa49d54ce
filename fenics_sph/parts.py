"""The protocol every part (SPH, brick, shell) offers to the explicit driver.

One explicit central-difference loop (LS-DYNA's) advances all parts with one time step:

1. ``part.compute_forces(t, dt_prev)``: advance the part's internal state (densities, stresses,
   energies, smoothing lengths) over ``dt_prev`` with the current velocities v^{n-1/2} on the
   current positions x^n, then fill ``part.f`` with the nodal (particle) force f^n: internal
   plus external loads, body forces included. ``dt_prev`` is 0 at the first step.
2. Contacts and rigid walls add their forces into ``part.f`` (equal and opposite).
3. The driver: a^n = f^n / m; v^{n+1/2} = v^{n-1/2} + dt a^n; ``part.constrain(t, v)`` imposes
   velocity boundary conditions; x^{n+1} = x^n + dt v^{n+1/2}.
4. dt_next = TSSFAC x min over parts of ``part.stable_dt()`` (reduced over ranks by the driver).

Parts with rotational degrees of freedom (shells) also expose ``omega``, ``inertia`` and
``moment`` and the driver integrates them the same way.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Part", "ParticleArrays"]


@runtime_checkable
class Part(Protocol):
    """What the driver needs from a part.

    Attributes:
        name: part name (for messages and per-part energies).
        x: (n, gdim) float64 current positions of the owned and ghost nodes or particles.
        v: (n, gdim) float64 velocities (at the half step).
        m: (n,) float64 lumped masses (> 0 for owned entries).
        f: (n, gdim) float64 forces, filled by ``compute_forces`` and added to by contacts.
        n_owned: number of owned entries (first in the arrays).
    """

    name: str
    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    f: np.ndarray
    n_owned: int

    def compute_forces(self, t: float, dt_prev: float) -> None:
        """Advance internal state by ``dt_prev`` and fill ``f`` at time ``t``."""
        ...

    def constrain(self, t: float, v: np.ndarray) -> None:
        """Impose velocity boundary conditions on ``v`` (in place) at time ``t``."""
        ...

    def stable_dt(self) -> float:
        """The part's stable time step on this rank (before TSSFAC)."""
        ...

    def energies(self) -> dict[str, float]:
        """This rank's share of the part's energies (``internal``, ``hourglass``, ...)."""
        ...


class ParticleArrays(Protocol):
    """What the output writers read from a particle set (:class:`~fenics_sph.sph.ParticleSet`).

    The writers (:mod:`fenics_sph.io`) sit below the physics and know particles only by these
    arrays; the first ``n_owned`` entries are the owned particles.

    Attributes:
        n_owned: number of owned particles.
        x: (n, dim) float64 positions.
        v: (n, dim) float64 velocities.
        m: (n,) float64 masses.
        e: (n,) float64 specific internal energies.
        p: (n,) float64 pressures.
        s: (n, 3, 3) float64 deviatoric stresses.
        part: (n,) int32 part ids.
        gid: (n,) int64 global ids.
        active: (n,) bool, False for deactivated particles.
    """

    n_owned: int
    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    e: np.ndarray
    p: np.ndarray
    s: np.ndarray
    part: np.ndarray
    gid: np.ndarray
    active: np.ndarray
