"""SPH particles: state, kernels, neighbours, approximation, generators and dynamics."""

from __future__ import annotations

from fenics_sph.sph.approximation import (
    Formulation,
    correction_matrices,
    divergence,
    gradient,
    interpolate,
    velocity_gradient,
    weight_rate,
)
from fenics_sph.sph.generators import box, check_regularity, cylinder, disc, from_mesh, sphere
from fenics_sph.sph.kernels import CUBIC_SPLINE, QUINTIC_SPLINE, WENDLAND_C2, Kernel, get_kernel
from fenics_sph.sph.neighbours import (
    NeighbourList,
    NeighbourMode,
    NeighbourSearch,
    build_neighbours,
)
from fenics_sph.sph.options import (
    ArtificialConductivity,
    ArtificialStress,
    ArtificialViscosity,
    DensityUpdate,
    SmoothingLength,
)
from fenics_sph.sph.part import Box, SPHPart
from fenics_sph.sph.particles import ParticleSet
from fenics_sph.sph.symmetry import SymmetryPlane
from fenics_sph.sph.total_lagrangian import TotalLagrangianSPHPart

__all__ = [
    "CUBIC_SPLINE",
    "QUINTIC_SPLINE",
    "WENDLAND_C2",
    "ArtificialConductivity",
    "ArtificialStress",
    "ArtificialViscosity",
    "Box",
    "DensityUpdate",
    "Formulation",
    "Kernel",
    "NeighbourList",
    "NeighbourMode",
    "NeighbourSearch",
    "ParticleSet",
    "SPHPart",
    "SmoothingLength",
    "SymmetryPlane",
    "TotalLagrangianSPHPart",
    "box",
    "build_neighbours",
    "check_regularity",
    "correction_matrices",
    "cylinder",
    "disc",
    "divergence",
    "from_mesh",
    "get_kernel",
    "gradient",
    "interpolate",
    "sphere",
    "velocity_gradient",
    "weight_rate",
]
