r"""Particle approximation operators (Lacome, eqs. 1.1-2.2) on any particle field.

Particles carry quadrature weights (volumes) w_j = m_j / rho_j (eq. 1.2), so that
integral f dx ~ sum_j w_j f_j. With a smoothing kernel W (``kernels.py``) and a pair smoothing
length h_bar, the particle approximation of a field and of its gradient are (eq. 2.2)

    Pi^h f(x_i)      = sum_j w_j f_j W(x_i - x_j, h_bar),
    grad Pi^h f(x_i) = sum_j w_j f_j grad_i W(x_i - x_j, h_bar).

The formulation (LS-DYNA's ``*SECTION_SPH`` / ``*CONTROL_SPH`` FORM) fixes h_bar and whether the
operators are renormalized (Randles & Libersky 1996; Bonet & Lok 1999) so that constants
(interpolation) and linear fields (gradients) are reproduced exactly on any particle cloud.

Fields are (n,) scalars or (n, k...) vectors/tensors holding values for all n particles (owned
and ghosts); results are for the ``nlist.n_query`` first (owned) particles. Every operator is a
thin driver around a gather-form Numba pair loop in ``_approximation_kernels.py``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from fenics_sph._numba_cache import pin_dispatcher_uuid
from fenics_sph.sph import _approximation_kernels as _k
from fenics_sph.sph.kernels import Kernel
from fenics_sph.sph.neighbours import NeighbourList, NeighbourMode
from fenics_sph.sph.particles import ParticleSet

__all__ = [
    "Formulation",
    "FormulationSpec",
    "correction_matrices",
    "divergence",
    "formulation_spec",
    "gradient",
    "interpolate",
    "symmetric_gradient",
    "velocity_gradient",
    "weight_rate",
]


class Formulation(enum.IntEnum):
    """SPH formulation, numbered as LS-DYNA's FORM.

    * GATHER: h_bar = h_i (Lacome's choice: the neighbours of i lie in a ball of radius
      support * h_i).
    * RENORMALIZED_GATHER: gather with renormalized (first-order consistent) operators.
    * AVERAGED: h_bar = (h_i + h_j) / 2, symmetric in i and j, which makes the pair forces
      antisymmetric and momentum conservation exact.
    * RENORMALIZED_AVERAGED: averaged with renormalized operators.
    """

    GATHER = 0
    RENORMALIZED_GATHER = 1
    AVERAGED = 2
    RENORMALIZED_AVERAGED = 3


@dataclass(frozen=True)
class FormulationSpec:
    """What a formulation means for the pair loops.

    The pair smoothing length is h_bar = ``ci`` * h_i + ``cj`` * h_j.

    Attributes:
        ci: weight of h_i in h_bar (1 for gather, 1/2 for averaged).
        cj: weight of h_j in h_bar (0 for gather, 1/2 for averaged).
        renormalized: Shepard-normalise interpolation and correct gradients with L_i.
        mode: the neighbour criterion the formulation needs (pairs with |x_i - x_j| <
            support * h_bar).
    """

    ci: float
    cj: float
    renormalized: bool
    mode: NeighbourMode

    def __post_init__(self) -> None:
        if not (self.ci >= 0.0 and self.cj >= 0.0 and abs(self.ci + self.cj - 1.0) < 1e-15):
            raise ValueError(
                f"FormulationSpec: h_bar weights must be >= 0 and sum to 1, got "
                f"ci={self.ci}, cj={self.cj}"
            )
        needed = NeighbourMode.SYMMETRIC if self.ci == self.cj else NeighbourMode.GATHER
        if self.ci not in (0.5, 1.0) or self.mode != needed:
            raise ValueError(
                f"FormulationSpec: h_bar = {self.ci} h_i + {self.cj} h_j has no neighbour mode "
                f"(gather needs (1, 0) with GATHER, averaged (1/2, 1/2) with SYMMETRIC); "
                f"got mode {self.mode.name}"
            )


# The one place where a formulation number becomes behaviour.
_SPECS: dict[Formulation, FormulationSpec] = {
    Formulation.GATHER: FormulationSpec(1.0, 0.0, False, NeighbourMode.GATHER),
    Formulation.RENORMALIZED_GATHER: FormulationSpec(1.0, 0.0, True, NeighbourMode.GATHER),
    Formulation.AVERAGED: FormulationSpec(0.5, 0.5, False, NeighbourMode.SYMMETRIC),
    Formulation.RENORMALIZED_AVERAGED: FormulationSpec(0.5, 0.5, True, NeighbourMode.SYMMETRIC),
}


def formulation_spec(formulation: Formulation | int) -> FormulationSpec:
    """The :class:`FormulationSpec` of a formulation or LS-DYNA FORM number (0-3)."""
    try:
        return _SPECS[Formulation(int(formulation))]
    except ValueError:
        raise ValueError(
            f"unknown SPH formulation {formulation!r}; FORM must be 0 (gather), "
            f"1 (renormalized gather), 2 (averaged) or 3 (renormalized averaged)"
        ) from None


_GRAD_SCALAR = {1: _k.gradient_scalar_1d, 2: _k.gradient_scalar_2d, 3: _k.gradient_scalar_3d}
_GRAD_SCALAR_RENORMALIZED = {
    2: _k.gradient_scalar_renormalized_2d,
    3: _k.gradient_scalar_renormalized_3d,
}


def _setup(
    particles: ParticleSet,
    nlist: NeighbourList,
    kernel: Kernel,
    formulation: Formulation | int,
) -> FormulationSpec:
    spec = formulation_spec(formulation)
    pin_dispatcher_uuid(kernel.theta)
    pin_dispatcher_uuid(kernel.dtheta)
    if nlist.mode != spec.mode:
        form = Formulation(int(formulation)).name
        raise ValueError(
            f"formulation {form} needs a {spec.mode.name} neighbour list, got {nlist.mode.name}"
        )
    if nlist.support < kernel.support * (1.0 - 1e-12):
        raise ValueError(
            f"neighbour list built with support {nlist.support} h, but kernel {kernel.name} "
            f"reaches {kernel.support} h: rebuild it with support >= {kernel.support}"
        )
    if nlist.n_query > particles.n:
        raise ValueError(
            f"neighbour list has {nlist.n_query} query particles but the set has {particles.n}"
        )
    return spec


def _field(particles: ParticleSet, f: npt.ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(f, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[0] != particles.n:
        raise ValueError(
            f"{name}: field must have shape ({particles.n}, ...) (values for all particles, "
            f"ghosts included), got {arr.shape}"
        )
    return np.ascontiguousarray(arr)


def _weights(particles: ParticleSet) -> np.ndarray:
    return particles.m / particles.rho


def interpolate(
    particles: ParticleSet,
    nlist: NeighbourList,
    f: npt.ArrayLike,
    *,
    kernel: Kernel,
    formulation: Formulation | int,
    shepard: bool | None = None,
) -> np.ndarray:
    """Particle approximation Pi^h f(x_i) = sum_j w_j f_j W(x_i - x_j, h_bar) (Lacome eq. 2.2).

    The sum includes j = i. With Shepard normalisation (the renormalized formulations, or
    ``shepard=True``) the result is divided by sum_j w_j W_ij, so constants are reproduced
    exactly on any cloud.

    Args:
        particles: the particle set (n particles, owned first).
        nlist: neighbour lists of the first n_query particles, in the formulation's mode.
        f: (n,) or (n, k...) float64 field values of all particles.
        kernel: smoothing kernel.
        formulation: SPH formulation (or LS-DYNA FORM number).
        shepard: force (True) or suppress (False) Shepard normalisation; None follows the
            formulation.

    Returns:
        (n_query,) or (n_query, k...) float64.
    """
    spec = _setup(particles, nlist, kernel, formulation)
    arr = _field(particles, f, "interpolate")
    norm = spec.renormalized if shepard is None else bool(shepard)
    f2 = arr.reshape(particles.n, -1)
    out = np.empty((nlist.n_query, f2.shape[1]))
    _k.interpolate_kernel(
        kernel.theta,
        particles.x,
        particles.h,
        _weights(particles),
        f2,
        nlist.offsets,
        nlist.indices,
        spec.ci,
        spec.cj,
        norm,
        out,
    )
    return out.reshape((nlist.n_query, *arr.shape[1:]))


def gradient(
    particles: ParticleSet,
    nlist: NeighbourList,
    f: npt.ArrayLike,
    *,
    kernel: Kernel,
    formulation: Formulation | int,
) -> np.ndarray:
    """SPH gradient of a field, in the difference form.

    grad f(x_i) ~ G_i = sum_j w_j (f_j - f_i) grad_i W(x_i - x_j, h_bar).

    This is eq. 2.2 of Lacome minus f_i times the gradient of the particle approximation of 1
    (sum_j w_j grad_i W_ij, which is O(h^2) on a regular cloud but not zero on an irregular or
    truncated one), so it is exact for constants whatever the cloud. For the renormalized
    formulations it is multiplied by the correction matrix (Randles & Libersky 1996, Bonet &
    Lok 1999)

        L_i = M_i^{-1},  M_i = sum_j w_j (x_j - x_i) ⊗ grad_i W_ij,   grad f(x_i) ~ G_i L_i,

    which is exact (to round-off) for linear fields f = a + B x: f_j - f_i = B (x_j - x_i)
    gives G_i = B M_i. Particles whose M_i is singular (too few neighbours) keep L_i = I.

    Args:
        particles: the particle set (n particles, owned first).
        nlist: neighbour lists of the first n_query particles, in the formulation's mode.
        f: (n,) or (n, k...) float64 field values of all particles.
        kernel: smoothing kernel.
        formulation: SPH formulation (or LS-DYNA FORM number).

    Returns:
        (n_query, dim) float64 for a scalar field, (n_query, k..., dim) for a field with
        components, with ``out[i, c, b] = d f_c / d x_b``.
    """
    spec = _setup(particles, nlist, kernel, formulation)
    arr = _field(particles, f, "gradient")
    dim, nq, w = particles.dim, nlist.n_query, _weights(particles)
    if arr.ndim == 1 and not spec.renormalized:
        out = np.empty((nq, dim))
        _GRAD_SCALAR[dim](
            kernel.dtheta,
            particles.x,
            particles.h,
            w,
            arr,
            nlist.offsets,
            nlist.indices,
            spec.ci,
            spec.cj,
            out,
        )
        return out
    if arr.ndim == 1 and dim in _GRAD_SCALAR_RENORMALIZED:
        out = np.empty((nq, dim))
        _GRAD_SCALAR_RENORMALIZED[dim](
            kernel.dtheta,
            particles.x,
            particles.h,
            w,
            arr,
            nlist.offsets,
            nlist.indices,
            spec.ci,
            spec.cj,
            np.empty(nq, dtype=np.bool_),
            out,
        )
        return out
    if dim == 3 and arr.shape == (particles.n, 3):
        out = np.empty((nq, 3, 3))
        _k.velocity_gradient_3d(
            kernel.dtheta,
            particles.x,
            particles.h,
            w,
            arr,
            nlist.offsets,
            nlist.indices,
            spec.ci,
            spec.cj,
            spec.renormalized,
            np.empty(nq, dtype=np.bool_),
            out,
        )
        return out
    f2 = arr.reshape(particles.n, -1)
    out3 = np.empty((nq, f2.shape[1], dim))
    if spec.renormalized:
        _k.gradient_field_renormalized(
            kernel.dtheta,
            particles.x,
            particles.h,
            w,
            f2,
            nlist.offsets,
            nlist.indices,
            spec.ci,
            spec.cj,
            np.empty((nq, dim, dim)),
            np.empty(nq, dtype=np.bool_),
            out3,
        )
    else:
        _k.gradient_field(
            kernel.dtheta,
            particles.x,
            particles.h,
            w,
            f2,
            nlist.offsets,
            nlist.indices,
            spec.ci,
            spec.cj,
            -1.0,
            out3,
        )
    return out3.reshape((nq, *arr.shape[1:], dim))


def symmetric_gradient(
    particles: ParticleSet,
    nlist: NeighbourList,
    f: npt.ArrayLike,
    *,
    kernel: Kernel,
    formulation: Formulation | int,
) -> np.ndarray:
    """Pair-symmetric (sum) form S_i = sum_j w_j (f_i + f_j) grad_i W(x_i - x_j, h_bar).

    It approximates grad f like eq. 2.2 (it adds f_i sum_j w_j grad_i W_ij, an approximation of
    f grad 1 = 0). With a symmetric h_bar (the averaged formulations) the pair term is
    antisymmetric, grad_i W_ij = -grad_j W_ji, so sum_i w_i S_i = 0 exactly: the form behind the
    momentum-conserving equation of motion. No renormalization is applied whatever the
    formulation, because the correction matrix would break that antisymmetry; only h_bar and
    the neighbour mode are taken from ``formulation``.

    Args:
        particles: the particle set (n particles, owned first).
        nlist: neighbour lists of the first n_query particles, in the formulation's mode.
        f: (n,) or (n, k...) float64 field values of all particles.
        kernel: smoothing kernel.
        formulation: SPH formulation (or LS-DYNA FORM number).

    Returns:
        (n_query, dim) or (n_query, k..., dim) float64.
    """
    spec = _setup(particles, nlist, kernel, formulation)
    arr = _field(particles, f, "symmetric_gradient")
    f2 = arr.reshape(particles.n, -1)
    out = np.empty((nlist.n_query, f2.shape[1], particles.dim))
    _k.gradient_field(
        kernel.dtheta,
        particles.x,
        particles.h,
        _weights(particles),
        f2,
        nlist.offsets,
        nlist.indices,
        spec.ci,
        spec.cj,
        1.0,
        out,
    )
    return out.reshape((nlist.n_query, *arr.shape[1:], particles.dim))


def correction_matrices(
    particles: ParticleSet,
    nlist: NeighbourList,
    *,
    kernel: Kernel,
    formulation: Formulation | int,
    return_singular: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Renormalization matrices L_i = [sum_j w_j (x_j - x_i) ⊗ grad_i W_ij]^{-1}.

    (Randles & Libersky 1996; Bonet & Lok 1999.) The matrix is symmetric for radial kernels,
    positive definite when i has d non-coplanar neighbours, and equals I (up to the lattice-sum
    error) on a regular lattice. A singular matrix (isolated particle, too few neighbours) is
    replaced by the identity, i.e. the plain SPH gradient.

    Args:
        particles: the particle set (n particles, owned first).
        nlist: neighbour lists of the first n_query particles, in the formulation's mode.
        kernel: smoothing kernel.
        formulation: SPH formulation (or LS-DYNA FORM number); only its h_bar matters here.
        return_singular: also return the mask of particles whose matrix was singular.

    Returns:
        (n_query, dim, dim) float64 L, and with ``return_singular`` also an (n_query,) bool mask
        (its sum counts the particles that fell back to the identity).
    """
    spec = _setup(particles, nlist, kernel, formulation)
    nq, dim = nlist.n_query, particles.dim
    out = np.empty((nq, dim, dim))
    regular = np.empty(nq, dtype=np.bool_)
    _k.correction_kernel(
        kernel.dtheta,
        particles.x,
        particles.h,
        _weights(particles),
        nlist.offsets,
        nlist.indices,
        spec.ci,
        spec.cj,
        out,
        regular,
    )
    if return_singular:
        return out, ~regular
    return out


