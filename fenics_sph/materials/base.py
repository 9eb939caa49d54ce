"""Interfaces of the constitutive models shared by SPH particles and FE integration points.

A model is a frozen dataclass that validates its parameters and exposes

* ``props() -> (k,) float64``: its parameters packed for jitted code,
* ``n_hist``: the number of history variables a point carries (``hist[0]`` is always the
  effective plastic strain, so output treats every model alike),
* ``update``: a jitted *pointwise* function (one particle or one integration point at a time)

Strength models (deviatoric stress, Jaumann rate, radial return)::

    update(s, d, w, dt, rho, e, props, hist) -> dwp
        s:     (3, 3) float64, deviatoric Cauchy stress at t^n, overwritten with t^{n+1}
        d:     (3, 3) float64, rate of deformation (symmetric part of grad v)
        w:     (3, 3) float64, spin (antisymmetric part of grad v)
        dt:    float, time step
        rho:   float, current density
        e:     float, specific internal energy (per unit mass)
        props: (k,) float64
        hist:  (n_hist,) float64, updated in place
        returns the plastic work dissipated in the step, per unit volume (J / m^3 in SI)

A strength model may also expose ``update_lanes(m, dt, props, hist, addr)``
(``strength.LANE_SIGNATURE``): the same update on a block of ``strength.LANES`` points whose
s, d, w, rho, e are rows of ``m`` (SIMD over the points; :func:`strength.point_lanes` is the
fallback, the pointwise update point by point). The fully integrated hexahedra call it once a
block of 8 cells.

Equations of state (pressure from density and specific internal energy)::

    pressure(rho, e, props) -> (p, c)
        returns the pressure and the sound speed.

The vectorised kernels (``strength.update_stress_all``, ``eos.pressure_all``) take these
functions as first-class functions of ``strength.UPDATE_SIGNATURE`` and
``eos.PRESSURE_SIGNATURE`` (C-contiguous float64 arrays), so they compile once and are cached.
The fused SPH and FE kernels take the same functions as their addresses
(``_numba_cache.function_address``): unboxing a first-class function costs a call about 40 us.
The tension limit (LS-DYNA's PC) is the strength card's ``pressure_cutoff()``, applied by
``pressure_all`` as ``p = max(p, pc)``; ``init_hist(n)`` gives a model's initial history (for
example the room temperature of *MAT_JOHNSON_COOK).

Units are the user's: parameters must be in one consistent system, as in LS-DYNA.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["EquationOfState", "StrengthModel"]


@runtime_checkable
class StrengthModel(Protocol):
    """A deviatoric strength model with a jitted pointwise ``update`` (see module docstring)."""

    rho0: float
    n_hist: int

    @property
    def update(self) -> Any:
        """The jitted pointwise update."""
        ...

    def props(self) -> np.ndarray:
        """Parameters packed as (k,) float64 for ``update``."""
        ...

    def shear_modulus(self) -> float:
        """Elastic shear modulus G (used for stable time steps and contact stiffness)."""
        ...

    def bulk_modulus(self) -> float:
        """Elastic bulk modulus K, for the default pressure law and the sound speed."""
        ...


@runtime_checkable
class EquationOfState(Protocol):
    """An equation of state p(rho, e) with a jitted pointwise ``pressure``."""

    rho0: float

    @property
    def pressure(self) -> Any:
        """The jitted ``pressure(rho, e, props) -> (p, c)``."""
        ...

    def props(self) -> np.ndarray:
        """Parameters packed as (k,) float64 for ``pressure``."""
        ...
