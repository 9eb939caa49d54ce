"""Small strategy objects of the SPH dynamics: viscosity, artificial stress, smoothing length."""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = [
    "ArtificialConductivity",
    "ArtificialStress",
    "ArtificialViscosity",
    "DensityUpdate",
    "SmoothingLength",
]


@dataclass(frozen=True)
class ArtificialViscosity:
    """Monaghan (1992) artificial viscosity.

    Pi_ij = (-alpha c_bar mu_ij + beta mu_ij^2) / rho_bar when (v_i - v_j).(x_i - x_j) < 0,
    mu_ij = h_bar (v_ij . x_ij) / (r_ij^2 + eps h_bar^2), zero otherwise; it enters the momentum
    equation as -sum_j m_j Pi_ij grad W_ij and heats the pair by the matching amount, so energy
    is conserved and the dissipated share is reported as viscous energy.

    LS-DYNA's ``*CONTROL_BULK_VISCOSITY`` gives Q1 (quadratic) and Q2 (linear);
    :meth:`from_lsdyna` maps beta = Q1 and alpha = Q2.

    Attributes:
        alpha: linear coefficient (bulk viscosity, >= 0).
        beta: quadratic coefficient (shock capturing, >= 0).
        eps: regularisation of mu at small separations (0.01).
    """

    alpha: float = 1.0
    beta: float = 2.0
    eps: float = 0.01

    def __post_init__(self) -> None:
        for name in ("alpha", "beta", "eps"):
            val = getattr(self, name)
            if not val >= 0.0:
                raise ValueError(f"ArtificialViscosity: {name} must be >= 0, got {val}")

    @classmethod
    def from_lsdyna(cls, q1: float = 1.5, q2: float = 0.06) -> ArtificialViscosity:
        """From ``*CONTROL_BULK_VISCOSITY`` Q1 (quadratic) and Q2 (linear)."""
        return cls(alpha=q2, beta=q1)

    @classmethod
    def none(cls) -> ArtificialViscosity:
        """No artificial viscosity."""
        return cls(alpha=0.0, beta=0.0)


@dataclass(frozen=True)
class ArtificialConductivity:
    """Price's (2008) artificial conductivity: thermal diffusion of the specific internal energy.

    ``de_i/dt += sum_j m_j alpha_u v_sig,ij (e_i - e_j) / rho_ij (x_ij / r_ij) . gbar_ij`` with
    ``rho_ij = (rho_i + rho_j) / 2``, ``v_sig,ij = sqrt(|p_i - p_j| / rho_ij)`` and gbar the
    symmetric kernel gradient (x_ij . gbar_ij < 0, so heat flows from hot to cold). The pair
    terms are antisymmetric (m_i de_i = -m_j de_j), so total energy is conserved to round-off.
    It smooths the jump of e (and so of p) that SPH leaves at a contact discontinuity, where
    the pressure is continuous and v_sig vanishes once the blip is gone (D. J. Price, J.
    Comput. Phys. 227 (2008) 10040-10057, eq. 28).

    LS-DYNA has no such keyword, and neither a deck nor ``SPHPart`` gets it unless asked. On
    Sod's tube (gather, CSLH 1.2, summation density with its grad-h terms) the contact shows no
    pressure blip without it, and alpha_u 1 widens the contact: L1(rho) 2.07e-3 / 1.08e-3 at
    900 / 1800 particles without, 2.49e-3 / 1.38e-3 with (demos/demo_sod.py).

    Attributes:
        alpha: coefficient alpha_u (>= 0, 1 in Price 2008).
    """

    alpha: float = 1.0

    def __post_init__(self) -> None:
        if not self.alpha >= 0.0:
            raise ValueError(f"ArtificialConductivity: alpha must be >= 0, got {self.alpha}")


@dataclass(frozen=True)
class ArtificialStress:
    """Monaghan (2000) artificial stress against the tensile instability.

    Each particle carries R_i = sum over positive principal stresses sigma_a of
    -epsilon sigma_a / rho_i^2 e_a e_a^T (Gray, Monaghan and Swift 2001); the pair term
    m_j f_ij^n (R_i + R_j) grad W_ij with f_ij = W(r_ij, h) / W(dp, h) (dp the initial particle
    spacing) is added to the momentum equation, with its energy counterpart.

    Attributes:
        epsilon: strength (0.3 in Gray et al.).
        n: exponent of f_ij (4 for the cubic spline).
    """

    epsilon: float = 0.3
    n: float = 4.0

    def __post_init__(self) -> None:
        if not self.epsilon > 0.0:
            raise ValueError(f"ArtificialStress: epsilon must be > 0, got {self.epsilon}")
        if not self.n > 0.0:
            raise ValueError(f"ArtificialStress: n must be > 0, got {self.n}")


@dataclass(frozen=True)
class SmoothingLength:
    """Smoothing-length law dh/dt = (h / d) div v, clamped to [hmin, hmax] x h0.

    LS-DYNA ``*SECTION_SPH`` HMIN (0.2) and HMAX (2.0) scale the initial smoothing length h0.
    With ``evolve=False`` h stays at h0.
    """

    hmin: float = 0.2
    hmax: float = 2.0
    evolve: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.hmin <= 1.0:
            raise ValueError(f"SmoothingLength: HMIN must be in (0, 1], got {self.hmin}")
        if not self.hmax >= 1.0:
            raise ValueError(f"SmoothingLength: HMAX must be >= 1, got {self.hmax}")


class DensityUpdate(enum.Enum):
    """How densities advance: the continuity equation or the summation density."""

    CONTINUITY = "continuity"
    SUMMATION = "summation"