def velocity_gradient(
    particles: ParticleSet,
    nlist: NeighbourList,
    v: npt.ArrayLike | None = None,
    *,
    kernel: Kernel,
    formulation: Formulation | int,
) -> np.ndarray:
    """Velocity gradient L_ab = d v_a / d x_b at the query particles (see :func:`gradient`).

    Args:
        particles: the particle set (n particles, owned first).
        nlist: neighbour lists of the first n_query particles, in the formulation's mode.
        v: (n, dim) float64 velocities; ``particles.v`` when None.
        kernel: smoothing kernel.
        formulation: SPH formulation (or LS-DYNA FORM number).

    Returns:
        (n_query, dim, dim) float64.
    """
    vel = particles.v if v is None else np.asarray(v, dtype=np.float64)
    if vel.shape != (particles.n, particles.dim):
        raise ValueError(
            f"velocity_gradient: v must have shape ({particles.n}, {particles.dim}), "
            f"got {vel.shape}"
        )
    return gradient(particles, nlist, vel, kernel=kernel, formulation=formulation)


def divergence(
    particles: ParticleSet,
    nlist: NeighbourList,
    v: npt.ArrayLike | None = None,
    *,
    kernel: Kernel,
    formulation: Formulation | int,
) -> np.ndarray:
    """Divergence div v_i = trace of :func:`velocity_gradient`.

    Plain: sum_j w_j (v_j - v_i) . grad_i W_ij; renormalized: trace(G_i L_i), exact for
    linear velocity fields.

    Args:
        particles: the particle set (n particles, owned first).
        nlist: neighbour lists of the first n_query particles, in the formulation's mode.
        v: (n, dim) float64 velocities; ``particles.v`` when None.
        kernel: smoothing kernel.
        formulation: SPH formulation (or LS-DYNA FORM number).

    Returns:
        (n_query,) float64.
    """
    grad_v = velocity_gradient(particles, nlist, v, kernel=kernel, formulation=formulation)
    return np.trace(grad_v, axis1=1, axis2=2)


def weight_rate(
    particles: ParticleSet,
    nlist: NeighbourList,
    v: npt.ArrayLike | None = None,
    *,
    kernel: Kernel,
    formulation: Formulation | int,
) -> np.ndarray:
    """Rate of the quadrature weights dw_i/dt = div(v)(x_i) w_i (Lacome eq. 1.1 ii).

    Args:
        particles: the particle set (n particles, owned first); w = m / rho (eq. 1.2).
        nlist: neighbour lists of the first n_query particles, in the formulation's mode.
        v: (n, dim) float64 velocities; ``particles.v`` when None.
        kernel: smoothing kernel.
        formulation: SPH formulation (or LS-DYNA FORM number).

    Returns:
        (n_query,) float64.
    """
    div = divergence(particles, nlist, v, kernel=kernel, formulation=formulation)
    return div * _weights(particles)[: nlist.n_query]
